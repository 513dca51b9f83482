"""A whole delivery: its plan (swarmlift.plan), its scenario keys, and the shipped `delivery`
flown in-process to its targets, with and without an agent lost during the lift (the
distributed run's equality is in tests/system/test_missions.py)."""

import math

import numpy as np
import pytest

from swarmlift import goals, inprocess, metrics, plan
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


@pytest.mark.slow   # a whole mission in-process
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


@pytest.mark.slow   # a whole mission in-process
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


def test_a_replan_carries_on_from_where_and_as_fast_as_the_centre_moves():
    pl = _plan()
    t = pl.segments[2].t0 + 0.4 * pl.segments[2].duration   # mid-move
    p0, v0, n0 = pl.at(t)
    assert np.linalg.norm(v0) > 0.1
    new = pl.replan(t, [((-5.0, 5.0, 6.0), plan.UP)], False)
    p1, v1, n1 = new.at(t)
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    np.testing.assert_allclose(v1, v0, atol=1e-12)
    np.testing.assert_allclose(n1, n0, atol=1e-12)
    end = new.segments[-1]
    assert end.p1 == (-5.0, 5.0, 6.0) and np.allclose(new.at(end.t1)[1], 0.0)
    # a cancel comes to rest on the way it was going, smoothly
    held = pl.replan(t, [], False, cancel=True)
    stop = held.segments[-1]
    assert np.dot(np.subtract(stop.p1, p0), v0) > 0
    np.testing.assert_allclose(held.at(t)[1], v0, atol=1e-12)
    assert np.allclose(held.at(stop.t1)[1], 0.0) and held.phase(stop.t1 + 100) == 'carry'


def test_goals_while_lifting_landed_or_setting_down():
    pl = _plan()
    # during the lift: the lift goes on, the new stops follow it
    during = pl.replan(pl.t_lift + 1.0, [((3.0, 3.0, 5.0), plan.UP)], False)
    assert during.t_carry == pl.t_carry and during.segments[0] == pl.segments[0]
    assert during.segments[-1].p1 == (3.0, 3.0, 5.0)
    # while setting down, nothing changes, and it says why
    assert pl.goal_problem(pl.t_release + 1.0).startswith('the swarm is setting the payload')
    assert pl.replan(pl.t_release + 1.0, [((3.0, 3.0, 5.0), plan.UP)], False) is pl
    # landed: a goal lifts it off again from where it rests
    t = pl.t_landed + 5.0
    again = pl.replan(t, [((0.0, 0.0, 5.0), plan.UP)], True)
    assert again.lift_off and again.phase(t) == 'climb' and again.t_start == t
    assert again.start[:2] == pl.segments[-1].p1[:2]
    assert again.start[2] == DELIVERY.mission.rest_height


def test_a_waiting_plan_stays_landed_until_a_goal():
    sc = scn.with_changes(DELIVERY.raw, {'mission.wait_for_goals': True})
    pl = plan.of_mission(sc.mission)
    assert pl.phase(0.0) == pl.phase(1e6) == 'landed' and pl.share(5.0) == 0.0
    go = pl.replan(10.0, [((4.0, 0.0, 5.0), plan.UP)], False)
    assert go.phase(10.0) == 'climb' and go.t_lift == 10.0 + go.timing.climb


def test_scenario_goals_are_numbered_stamped_and_checked():
    sc = scn.with_changes(DELIVERY.raw, {'mission.wait_for_goals': True, 'goals': [
        {'at': 30.0, 'goal': [5, 0, 5], 'azimuth_deg': 10, 'elevation_deg': 80},
        {'at': 5.0, 'waypoints': [{'goal': [1, 1, 4]}], 'goal': [2, 2, 4], 'set_down': True},
        {'at': 40.0, 'cancel': True}]})
    assert [(g.seq, g.tick, g.cancel, len(g.stops)) for g in sc.goals] == [
        (1, 500, False, 2), (2, 3000, False, 1), (3, 4000, True, 0)]
    assert sc.goals[0].set_down and sc.goals[1].stops[0][1] == pytest.approx(math.radians(10))
    back = goals.Goal.of_flat(7, 12, sc.goals[0].flat(), 2, True, False)
    assert back.stops == sc.goals[0].stops and back.set_down
    assert goals.in_force(sc.goals, 2999) == 1 and goals.in_force(sc.goals, 3000) == 2
    # the entry of a goal, as a bag gives it back to a scenario
    assert sc.goals[1].as_dict(0.01) == {'at': 30.0, 'goal': [5.0, 0.0, 5.0],
                                         'azimuth_deg': pytest.approx(10.0),
                                         'elevation_deg': pytest.approx(80.0),
                                         'set_down': False}


@pytest.mark.parametrize('entry,says', [
    ({'at': 1.0, 'goal': [5000, 0, 5]}, "out of the world's bounds"),
    ({'at': 1.0, 'goal': [5, 0, 0.1]}, 'below where the payload rests'),
    ({'at': 1.0}, 'goals[0].goal: missing'),
    ({'at': 1.0, 'cancel': True, 'goal': [1, 1, 1]}, 'a cancel takes no goal'),
    ({'at': -1.0, 'goal': [1, 1, 1]}, 'goals[0].at'),
    ({'at': 1.0, 'goal': [1, 1, 5], 'speed': 3}, 'goals[0].speed: unknown key'),
])
def test_a_bad_goal_of_a_scenario_is_refused_naming_it(entry, says):
    with pytest.raises(scn.ScenarioError) as err:
        scn.with_changes(DELIVERY.raw, {'goals': [entry]}, 'delivery.yaml')
    assert says in str(err.value), str(err.value)


def test_goal_problems_name_every_reason():
    nan = float('nan')
    why = goals.problems([((nan, 0, 5), 0.0, 1.0), ((0, 0, 5), 0.0, 0.0)], True, False)
    assert any('not all finite' in w for w in why) and any('elevation 0' in w for w in why)
    assert any('no ground' in w for w in why)
    assert goals.problems([], False, True) == []
    assert goals.problems([], False, False) == ['no goal']
    assert 'at most 9' in goals.problems([((0, 0, 5), 0.0, 1.0)] * 10, False, False)[0]


def test_the_papers_law_takes_no_goals():
    from swarmlift import laws
    sc = shipped.load_scenario('nominal')
    law = inprocess.make_law(sc, 0)
    assert not law.accepts_goals
    with pytest.raises(laws.LawError, match='takes no goals'):
        law.goal(goals.Goal(1, 0, (((0.0, 0.0, 5.0), 0.0, 1.0),)))
    with pytest.raises(scn.ScenarioError, match="paper's law does not"):
        scn.with_changes(sc.raw, {'goals': [{'at': 1.0, 'goal': [1, 1, 5]}]})
