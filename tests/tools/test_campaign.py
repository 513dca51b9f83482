"""Campaigns on Dask (scripts/campaign, campaign-report): reproducible rows, real clusters
(local, and a scheduler with workers started as separate processes on loopback in the suite's
namespace), Ctrl-C and --resume, dying workers, cases that raise, bad specs."""

import json
import math
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from swarmlift_experiments import campaign
from swarmlift_experiments.campaign import report as campaign_report

ROOT = pathlib.Path(__file__).resolve().parents[2]
NOMINAL = ROOT / 'swarmlift/scenarios/nominal.yaml'
VOLATILE = campaign_report.VOLATILE


def spec_file(tmp: pathlib.Path, cases: int = 8, **extra) -> pathlib.Path:
    spec = {'name': 'small', 'base': str(NOMINAL), 'seed': 7, 'cases': cases,
            'duration': 4.0,
            'vary': {'failures': {'count': {'int': [0, 2]}, 'at': {'uniform': [0.5, 3.0]}},
                     'mission.azimuth_deg': {'grid': [-60.0, 0.0]},
                     'world.wind': {'amplitude': {'uniform': [0.0, 40.0]},
                                    'frequency': {'choice': [0.1, 0.5]},
                                    'direction': [1.0, -1.0, 0.0], 'start': 1.0, 'end': 3.0}},
            'success': {'final_position_error': 30.0, 'final_tilt_error_deg': 30.0,
                        'never_flipped': True}}
    spec.update(extra)
    path = tmp / 'spec.yaml'
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def campaign_cmd(*args: str) -> list[str]:
    return [str(ROOT / 'scripts' / 'campaign'), *args, '--quiet']


def rows_of(out: pathlib.Path) -> list[dict]:
    rows = pq.read_table(out / 'results.parquet').to_pylist()
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def same(a: list[dict], b: list[dict]) -> bool:
    def norm(v):
        return 'nan' if isinstance(v, float) and math.isnan(v) else v
    return [{k: norm(v) for k, v in r.items()} for r in a] == \
        [{k: norm(v) for k, v in r.items()} for r in b]


def test_a_case_is_the_same_draw_whatever_the_order(tmp_path):
    spec = campaign.load_spec(spec_file(tmp_path))
    forward = [campaign.case_scenario(spec, i) for i in range(8)]
    backward = [campaign.case_scenario(spec, i) for i in reversed(range(8))][::-1]
    assert forward == backward
    assert [d['mission.azimuth_deg'] for d, _ in forward] == [-60.0, 0.0] * 4  # the grid
    other = campaign.load_spec(spec_file(tmp_path, seed=8))
    assert [campaign.case_scenario(other, i) for i in range(8)] != forward
    for d, data in forward:  # every draw is in the scenario the case runs
        assert len(data['failures']) == d['failures.count']
        assert data['world']['wind']['amplitude'] == d['world.wind.amplitude']
        agents = sorted(f['agent'] for f in data['failures'])
        if len(agents) == 2:  # neighbours on the ring of 7 anchors: 1; 1 and 7 are neighbours
            gap = abs(agents[0] - agents[1])
            assert d['failures.min_ring_gap'] == min(gap, 7 - gap)


def test_wilson_interval():
    lo, hi = campaign_report.wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    assert campaign_report.wilson(0, 10)[0] == 0.0 and campaign_report.wilson(10, 10)[1] == 1.0
    lo, hi = campaign_report.wilson(81, 100)
    assert (round(lo, 3), round(hi, 3)) == (0.722, 0.875)


