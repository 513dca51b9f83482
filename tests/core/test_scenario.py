"""Scenario files (swarmlift.scenario): validation that names the field, value and range; extends;
the shipped values; the failure schedule."""

import copy
import math

import numpy as np
import pytest

from conftest import ROOT
from swarmlift import scenario, scenario_checks
from swarmlift import scenario as scn
from swarmlift.failures import FailureKind, FailureSchedule
from swarmlift.scenario import ScenarioError
from swarmlift_ros import scenarios as shipped


def _bad(mutate):
    data = scn.read_raw(shipped.resolve('nominal'))
    data = copy.deepcopy(data)
    mutate(data)
    return scenario_checks.validate(data)


@pytest.mark.parametrize('mutate,needle', [
    (lambda d: d['physics'].update(n=2), 'physics.n: must be an integer >= 3'),
    (lambda d: d['physics'].update(m_P=-20.0), 'physics.m_P: must be > 0'),
    (lambda d: d['physics'].update(k_t=float('nan')), 'physics.k_t: must be a finite number'),
    (lambda d: d['control'].update(Kp=[1, 2]), 'control.Kp: must be a list of 3'),
    (lambda d: d['control'].update(gain=3), 'control.gain: unknown key'),
    (lambda d: d.update(extra={}), 'extra: unknown section'),
    (lambda d: d['sim'].update(physics_dt=0.0003), 'sim.physics_dt: physics dt (0.0003 s) '
                                                   'must divide the control period'),
    (lambda d: d['mission'].update(elevation_deg=120), 'mission.elevation_deg: must be in'),
    (lambda d: d['mission'].pop('goal'), 'mission.goal: missing'),
    (lambda d: d.update(failures=[{'agent': 9, 'at': 1}]), 'failures[0].agent'),
    (lambda d: d['world'].update(wind={'amplitude': 1}), 'world.wind.frequency: missing'),
    (lambda d: d['world'].update(obstacles=[[1, 2]]), 'world.obstacles[0]'),
])
def test_scenario_validation_names_field_value_and_range(mutate, needle):
    errors = _bad(mutate)
    assert any(needle in e for e in errors), errors


