"""The robust law (swarmlift.robust_law): its parts one at a time, then the paper's cases and
a late link flown in-process against the paper's law (the distributed run's equality is in
tests/system/test_missions.py)."""

import copy
import math

import numpy as np
import pytest

from swarmlift import inprocess, laws
from swarmlift import scenario as scn
from swarmlift.controller import ControlParams, Mission
from swarmlift.robust_law import RobustLaw, tilt_to
from swarmlift_ros import scenarios as shipped

U_G = 40.0


RING = tuple((5.0 * math.cos(a), 5.0 * math.sin(a), 0.0)
             for a in np.linspace(0, 2 * math.pi, 7, endpoint=False))


def _law(anchor=(5.0, 0.0, 0.0), start=(15.0, 15.0, 10.0), formation=RING, **params
         ) -> RobustLaw:
    mission = Mission(goal=np.array(start), azimuth=math.radians(-60),
                      elevation=math.radians(60), n=7, start_centre=np.array(start))
    setup = laws.LawSetup(1, ControlParams(u_g=U_G), mission, 0.01, anchor, params,
                          formation)
    return laws.make('robust', setup)


def _obs(t, r, v=(0.0, 0.0, 0.0), neighbours=(), obstacles=()):
    return laws.Observation(t, tuple(r), tuple(v), list(neighbours), list(obstacles), t)


