"""A whole delivery: its plan (swarmlift.plan), its scenario keys, and the shipped `delivery`
flown in-process to its targets, with and without an agent lost during the lift (the
distributed run's equality is in tests/system/test_missions.py)."""

import math

import numpy as np
import pytest

from swarmlift import inprocess, metrics, plan
from swarmlift import scenario as scn
from swarmlift_ros import scenarios as shipped

DELIVERY = shipped.load_scenario('delivery')


def _plan() -> plan.Plan:
    return plan.of_mission(DELIVERY.mission)


def test_the_plan_moves_between_rests_through_every_stop_in_its_phases():
    pl = _plan()
    ts = np.arange(0.0, pl.t_landed + 5.0, 0.01)
    at = [pl.at(t) for t in ts]
    p = np.array([a[0] for a in at])
    v = np.array([a[1] for a in at])
    n = np.array([a[2] for a in at])
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # continuous, and its rate is its derivative
    assert np.abs(np.diff(p, axis=0)).max() < 0.02
    np.testing.assert_allclose(np.gradient(p, ts, axis=0)[1:-1], v[1:-1], atol=2e-3)
    # at rest at the start of every move and at every stop it names
    for seg in pl.segments:
        for t in (seg.t0, seg.t1):
            q, rate, _ = pl.at(t)
            assert np.allclose(rate, 0.0, atol=1e-12)
    ends = [seg.p1 for seg in pl.segments]
    m = DELIVERY.mission
    for q, _, _ in m.waypoints:
        assert tuple(q) in ends
    # up off the ground first, down to where it rests (a little below) last
    first, last = pl.segments[0], pl.segments[-1]
    assert first.p1[:2] == first.p0[:2] and first.p1[2] > first.p0[2]
    assert last.p1[:2] == tuple(m.goal[:2]) and last.p1[2] < m.rest_height
    assert last.n1 == plan.UP
    # the phases in their order, and the weight share taken up and let go of smoothly
    phases = [pl.phase(t) for t in ts]
    order = [ph for i, ph in enumerate(phases) if i == 0 or phases[i - 1] != ph]
    assert order == list(plan.PHASES)
    share = np.array([pl.share(t) for t in ts])
    assert share[0] == 0.0 and share[-1] == 0.0 and share.max() == 1.0
    rise, fall = ts < pl.t_carry, ts >= pl.t_release
    assert np.all(np.diff(share[rise]) >= 0) and np.all(np.diff(share[fall]) <= 0)


def test_a_plan_without_the_ground_flies_from_the_air_and_a_lift_needs_a_ground():
    mission = scn.with_changes(shipped.load_scenario('nominal').raw,
                               {'law': 'robust', 'mission.waypoints': [{'goal': [5, 0, 5]}]})
    pl = plan.of_mission(mission.mission)
    assert pl.phase(0.0) == 'carry' and pl.share(0.0) == 1.0
    assert pl.t_release == math.inf
    with pytest.raises(ValueError, match='ground'):
        plan.Plan((0, 0, 0), [((1, 0, 0), plan.UP)], lift_off=True, set_down=False)


@pytest.mark.parametrize('change,says', [
    ({'world.ground': None}, 'lift_off and set_down need a ground'),
    ({'law': 'paper'}, "the paper's law does not fly"),
    ({'mission.waypoints': [{'goal': [1, 2, 3]}] * 9}, 'at most 8'),
    ({'mission.waypoints': [{'goal': [1, 2]}]}, 'waypoints[0].goal'),
    ({'mission.waypoints': [{'goal': [1, 2, 3], 'speed': 2}]}, 'waypoints[0].speed'),
    ({'mission.lift_off': 'yes'}, 'mission.lift_off: must be true or false'),
    ({'world.ground': {'frequency': -1}}, 'world.ground.frequency'),
    ({'world.ground': {'frequency': 3000}}, 'too long for frequency'),
    ({'world.ground': {'mu': 1}}, 'world.ground.mu: unknown key'),
])
def test_a_bad_delivery_is_refused_naming_what_is_wrong(change, says):
    with pytest.raises(scn.ScenarioError, match=None) as err:
        scn.with_changes(DELIVERY.raw, change, 'delivery.yaml')
    assert says in str(err.value), str(err.value)


def test_the_shipped_delivery_meets_its_targets():
    sc = scn.with_changes(DELIVERY.raw, {'sim.output_rate': 100.0})   # every tick's tension
    res = inprocess.run(sc)
    d = metrics.delivery(sc, res.traj)
    assert d.lift_peak_tension_ratio <= 2.0
    assert d.set_down_error <= 0.2 and d.set_down_tilt_deg <= 5.0
    assert d.touch_down_speed <= 0.3
    assert d.agents_landed == 7
    assert d.landed_clearance >= 1.0 and d.landed_separation >= 1.0
    assert res.summary.final_position_error <= 0.2 and res.summary.agents_lost == 0
    # it lifted: the payload went up its lift height and through the waypoints
    z = res.traj['r_P'][:, 2]
    assert z.max() > 6.5
    for q, _, _ in sc.mission.waypoints:
        assert np.linalg.norm(res.traj['r_P'] - q, axis=1).min() < 0.8


def test_an_agent_lost_while_lifting_leaves_the_others_to_finish_the_delivery():
    """Agent 3's vehicle stops mid-lift (its failsafe cuts the motors): it falls beside the
    payload, hanging from its cable; the six take up the weight and set the payload down
    where it was to go, level, and land clear of it."""
    pl = _plan()
    at = 0.5 * (pl.t_lift + pl.t_carry)
    sc = scn.with_changes(DELIVERY.raw, {'failures': [{'agent': 3, 'at': at}]})
    res = inprocess.run(sc)
    d = metrics.delivery(sc, res.traj)
    assert res.summary.agents_lost == 1
    assert d.set_down_error <= 0.2 and d.set_down_tilt_deg <= 5.0
    assert d.touch_down_speed <= 0.3
    assert d.agents_landed == 6 and d.landed_clearance >= 1.0
    assert d.lift_peak_tension_ratio <= 2.0