def test_scenario_reports_all_errors_at_once(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('extends: %s\nphysics: {n: 1, m: -1}\ncontrol: {L_S: 0}\n' %
                 (shipped.shipped_dir() / 'nominal.yaml'))
    with pytest.raises(scn.ScenarioError) as exc:
        scn.load(f)
    assert len(exc.value.errors) == 3
    with pytest.raises(scn.ScenarioError, match='shipped'):
        shipped.load_scenario('no_such_scenario')


def test_a_scenario_extends_a_shipped_one_by_name(tmp_path):
    """``extends: nominal`` in a file of one's own, anywhere: the shipped scenario (a file of
    that name beside it first); a name that is neither says where it looked."""
    f = tmp_path / 'mine.yaml'
    f.write_text('extends: nominal\nname: mine\nphysics: {n: 5}\n')
    sc = shipped.load_scenario(f)
    base = shipped.load_scenario('nominal')
    assert sc.name == 'mine' and sc.physics.n == 5 and sc.physics.k_t == base.physics.k_t
    assert shipped.read_scenario_raw(f)['control'] == base.raw['control']
    (tmp_path / 'nominal.yaml').write_text(f'extends: {shipped.resolve("nominal")}\n'
                                           'physics: {n: 4}\n')
    assert shipped.load_scenario(f).physics.n == 5
    # the file beside it wins
    assert shipped.load_scenario(tmp_path / 'nominal.yaml').physics.n == 4
    f.write_text('extends: no_such_base\n')
    with pytest.raises(scn.ScenarioError, match='extends: no_such_base: no such scenario '
                       'beside mine.yaml or among'):
        shipped.load_scenario(f)
    with pytest.raises(scn.ScenarioError, match='extends: no_such_base: no such scenario '
                       'beside mine.yaml'):
        scn.load(f)   # the core alone knows no shipped scenarios


def test_shipped_scenarios_load_with_paper_values():
    sc = shipped.load_scenario('case1_obstacle')
    assert sc.physics.n == 7 and sc.physics.k_t == 10073 and sc.substeps == 40
    np.testing.assert_array_equal(sc.obstacles, [[6, 11, 10]])
    np.testing.assert_array_equal(sc.control.Kd, [0, 0, 8])
    assert sc.control.cable_length == 4.5
    assert shipped.load_scenario('case2_wind').wind.force(50.5) == pytest.approx(
        20 * np.array([1, -1, 0]) / math.sqrt(2))
    assert shipped.load_scenario('case3_failure').failures[0].agent == 1


NOMINAL = ROOT / 'swarmlift' / 'scenarios' / 'nominal.yaml'


def _scenario(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(f'extends: {NOMINAL}\n{text}')
    return path


# --- scenario files ---------------------------------------------------------------------------
def test_a_key_given_twice_is_an_error_naming_it_and_both_lines(tmp_path):
    path = tmp_path / 'dup.yaml'
    path.write_text(f'extends: {NOMINAL}\nphysics:\n  k_t: 10073.0\n  m: 1.3\n  k_t: 5.0\n')
    with pytest.raises(ScenarioError) as err:
        scenario.load(path)
    assert 'k_t: given twice in one mapping (lines 3 and 5)' in str(err.value)
    assert str(path) in str(err.value)
    # the same key in two different mappings is fine
    path.write_text(f'extends: {NOMINAL}\nphysics: {{n: 7}}\nmission: {{duration: 5.0}}\n'
                    'sim: {loss_timeout: 0.5}\ncontrol: {k_z: 2.0}\n')
    assert scenario.load(path).physics.n == 7


def test_overlapping_failures_of_one_agent_are_refused(tmp_path):
    path = _scenario(tmp_path, 'failures:\n  - {agent: 1, at: 30}\n'
                     '  - {agent: 1, at: 10, restart_at: 20}\n  - {agent: 1, at: 15}\n'
                     '  - {agent: 2, at: 10, restart_at: 20}\n  - {agent: 2, at: 20}\n')
    with pytest.raises(ScenarioError) as err:
        scenario.load(path)
    # agent 1: lost 10-20 (entry 1), 15 falls inside, and from 15 on it is lost for good;
    # agent 2 back at 20 and lost again at 20: fine
    assert err.value.errors == [
        'failures[2]: agent 1 is already lost at 15.0 (failures[1]: from 10.0 until 20.0)',
        'failures[0]: agent 1 is already lost at 30.0 (failures[2]: from 15.0 for good)']


def test_one_failure_schedule_for_both_runners(tmp_path):
    sc = scenario.load(_scenario(tmp_path, 'failures:\n  - {agent: 1, at: 3.0}\n'
                                 '  - {agent: 1, at: 1.0, restart_at: 2.0}\n'))
    sched = FailureSchedule(sc.failures)
    assert [(e.t, e.agent, e.kind) for e in sched.due(10.0)] == [
        (1.0, 1, FailureKind.LOSE), (2.0, 1, FailureKind.RESTART), (3.0, 1, FailureKind.LOSE)]
    assert not sched
    # in-process: lost from 1 to 2 s, flying again, lost for good from 3 s (before: the second
    # entry cleared the loss of the first on every tick, so the agent flew after 3 s)
    from swarmlift import inprocess
    lost = inprocess.run(sc, duration=4.0).traj['lost'][:, 0]
    t = np.arange(lost.size) * 0.1
    want = ((t >= 1.0 - 1e-9) & (t < 2.0 - 1e-9)) | (t >= 3.0 - 1e-9)
    np.testing.assert_array_equal(lost, want)


@pytest.mark.parametrize('goal, at', [([30.0, 0.0, 10.0], 'at it'),
                                      ([31.0, 1.0, 11.0], 'inside its range')])
def test_a_goal_at_an_obstacle_or_inside_its_repulsion_range_is_refused(goal, at):
    """The obstacle field (Eq. 45) pushes the swarm out of L_o around each point: a goal there
    cannot be reached (it flew 150 s to a 10.7 m error)."""
    data = copy.deepcopy(scn.read_raw(shipped.resolve('nominal')))
    data['world'] = {'obstacles': [[30.0, 0.0, 10.0]]}
    data['mission']['goal'] = goal
    with pytest.raises(ScenarioError, match='inside its repulsion range'):
        scn.build(data)
    data['mission']['goal'] = [30.0, 0.0 + 3.5, 10.0]   # beyond L_o = 3 m: a goal
    scn.build(data)


@pytest.mark.parametrize('name', ['../../../../somewhere/x', '/somewhere/x', '.hidden', ''])
def test_a_scenario_name_is_a_label_and_never_a_path(name, tmp_path, monkeypatch):
    """A run folder is always under runs/ (it was made outside it, and runs/latest kept the
    old run)."""
    from swarmlift_sandbox.runfolder import RUNS_ENV, RunFolder
    monkeypatch.setenv(RUNS_ENV, str(tmp_path / 'runs'))
    run = RunFolder.new(name)
    assert run.path.parent == tmp_path / 'runs' and not run.path.name.startswith('.')
    run.create()
    run.mark_latest()
    assert (tmp_path / 'runs' / 'latest').resolve() == run.path.resolve()
