"""The physics engines: the lumped model behind the interface unchanged, MuJoCo against it."""

import sys

import numpy as np
import pytest

from swarmlift import engines, inprocess, scenario
from swarmlift.physics import Model, Stepper
from swarmlift.physics_params import PhysicsError
from swarmlift.world import World
from swarmlift_ros.scenarios import load_scenario

ZERO = np.zeros(3)


def shipped(name: str, **changes) -> scenario.Scenario:
    sc = load_scenario(name)
    return scenario.with_changes(sc.raw, changes, sc.source) if changes else sc


def mujoco_world(name: str = 'nominal', **changes) -> World:
    return World(shipped(name, **{'physics.engine': 'mujoco', **changes}))


def test_the_lumped_engine_is_the_default_and_steps_the_model_as_before():
    """No engine named is the lumped one; through the interface it integrates exactly what
    Model and Stepper integrate by hand, and naming it changes nothing."""
    sc = shipped('case2_wind')
    assert sc.engine == 'lumped' and sc.physics_dt == 2.5e-4
    model = Model(sc.physics, sc.vehicle, sc.ground, (sc.payload_radius, sc.payload_length))
    stepper, x = Stepper(model, sc.physics_dt, sc.control_period), model.hover_state()
    w, named = World(sc), World(shipped('case2_wind', **{'physics.engine': 'lumped'}))
    u = model.hover_input() * 1.01
    for tick in range(50):
        f = sc.wind_force(tick * sc.control_period)
        stepper.advance(x, u, f)
        w.step(u)
        named.step(u)
    assert np.array_equal(w.x, x) and np.array_equal(named.x, x)
    assert np.array_equal(w.tensions, stepper.last_tensions)


def test_an_unknown_engine_is_refused_naming_the_known_ones():
    with pytest.raises(scenario.ScenarioError, match=r"physics.engine: must be one of "
                       r"\['lumped', 'mujoco'\], got 'bullet'"):
        shipped('nominal', **{'physics.engine': 'bullet'})
    assert engines.ENGINES == ('lumped', 'mujoco')


def test_without_the_mujoco_package_the_engine_says_what_to_install(monkeypatch):
    sc = shipped('nominal', **{'physics.engine': 'mujoco'})   # the scenario is still valid
    monkeypatch.setitem(sys.modules, 'mujoco', None)           # import mujoco fails
    with pytest.raises(PhysicsError, match='mujoco needs the mujoco package, which '
                       'scripts/setup installs'):
        World(sc)


def test_on_mujoco_a_hovering_swarm_holds_the_payload_at_the_cables_length():
    """Under the hover input the payload stays put (the agents carry the tendons' mass), each
    cable carries m_P g / n and is L long to within its constraint's softness."""
    w = mujoco_world()
    p = w.sc.physics
    r0 = w.view.r_P.copy()
    u = w.engine.hover_input()
    for _ in range(300):   # 3 s
        w.step(u)
    st = w.view
    assert np.abs(st.r_P - r0).max() < 1e-3, st.r_P - r0
    np.testing.assert_allclose(w.tensions, p.m_P * p.g / p.n, rtol=1e-4)
    lengths = np.linalg.norm(st.r_a - (st.r_P + p.anchors @ st.R.T), axis=1)
    assert np.all(np.abs(lengths - p.cable_length) < 2e-3), lengths
    # the cable elements are drawn on the chord, anchor to agent
    nodes = w.engine.node_positions(w.x)
    np.testing.assert_allclose(nodes[:, 1], nodes[:, 0] + (nodes[:, -1] - nodes[:, 0]) / 3,
                               atol=1e-12)


@pytest.mark.parametrize('cable', ['tendon', 'chain'])
def test_a_slack_cable_carries_nothing_on_mujoco(cable):
    """An agent that drops towards its anchor slackens its cable: no tension, while the
    others carry the payload."""
    w = mujoco_world(**{'physics.mujoco_cable': cable})
    u = w.engine.hover_input()
    u[0, 2] = 0.0   # agent 1 falls towards its anchor: its cable slackens at once
    for _ in range(10):
        w.step(u)
    assert np.all(w.tensions[0] == 0.0) and np.all(w.tensions[1:, 0] > 20.0), w.tensions


@pytest.fixture(scope='module')
def nominal_on_both():
    """The nominal mission's first 20 s on the lumped engine and on MuJoCo's two cables."""
    changes = {'sim.output_rate': 100.0}
    mj = {'physics.engine': 'mujoco'}
    return {name: inprocess.run(shipped('nominal', **changes, **more), 20.0).traj
            for name, more in (('lumped', {}), ('tendon', mj),
                               ('chain', {**mj, 'physics.mujoco_cable': 'chain'}))}


def test_mujoco_and_lumped_fly_the_paper_mission_alike(nominal_on_both):
    """With the paper's law, the payload paths on the tendons differ from the lumped cables' by
    less than 2 cm over a 9.7 m move (inextensible against elastic cables), the tensions after
    the first second by less than 0.05 N rms."""
    a, b = nominal_on_both['lumped'], nominal_on_both['tendon']
    gap = np.linalg.norm(a['r_P'] - b['r_P'], axis=1)
    assert gap.max() < 0.02, gap.max()
    assert np.linalg.norm(a['r_P'][-1] - a['r_P'][0]) > 9.0
    later = a['t'] >= 1.0
    rms = np.sqrt(np.mean((a['tensions'][later] - b['tensions'][later]) ** 2))
    assert rms < 0.05, rms