def test_the_slot_puts_the_anchor_where_the_commanded_attitude_has_it():
    n = tuple(Mission(np.zeros(3), math.radians(-60), math.radians(60), 7).normal)
    R = np.array(tilt_to(n))
    np.testing.assert_allclose(R @ [0, 0, 1], n, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    law = _law()
    slot = np.array([15.0, 15.0, 10.0]) + R @ [5.0, 0.0, 0.0] + [0, 0, 4.5]
    # at its slot, at rest, p at the goal: gravity compensation only, for tick after tick
    for k in range(3):
        u = law.update(_obs(0.01 * k, slot))
        np.testing.assert_allclose(u, (0.0, 0.0, U_G), atol=1e-9)
    # 3 m off in x: the pull is bounded to kp_xy sat_xy; 0.5 m low: kp_z 0.5 up
    u = _law().update(_obs(0.0, slot + [3.0, 0.0, -0.5]))
    np.testing.assert_allclose(u, (-1.0, 0.0, U_G + 4.0), atol=1e-9)


def test_the_pid_acts_on_its_own_estimate_low_passed():
    """A velocity estimate that jumps 1 m/s down at its slot: the damping follows it through
    the first-order state_filter (h / (tau + h) of it at the next tick), at once without it."""
    n = tuple(Mission(np.zeros(3), math.radians(-60), math.radians(60), 7).normal)
    slot = np.array([15.0, 15.0, 10.0]) + np.array(tilt_to(n)) @ [5.0, 0.0, 0.0] + [0, 0, 4.5]
    for tau in (0.1, 0.0):
        law = _law(state_filter=tau)
        law.update(_obs(0.0, slot))
        u = law.update(_obs(0.01, slot, v=(0.0, 0.0, -1.0)))
        a = 0.01 / (tau + 0.01)
        np.testing.assert_allclose(u, (0.0, 0.0, U_G + law.p.kd_z * a), atol=1e-9)
    assert _law().p.state_filter == 0.1
    # a state held again moves nothing; one 0.1 s after the last (nine lost) enters by its
    # stamps' interval: dt / (tau + dt), not a tick's share
    law = _law(state_filter=0.1)
    law.update(_obs(0.0, slot))
    held = law.update(_obs(0.0, slot, v=(0.0, 0.0, -1.0)))
    np.testing.assert_allclose(held, (0.0, 0.0, U_G), atol=1e-9)
    u = law.update(_obs(0.1, slot, v=(0.0, 0.0, -1.0)))
    np.testing.assert_allclose(u, (0.0, 0.0, U_G + law.p.kd_z * 0.5), atol=1e-9)


def test_an_obstacle_near_the_payload_pushes_the_agent_away_and_a_far_one_does_not():
    law = _law(anchor=(0.0, 0.0, 0.0), start=(0.0, 0.0, 0.0))
    above = np.array(law._offset)   # the agent on its slot over the payload's centre at 0
    # a point 1 m outside the payload's side, 3 m below its centre, 9 m from the agent: only the
    # payload's clearance acts (the agent's own repulsion reaches 6 m)
    side = (np.array(tilt_to(tuple(law._n))) @ [6.0, 0.0, -3.0]).tolist()
    u = law.update(_obs(0.0, above, obstacles=[side]))
    assert u[0] < -1.0 and abs(u[2] - U_G) < 1e-9, u
    u_far = _law(anchor=(0.0, 0.0, 0.0), start=(0.0, 0.0, 0.0)).update(
        _obs(0.0, above, obstacles=[[20.0, 0.0, 0.0]]))
    np.testing.assert_allclose(u_far, (0.0, 0.0, U_G), atol=1e-9)
    off = _law(anchor=(0.0, 0.0, 0.0), start=(0.0, 0.0, 0.0), clearance_force=0.0)
    np.testing.assert_allclose(off.update(_obs(0.0, above, obstacles=[side])), (0.0, 0.0, U_G),
                               atol=1e-9)


def test_unknown_or_bad_settings_are_named():
    with pytest.raises(laws.LawError, match=r"unknown law_params \['kq'\]"):
        _law(kq=1.0)
    with pytest.raises(laws.LawError, match='law_params.kd_z must be finite and >= 0'):
        _law(kd_z=-1.0)
    with pytest.raises(laws.LawError, match='law_params.sat_xy must be > 0'):
        _law(sat_xy=0.0)


def _run(name, law, duration=None, **over):
    data = copy.deepcopy(scn.read_raw(shipped.resolve(name)))
    data['law'] = law
    for key, value in over.items():
        scn.set_key(data, key, value)
    return inprocess.run(scn.build(data, name), duration=duration).summary


@pytest.mark.slow
def test_the_robust_law_holds_the_paper_cases_and_ends_case_3_on_the_goal():
    """No factor on: as close as the paper's law where it is close, and case 3 on the goal
    (the paper's law ends it 0.96 m off)."""
    s = _run('nominal', 'robust')
    assert s.final_position_error <= 0.01 and s.final_tilt_error_deg <= 0.1, s
    s = _run('case3_failure', 'robust')
    assert s.final_position_error <= 0.1 and s.final_tilt_error_deg <= 2.0, s
    assert _run('case3_failure', 'paper').final_position_error > 0.9


@pytest.mark.slow
def test_the_robust_law_holds_a_state_link_late_by_0_3_s_where_the_paper_law_does_not():
    late = {'links.state_latency': 0.3}   # 40 s: the payload tilted, on its way
    s = _run('nominal', 'robust', 40.0, **late)
    assert s.final_tilt_error_deg < 1.0, s
    with pytest.raises(Exception, match='non-finite'):   # the paper's law: it blows up
        _run('nominal', 'paper', 40.0, **late)


def test_the_neighbours_offsets_from_their_slots_enter_the_integral_only():
    """A neighbour 1 m above its slot, seen from an agent on its own: the agent's integral
    climbs toward it (formation_gain), its proportional path does not; one 3 m off, a lost
    agent hanging, is not followed."""
    R = np.array(tilt_to(tuple(Mission(np.zeros(3), math.radians(-60), math.radians(60),
                                       7).normal)))
    centre = np.array([15.0, 15.0, 10.0])

    def slot(k):
        return centre + R @ RING[k] + [0, 0, 4.5]
    high = [(2, tuple(slot(1) + [0, 0, 1.0]), (0.0, 0.0, 0.0))]
    law, deaf = _law(anchor=RING[0]), _law(anchor=RING[0], formation_gain=0.0)
    first = np.array(law.update(_obs(0.0, slot(0), neighbours=high)))
    np.testing.assert_allclose(first, deaf.update(_obs(0.0, slot(0), neighbours=high)),
                               atol=1e-12)   # nothing yet: the neighbour's repulsion only
    second = np.array(law.update(_obs(0.01, slot(0), neighbours=high)))
    # ki_z formation_gain (1 m) T up, after one tick
    np.testing.assert_allclose(second - first,
                               (0.0, 0.0, law.p.ki_z * law.p.formation_gain * 0.01), atol=1e-9)
    assert law.p.ki_z * law.p.formation_gain > 0.5   # not a vanishing step
    hanging = [(2, tuple(slot(1) - [0, 0, 3.0]), (0.0, 0.0, 0.0))]
    law, deaf = _law(anchor=RING[0]), _law(anchor=RING[0], formation_gain=0.0)
    for k in range(2):
        u = law.update(_obs(0.01 * k, slot(0), neighbours=hanging))
        v = deaf.update(_obs(0.01 * k, slot(0), neighbours=hanging))
    np.testing.assert_allclose(u, v, atol=1e-12)


@pytest.mark.slow
def test_case_3_on_slow_motors_settles_without_a_tilt_cycle():
    """Multirotors with 0.4 s motors after the loss of agent 1: the formation's shape
    integrates slowly enough that the payload settles. With the shape at 4 N/(m s) (ki_z 1,
    formation_gain 3) it swung in a 20 s cycle and ended 9.6 deg off."""
    data = copy.deepcopy(scn.read_raw(shipped.resolve('case3_failure')))
    data['law'] = 'robust'
    for key, value in {'vehicle.model': 'multirotor', 'vehicle.motor_time_constant': 0.4,
                       'estimate.neighbours': 'measured',
                       'estimate.relative_noise': 0.1}.items():
        scn.set_key(data, key, value)
    res = inprocess.run(scn.build(data, 'case3_slow_motors'))
    up = res.traj['R'][:, 2, 2][res.traj['t'] > 100.0]   # the body z axis against the world's
    assert res.summary.final_tilt_error_deg < 1.0, res.summary
    assert up.max() - up.min() < 0.01, (up.min(), up.max())


@pytest.mark.slow
def test_a_late_command_link_does_not_bounce_the_agents_on_their_cables():
    """Point masses, the command link 50 ms late: the damping of an agent's bounce on its taut
    cable, late, drove it, and a cable was slack in 68 % of the ticks; through the 0.1 s
    state_filter none is."""
    def slack_share(tau):
        data = copy.deepcopy(scn.read_raw(shipped.resolve('nominal')))
        data['law'], data['law_params'] = 'robust', {'state_filter': tau}
        scn.set_key(data, 'links.command_latency', 0.05)
        traj = inprocess.run(scn.build(data, 'late_commands'), duration=40.0).traj
        late = traj['t'] >= 1.0
        return float((traj['tensions'][late] <= 0.0).any(axis=1).mean())
    assert slack_share(0.1) < 0.02
    assert slack_share(0.0) > 0.3