@pytest.mark.slow
def test_same_rows_on_one_and_two_workers_and_the_report_counts_them(tmp_path):
    spec = spec_file(tmp_path)
    for workers in ('1', '2'):
        res = subprocess.run(campaign_cmd(str(spec), '--out', str(tmp_path / workers),
                                          '--workers', workers), capture_output=True,
                             text=True, timeout=600)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    one, two = rows_of(tmp_path / '1'), rows_of(tmp_path / '2')
    assert [r['index'] for r in one] == list(range(8))
    assert same(one, two)
    # scripts/campaign-report --compare says so too, and finds a changed value
    cmp = [str(ROOT / 'scripts/campaign-report'), str(tmp_path / '1'), '--compare']
    res = subprocess.run([*cmp, str(tmp_path / '2')], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and 'identical: 8 cases' in res.stdout, res.stdout + res.stderr
    table = pq.read_table(tmp_path / '2/results.parquet').to_pylist()
    table[3]['s.final_position_error'] += 1e-12
    (tmp_path / '3').mkdir()
    pq.write_table(pa.Table.from_pylist(table), tmp_path / '3/results.parquet')
    res = subprocess.run([*cmp, str(tmp_path / '3')], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and 'case 3: s.final_position_error' in res.stdout, res.stdout
    # every JSON file a campaign writes is strict JSON (rows with NaN once held bare NaN)
    from helpers.runs import strict_json_problems
    assert not strict_json_problems(tmp_path / '1', tmp_path / '2', ROOT / 'swarmlift_viewer')
    assert (tmp_path / '1/spec.yaml').exists() and \
        json.loads((tmp_path / '1/version.json').read_text())['dask']
    # the report, rebuilt from the results alone, counts what the rows say
    (tmp_path / '1/report.md').unlink()
    rep = subprocess.run([str(ROOT / 'scripts/campaign-report'), str(tmp_path / '1')],
                         capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr
    text = (tmp_path / '1/report.md').read_text()
    k = sum(r['success'] for r in one)
    assert f'| all | 8 | {k} |' in text
    for count in (0, 1, 2):
        members = [r for r in one if r['p.failures.count'] == count]
        if members:
            assert f'| {count} | {len(members)} | {sum(r["success"] for r in members)} |' \
                in text
    assert (tmp_path / '1/success_by_failures_count.png').stat().st_size > 1000


def wait_for_rows(out: pathlib.Path, k: int, child: subprocess.Popen) -> pathlib.Path:
    """Until the campaign's journal holds k rows (the campaign still running)."""
    journal = out / 'rows.jsonl'
    deadline = time.monotonic() + 300
    while not (journal.exists() and journal.read_text().count('\n') >= k):
        assert time.monotonic() < deadline and child.poll() is None
        time.sleep(0.05)
    return journal


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_separate_scheduler_and_workers_and_a_worker_killed(tmp_path):
    dask = str(ROOT / '.venv/bin/dask')
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [dask, 'worker', address, '--nthreads', '1', '--no-nanny', '--no-dashboard',
                 '--host', '127.0.0.1'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
        # both workers in before the campaign connects (it says how many it found; a clean
        # clone's first start of them once had only one registered by then)
        from distributed import Client
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        out = tmp_path / 'out'
        child = subprocess.Popen(campaign_cmd(str(spec_file(tmp_path, cases=12, duration=10.0)),
                                              '--out', str(out), '--scheduler', address),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        journal = wait_for_rows(out, 2, child)
        victim = json.loads(journal.read_text().splitlines()[0])['worker_pid']
        assert victim in (procs[1].pid, procs[2].pid)
        os.kill(victim, signal.SIGKILL)  # a worker dies, maybe in the middle of a case
        text, _ = child.communicate(timeout=600)
        assert child.returncode == 0, text[-3000:]
        assert f'dask scheduler {address}, 2 workers' in text
        rows = rows_of(out)
        assert [r['index'] for r in rows] == list(range(12))
        assert not any(r['error'] for r in rows), [r['error'] for r in rows]
        ref = campaign.run_case(campaign.load_spec(out / 'spec.yaml'), 5)
        assert same([{k: v for k, v in ref.items() if k not in VOLATILE}], [rows[5]])
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.mark.long
@pytest.mark.slow
def test_ctrl_c_keeps_the_rows_and_resume_runs_each_case_once(tmp_path):
    # enough cases that the Ctrl-C lands in the middle on a busy machine too
    spec = spec_file(tmp_path, cases=40, duration=8.0)
    out = tmp_path / 'out'
    child = subprocess.Popen(campaign_cmd(str(spec), '--out', str(out)),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    journal = wait_for_rows(out, 3, child)
    child.send_signal(signal.SIGINT)
    text, _ = child.communicate(timeout=120)
    assert child.returncode == 130, text[-2000:]
    kept = [json.loads(line)['index'] for line in journal.read_text().splitlines()]
    assert 3 <= len(kept) < 40 and len(set(kept)) == len(kept)
    assert len(pq.read_table(out / 'results.parquet')) == len(kept)  # what was done is kept
    again = subprocess.run(campaign_cmd(str(spec), '--out', str(out)), capture_output=True,
                           text=True, timeout=60)
    assert again.returncode == 2 and '--resume' in again.stderr  # never silently redone
    res = subprocess.run(campaign_cmd(str(spec), '--out', str(out), '--resume'),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    indexes = [json.loads(line)['index'] for line in journal.read_text().splitlines()]
    assert sorted(indexes) == list(range(40))  # every case exactly once
    assert [r['index'] for r in rows_of(out)] == list(range(40))


@pytest.mark.slow
def test_a_case_that_raises_or_kills_its_worker_is_a_row(tmp_path, monkeypatch):
    # k_t of 1e9 N/m blows the fixed-step physics up: the case raises
    spec = spec_file(tmp_path, cases=6, vary={'physics.k_t': {'choice': [10073.0, 1e9]}})
    monkeypatch.setenv(campaign.DIE_ON, '4')  # case 4's worker dies, again on its retry
    out = tmp_path / 'out'
    res = subprocess.run(campaign_cmd(str(spec), '--out', str(out)), capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    rows = {r['index']: r for r in rows_of(out)}
    assert sorted(rows) == list(range(6))
    blown = [i for i, r in rows.items() if r['p.physics.k_t'] == 1e9 and i != 4]
    assert blown and all(rows[i]['error'] and not rows[i]['success'] for i in blown)
    assert 'KilledWorker' in rows[4]['error'] and not rows[4]['success']
    assert all(not rows[i]['error'] for i in rows if rows[i]['p.physics.k_t'] != 1e9 and i != 4)
    assert 'Cases that raised: ' in (out / 'report.md').read_text()


def test_a_bad_spec_names_every_problem_and_starts_nothing(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({
        'base': str(NOMINAL), 'seed': -1, 'cases': 0, 'colour': 'red',
        'vary': {'mission.azimuth_deg': {'uniform': [10, 0]}, 'azimuth': 1,
                 'failures': {'count': {'poisson': 3}}},
        'success': {'final_position_error': 'small', 'happiness': 1}}))
    out = tmp_path / 'out'
    res = subprocess.run(campaign_cmd(str(path), '--out', str(out)), capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2
    for problem in ('colour: unknown key', 'seed: must be an integer >= 0',
                    'cases: must be an integer >= 1', 'vary.mission.azimuth_deg.uniform: hi '
                    'must be >= lo', 'vary.azimuth: a scenario key', 'vary.failures.at: missing',
                    'vary.failures.count: a distribution is one of',
                    'success.final_position_error: must be a number',
                    'success.happiness: unknown criterion'):
        assert problem in res.stderr, (problem, res.stderr)
    assert not out.exists()
    # a value the scenario refuses is named with its case
    path.write_text(yaml.safe_dump({'base': str(NOMINAL), 'cases': 3,
                                    'vary': {'physics.m_P': {'uniform': [-5.0, -1.0]}},
                                    'success': {'never_flipped': True}}))
    res = subprocess.run(campaign_cmd(str(path), '--out', str(out)), capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and 'case 0: physics.m_P: must be > 0' in res.stderr, res.stderr
    assert not out.exists()
    # --law flies every case with a law: an unknown one is named before anything starts
    path.write_text(yaml.safe_dump({'base': str(NOMINAL), 'cases': 1, 'duration': 0.1,
                                    'success': {'never_flipped': True}}))
    res = subprocess.run(campaign_cmd(str(path), '--out', str(out), '--law', 'nope'),
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "--law: unknown law 'nope'" in res.stderr, res.stderr
    assert not out.exists()


def test_a_spec_extends_another_and_overrides_what_it_names(tmp_path):
    """A spec extends one beside it or a shipped one by name: mappings merge, the rest is
    replaced; a spec it cannot find, or a cycle, is named."""
    (tmp_path / 'parent.yaml').write_text(yaml.safe_dump({
        'name': 'parent', 'base': str(NOMINAL), 'seed': 3, 'cases': 10,
        'vary': {'mission.azimuth_deg': {'uniform': [-70.0, -50.0]}},
        'success': {'final_position_error': 1.0, 'never_flipped': True}}))
    child = tmp_path / 'child.yaml'
    child.write_text(yaml.safe_dump({'extends': 'parent.yaml', 'name': 'child',
                                     'base': 'case3_failure',
                                     'success': {'final_position_error': 2.0}}))
    spec = campaign.load_spec(child)
    assert (spec.name, spec.seed, spec.cases) == ('child', 3, 10)
    assert spec.base.name == 'case3_failure.yaml'
    assert spec.success == {'final_position_error': 2.0, 'never_flipped': True}
    assert 'extends' not in spec.raw   # a results folder's spec.yaml stands alone
    shipped = tmp_path / 'shipped.yaml'
    shipped.write_text('extends: envelope_latency\nname: x\nbase: nominal\n')
    assert dict(campaign.load_spec(shipped).grids)['links.state_latency'] == \
        [0.0, 0.02, 0.05, 0.1, 0.2, 0.3]
    child.write_text('extends: nowhere\n')
    with pytest.raises(campaign.SpecError, match='extends: nowhere: no such campaign spec'):
        campaign.load_spec(child)
    child.write_text('extends: child.yaml\n')
    with pytest.raises(campaign.SpecError, match='cycle'):
        campaign.load_spec(child)


def test_the_shipped_campaigns_are_valid():
    folder = ROOT / 'swarmlift_experiments/campaigns'
    specs = sorted(folder.glob('*.yaml'))
    assert {p.stem for p in specs} >= {'agent_failures', 'wind'}
    for p in specs:
        spec = campaign.load_spec(p)
        assert spec.cases >= 300, p
    assert sys.modules['swarmlift_experiments.campaign'] is campaign


@pytest.mark.long
@pytest.mark.slow
def test_verify_distributed_runs_cases_through_the_ros_system(tmp_path):
    # the failures well before the end: one at 2.74 s of a 3 s case was never declared on a
    # busy machine, the mission over before the launcher heard its time (paired's test below)
    spec = spec_file(tmp_path, cases=3)
    data = yaml.safe_load(spec.read_text())
    data['vary']['failures']['at'] = {'uniform': [0.5, 1.5]}
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / 'out'
    res = subprocess.run(campaign_cmd(str(spec), '--out', str(out), '--verify-distributed', '2'),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert 'verify: 2 of 2 cases equal through the ROS system' in res.stdout
    assert res.stdout.count('distributed summary equals the in-process one') == 2
    assert len(list((out / 'verify').glob('case_*/summary.json'))) == 2


def test_verify_pairs_each_scheduled_failure_with_its_agents_later_loss():
    from swarmlift_experiments.campaign.verify import paired
    scheduled = [{'agent': 3, 'at': 2.74}, {'agent': 6, 'at': 2.30}]
    pairs, missed = paired(scheduled, [{'agent': 6, 'at': 2.43}])
    assert pairs == [({'agent': 6, 'at': 2.30}, {'agent': 6, 'at': 2.43})]
    assert missed == [{'agent': 3, 'at': 2.74}]
    # a loss declared before its failure is not its declaration
    assert paired([{'agent': 1, 'at': 1.0}], [{'agent': 1, 'at': 0.5}]) == \
        ([], [{'agent': 1, 'at': 1.0}])
    assert paired([], []) == ([], [])


def test_what_failed_names_each_failure_mode_of_a_run():
    from swarmlift_experiments.campaign.case import failure_modes
    from swarmlift_experiments.campaign.report import what_failed
    t = np.arange(200) * 0.05                     # 180 samples after the first second
    tensions = np.full((len(t), 3), 50.0)
    tensions[100:120, 1] = 0.0                    # cable 2 slack for 1 s of 9
    lost = np.zeros((len(t), 3), bool)
    thrust = np.full((len(t), 3), 40.0)
    thrust[40:41, 0] = 80.0                       # one sample at T_max: under the 1 % share
    traj = {'t': t, 'tensions': tensions, 'lost': lost, 'thrust': thrust}
    summary = {'min_obstacle_to_payload': 0.0, 'min_obstacle_to_agents': 3.0,
               'min_obstacle_to_cables': 2.0}
    modes = failure_modes(traj, summary, min_bz=0.5, t_max=80.0)
    assert modes['cable_slack'] and modes['obstacle_hit'] and not modes['flipped']
    assert not modes['saturated'] and modes['saturated_share'] == pytest.approx(1 / 180)
    assert modes['slack_share'] == pytest.approx(20 / 180)
    thrust[40:44, 0] = 80.0                       # 4 of 180: over it
    assert failure_modes(traj, summary, 0.5, 80.0)['saturated']
    lost[:, 1] = True                             # a lost agent's slack cable is no failure
    assert not failure_modes(traj, summary, 0.5, 80.0)['cable_slack']
    rows = [{'success': True}, {'success': False, 'fail.cable_slack': True},
            {'success': False, 'fail.flipped': True, 'fail.cable_slack': True,
             'ok.never_flipped': False, 'ok.final_position_error': False},
            {'success': False, 'error': 'PhysicsError: state became non-finite'},
            {'success': False, 'ok.final_position_error': False}]
    assert what_failed(rows) == ('flipped 1, cable slack 2, raised 1; missed '
                                 'final_position_error 2, never_flipped 1')
    assert what_failed(rows[:1]) == '-'


def test_a_spec_varies_the_base_and_the_law_on_the_same_draws(tmp_path):
    """One spec flies the paper's cases and both laws: cases 2j and 2j + 1 draw the same values
    and differ only in the law; each base has its own success criteria where the spec says."""
    path = tmp_path / 's.yaml'
    spec_raw = {'name': 's', 'base': str(NOMINAL), 'seed': 5, 'cases': 16,
                'vary': {'base': {'grid': ['nominal', 'case3_failure']},
                         'law': {'grid': ['paper', 'robust']},
                         'mission.azimuth_deg': {'uniform': [-70.0, -50.0]},
                         'links.state_latency': {'grid': [0.0, 0.1]}},
                'success': {'final_position_error': 1.0, 'never_flipped': True},
                'success_for': {'case3_failure': {'final_position_error': 2.0}}}
    path.write_text(yaml.safe_dump(spec_raw))
    spec = campaign.load_spec(path)
    seen = set()
    for j in range(8):
        a, b = (campaign.case_scenario(spec, i) for i in (2 * j, 2 * j + 1))
        assert (a[0]['law'], b[0]['law']) == ('paper', 'robust')
        assert {k: v for k, v in a[0].items() if k != 'law'} == \
            {k: v for k, v in b[0].items() if k != 'law'}
        assert (a[1]['law'], b[1]['law']) == ('paper', 'robust')
        assert a[1]['failures'] == b[1]['failures'] == \
            ([{'agent': 1, 'at': 10.0}] if a[0]['base'] == 'case3_failure' else [])
        want = 2.0 if a[0]['base'] == 'case3_failure' else 1.0
        assert spec.success_of(a[0])['final_position_error'] == want
        seen.add((a[0]['base'], a[0]['links.state_latency']))
    assert len(seen) == 4   # every base with every latency
    assert len({campaign.draws(spec, i)['mission.azimuth_deg'] for i in range(16)}) == 8
    spec_raw['vary'].update(base={'grid': ['nominal', 'nowhere']}, law={'grid': ['paper', 'x']})
    spec_raw['success_for'] = {'nominal': {'settle': 3}}
    path.write_text(yaml.safe_dump(spec_raw))
    with pytest.raises(campaign.SpecError) as err:
        campaign.load_spec(path)
    text = '\n'.join(err.value.errors)
    assert 'vary.base' in text and 'nowhere' in text, text
    assert "vary.law: unknown law 'x': known are paper, robust" in text, text
    assert 'success_for.nominal: success.settle: unknown criterion' in text, text


def test_a_spec_that_varies_the_law_refuses_the_law_flag(tmp_path, capsys):
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump({
        'name': 's', 'base': str(NOMINAL), 'cases': 2, 'vary': {'law': {'grid': ['paper']}},
        'success': {'final_position_error': 1.0}}))
    from swarmlift_experiments.campaign import cli
    assert cli.main([str(path), '--law', 'robust', '--quiet']) == 2
    assert 'the spec varies the law itself' in capsys.readouterr().err


def test_an_ablation_varies_the_law_params_on_the_same_draws(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump({
        'name': 's', 'base': str(NOMINAL), 'seed': 5, 'cases': 6,
        'vary': {'law': 'robust', 'law_params': {'grid': [{}, {'kd_xy': 0.0}, {'kd_z': 16.0}]},
                 'mission.azimuth_deg': {'uniform': [-70.0, -50.0]}},
        'success': {'final_position_error': 1.0}}))
    spec = campaign.load_spec(path)
    cases = [campaign.case_scenario(spec, i) for i in range(6)]
    assert [c[1]['law_params'] for c in cases[:3]] == [{}, {'kd_xy': 0.0}, {'kd_z': 16.0}]
    assert cases[1][0]['law_params'] == '{"kd_xy": 0.0}'   # a label a report groups by
    assert len({c[0]['mission.azimuth_deg'] for c in cases[:3]}) == 1
    assert cases[0][0]['mission.azimuth_deg'] != cases[3][0]['mission.azimuth_deg']


def test_a_spec_varies_the_engine_and_the_law_on_the_same_draws(tmp_path):
    """The engines are compared as the laws are: cases 4j .. 4j + 3 fly one draw, each law on
    each engine (shipped: engines_realistic), and the case's scenario names its engine."""
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump({
        'name': 's', 'base': str(NOMINAL), 'seed': 5, 'cases': 8,
        'vary': {'physics.engine': {'grid': ['lumped', 'mujoco']},
                 'law': {'grid': ['paper', 'robust']},
                 'mission.azimuth_deg': {'uniform': [-70.0, -50.0]},
                 'links.seed': {'int': [0, 1000]}},
        'success': {'final_position_error': 1.0}}))
    spec = campaign.load_spec(path)
    cases = [campaign.case_scenario(spec, i) for i in range(8)]
    assert {(c[0]['physics.engine'], c[0]['law']) for c in cases[:4]} == {
        ('lumped', 'paper'), ('lumped', 'robust'), ('mujoco', 'paper'), ('mujoco', 'robust')}
    assert [c[1]['physics']['engine'] for c in cases[:4]] == [c[0]['physics.engine']
                                                              for c in cases[:4]]
    for key in ('mission.azimuth_deg', 'links.seed'):
        assert len({c[0][key] for c in cases[:4]}) == 1, key
        assert cases[0][0][key] != cases[4][0][key], key