def test_mujocos_chain_of_the_lumped_masses_and_springs_is_the_lumped_model(nominal_on_both):
    """MuJoCo's chain (the same t_n masses, springs dead below l_free and dampers, integrated
    by MuJoCo) flies the same 20 s within 0.1 mm and 0.001 N rms: the lumped model's cable
    checked by an integrator nobody here wrote. A chain at hover is an exact equilibrium."""
    a, b = nominal_on_both['lumped'], nominal_on_both['chain']
    assert np.linalg.norm(a['r_P'] - b['r_P'], axis=1).max() < 1e-4
    assert np.abs(a['nodes'] - b['nodes']).max() < 1e-3
    later = a['t'] >= 1.0
    rms = np.sqrt(np.mean((a['tensions'][later] - b['tensions'][later]) ** 2))
    assert rms < 1e-3, rms
    w = mujoco_world(**{'physics.mujoco_cable': 'chain'})
    assert w.sc.physics_dt == 2.5e-4
    x0 = w.x.copy()
    for _ in range(100):
        w.step(w.engine.hover_input())
    assert np.abs(w.x - x0).max() < 1e-9
    p = w.sc.physics
    np.testing.assert_allclose(w.tensions, p.m_P * p.g / p.n + np.arange(p.t_n + 1) * p.m_t
                               * p.g + np.zeros((p.n, 1)), rtol=1e-9)


def test_mujoco_runs_are_the_same_bit_for_bit():
    a = inprocess.run(shipped('case3_failure', **{'physics.engine': 'mujoco'}), 3.0).traj
    b = inprocess.run(shipped('case3_failure', **{'physics.engine': 'mujoco'}), 3.0).traj
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def test_a_mujoco_multirotor_hovers_level_on_four_equal_rotors_and_tilts_as_the_lumped_one():
    """The rigid quadrotor under the hover input: level, each rotor a quarter of u_hover. A
    sideways command tilts it towards the command as the lumped vehicle's attitude loop does
    (the same loop, here on four lagged rotors: within 1.5 deg over the first 0.5 s)."""
    w = mujoco_world(**{'vehicle.model': 'multirotor'})
    p = w.sc.physics
    u = w.engine.hover_input()
    for _ in range(100):
        w.step(u)
    st = w.view
    assert np.abs(st.R_v - np.eye(3)).max() < 1e-9
    np.testing.assert_allclose(w.engine.data.act, p.u_hover / 4, rtol=1e-9)
    np.testing.assert_allclose(st.thrust, p.u_hover, rtol=1e-9)
    lumped = World(shipped('nominal', **{'vehicle.model': 'multirotor'}))
    push = u.copy()
    push[:, 0] = 0.2 * p.u_hover   # 11 deg off vertical
    tilt = []
    for _ in range(50):
        w.step(push)
        lumped.step(push)
        tilt.append([np.degrees(np.arcsin(v.R_v[0, 0, 2])) for v in (w.view, lumped.view)])
    tilt = np.array(tilt)
    assert 8.0 < tilt[-1, 0] < 12.0, tilt[-1]
    assert np.abs(tilt[:, 0] - tilt[:, 1]).max() < 1.5, np.abs(tilt[:, 0] - tilt[:, 1]).max()


def test_a_mujoco_vehicles_rotors_are_bounded():
    w = mujoco_world(**{'vehicle.model': 'multirotor'})
    top = w.sc.vehicle.thrust_to_weight * w.sc.physics.u_hover / 4
    u = w.engine.hover_input() * 10.0
    for _ in range(30):
        w.step(u)
    act = w.engine.data.act
    assert act.max() <= top + 1e-9 and act.max() > 0.9 * top
    assert np.all(w.view.thrust <= 4 * top + 1e-9)


def test_on_mujoco_a_landed_swarm_rests_on_the_ground():
    """The delivery's landed start under no input: the payload and the agents rest on the
    ground plane, nothing sinks or slides."""
    sc = shipped('delivery', **{'physics.engine': 'mujoco'})
    w = World(sc)
    x0 = w.x.copy()
    for _ in range(200):   # 2 s
        w.step(np.zeros((sc.physics.n, 3)))
    st, st0 = w.view, w.engine.layout.view(x0)
    assert np.abs(st.r_P - st0.r_P).max() < 2e-3, st.r_P - st0.r_P
    assert np.abs(st.r_a - st0.r_a).max() < 2e-3
    assert np.abs(st.v_P).max() < 1e-3 and np.all(w.tensions == 0.0)


def test_on_mujoco_an_obstacle_point_stops_the_payload_where_the_lumped_one_passes():
    """An obstacle point is a small sphere the payload meets: pushed against it, the payload's
    side stops at it; the lumped engine has no obstacle contact (its payload passes)."""
    changes = {'world.obstacles': [[6.0, 0.0, 0.0]]}
    far = 5.0 + 0.1   # the payload's radius and the obstacle's
    for engine, stops in (('mujoco', True), ('lumped', False)):
        w = World(shipped('nominal', **changes, **{'physics.engine': engine}))
        u = w.engine.hover_input()
        for _ in range(300):   # 3 s pushed along +x at 60 N
            w.engine.advance(w.x, u, np.array([60.0, 0.0, 0.0]))
        reached = w.view.r_P[0]
        if stops:
            assert 6.0 - far - 0.02 < reached < 6.0 - far + 0.005, reached
        else:
            assert reached > 6.0 - far + 0.1, reached
