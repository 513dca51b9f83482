"""The paper's four cases to 150 s in-process, each within its bands, with and without the integral
leak."""

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from swarmlift import scenario as scn
from swarmlift_ros import scenarios as shipped


def _run(job):
    from swarmlift import inprocess
    name, changes = job
    raw = scn.read_raw(shipped.resolve(name))
    for section, values in changes.items():
        raw[section] = values if section == 'failures' else {**raw.get(section, {}), **values}
    res = inprocess.run(scn.build(raw))
    return job, res.traj, res.summary


NO_LEAK = {'control': {'integral_leak_time': 0.0}}


LEAK = {'control': {'integral_leak_time': 100.0}}


PAPER = ['nominal', 'case1_obstacle', 'case2_wind', 'case3_failure']


# agent 3 rejoins at the worst time of scripts/restart_scan with the paper's PID
LATE_REJOIN = {'failures': [{'agent': 3, 'at': 20.0, 'restart_at': 42.4}]}


@pytest.fixture(scope='module')
def paper_runs():
    """The paper's cases (as shipped), the same with the integral leak of restart.yaml, and
    restarts with and without the leak."""
    jobs = [(name, {}) for name in PAPER] + [(name, LEAK) for name in PAPER] + [
        ('restart', {}), ('restart', {**LATE_REJOIN, **NO_LEAK}), ('restart', LATE_REJOIN)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        out = {}
        for (name, changes), traj, summ in pool.map(_run, jobs):
            key = name if not changes else (name, repr(changes))
            out[key] = (traj, summ)
    return out


def _leak_key(name, changes=LEAK):
    return (name, repr(changes))


def _common_bands(s, pos_tol):
    assert s.final_position_error <= pos_tol
    assert abs(s.final_azimuth_deg - (-60)) <= 1.0
    assert abs(s.final_elevation_deg - 60) <= 3.0


@pytest.mark.slow
def test_nominal_meets_bands(paper_runs):
    traj, s = paper_runs['nominal']
    _common_bands(s, 0.1)
    assert s.duration == pytest.approx(150.0)
    assert 80 < s.settle_time_position < 120  # about 100 s (design.md)


@pytest.mark.slow
def test_case1_obstacle_avoided(paper_runs):
    traj, s = paper_runs['case1_obstacle']
    _common_bands(s, 0.1)
    assert s.min_obstacle_to_payload > 0.0  # never inside the payload cylinder
    assert s.min_obstacle_to_agents > 1.0
    # the swarm did swerve: the path differs from the nominal one by metres
    dev = np.linalg.norm(traj['r_P'] - paper_runs['nominal'][0]['r_P'], axis=1)
    assert dev.max() > 2.0


@pytest.mark.slow
def test_case2_gust_deviation_decays(paper_runs):
    traj, s = paper_runs['case2_wind']
    _common_bands(s, 0.1)
    nom = paper_runs['nominal'][0]
    t = traj['t']
    dev = np.linalg.norm(traj['r_P'] - nom['r_P'], axis=1)
    assert dev[t < 50].max() == 0.0             # identical before the gust
    peak = dev[(t >= 50) & (t <= 62)].max()
    print(f'case 2: peak deviation from the nominal path {peak:.3f} m')
    assert peak > 0.1                            # the gust did push the payload
    assert dev[t >= 100].max() <= 0.05           # and the swarm brought it back


@pytest.mark.slow
def test_case3_failure_survived(paper_runs):
    traj, s = paper_runs['case3_failure']
    assert s.final_position_error <= 1.5
    assert abs(s.final_azimuth_deg - (-60)) <= 2.0
    assert abs(s.final_elevation_deg - 60) <= 3.0
    assert s.agents_lost == 1
    assert traj['R'][:, 2, 2].min() > 0.0        # never flips
    t, nodes = traj['t'], traj['nodes']
    after = t >= 20.0
    # agent 1 hangs a cable length below its anchor
    assert np.all(nodes[after, 0, -1, 2] < nodes[after, 0, 0, 2] - 4.0)


@pytest.mark.slow
@pytest.mark.parametrize('name', PAPER)
def test_paper_cases_keep_their_bands_with_the_integral_leak(paper_runs, name):
    # restart.yaml's departure from the paper costs none of the paper's claims
    _, s = paper_runs[_leak_key(name)]
    if name == 'case3_failure':
        assert s.final_position_error <= 1.5
        assert abs(s.final_azimuth_deg + 60) <= 2.0 and abs(s.final_elevation_deg - 60) <= 3.0
    else:
        _common_bands(s, 0.1)


@pytest.mark.slow
def test_restart_meets_nominal_bands_with_the_leak_and_not_without(paper_runs):
    equal_share = 28.0  # N: the static tension of one cable, m_P g / n plus two elements
    for key in ('restart', _leak_key('restart', LATE_REJOIN)):
        traj, s = paper_runs[key]
        _common_bands(s, 0.1)
        assert not traj['lost'][-1].any()
        assert traj['tensions'][-1][2] > 0.7 * equal_share, key
    # the paper's PID: the split of the load is a neutral mode of the integrals; the rejoined
    # agent keeps a small share and the payload ends off the goal by more than the band
    traj, s = paper_runs[_leak_key('restart', {**LATE_REJOIN, **NO_LEAK})]
    print(f'paper PID, rejoin at 42.4 s: error {s.final_position_error:.3f} m, agent 3 '
          f'carries {traj["tensions"][-1][2]:.1f} N')
    assert traj['tensions'][-1][2] < 0.4 * equal_share
    assert s.final_position_error > 0.1


@pytest.mark.slow
def test_realistic_flies_case_1_as_the_readme_says():
    """The shipped 'realistic' scenario: case 1 with every model of docs/vehicles.md on. The
    README's results row: the law brings the payload within a couple of metres of the goal, no
    agent is lost, and the payload's cylinder grazes the obstacle point."""
    from swarmlift import inprocess
    sc = shipped.load_scenario('realistic')
    assert sc.vehicle.multirotor and sc.estimate.on and sc.links.on
    assert sc.obstacles.tolist() == shipped.load_scenario('case1_obstacle').obstacles.tolist()
    s = inprocess.run(sc).summary
    assert 1.0 < s.final_position_error < 2.5, s
    assert abs(s.final_azimuth_deg - (-60)) < 6 and abs(s.final_elevation_deg - 60) < 6, s
    assert s.agents_lost == 0 and s.min_obstacle_to_payload < 0.5, s
