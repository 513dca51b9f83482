"""The multirotor vehicle: hover, attitude loop, saturation, solve_ivp, point-mass limit."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import ROOT
from swarmlift import inprocess
from swarmlift.physics import Model, Stepper
from swarmlift.physics_params import PhysicsError, PhysicsParams, VehicleParams
from swarmlift.scenario import ScenarioError, read_raw, with_changes

PAPER = PhysicsParams()
MULTIROTOR = VehicleParams(model='multirotor')
CASE1 = ROOT / 'swarmlift' / 'scenarios' / 'case1_obstacle.yaml'


def _model(**vehicle):
    return Model(PAPER, VehicleParams(model='multirotor', **vehicle))


def test_point_mass_is_the_default_and_has_no_vehicle_state():
    pm = Model(PAPER)
    assert not pm.multirotor and pm.layout.view(pm.hover_state()).R_v is None
    mr = _model()
    assert mr.layout.size == pm.layout.size + 13 * PAPER.n
    # the vehicles' part comes last: the point-mass part of the state is where it was
    np.testing.assert_array_equal(mr.hover_state()[:pm.layout.size], pm.hover_state())


def test_hover_is_an_exact_equilibrium():
    model = _model()
    x = model.hover_state([1.0, -2.0, 3.0])
    st = model.layout.view(x)
    np.testing.assert_array_equal(st.thrust, np.full(PAPER.n, PAPER.u_hover))
    rates = model.rhs(0.0, x, model.hover_input())
    # the vehicles' own rates are zero exactly; the rest is the point mass's round-off
    assert np.all(rates[model.layout.o_v:] == 0.0)
    pm = Model(PAPER)
    np.testing.assert_array_equal(rates[:model.layout.o_v],
                                  pm.rhs(0.0, pm.hover_state([1.0, -2.0, 3.0]),
                                         pm.hover_input()))
    x0 = x.copy()
    Stepper(model).advance(x, model.hover_input(), periods=1000)  # 10 s
    assert np.abs(x - x0).max() < 1e-6


def test_the_vehicle_applies_its_thrust_along_its_body_z():
    model = _model()
    x = model.hover_state()
    st = model.layout.view(x)
    tilt = 0.3
    st.R_v[2] = [[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]]
    st.thrust[2] = 30.0
    force = model.vehicle_forces(x)
    np.testing.assert_allclose(force[2], 30.0 * st.R_v[2][:, 2], rtol=1e-15)
    np.testing.assert_allclose(force[0], [0, 0, PAPER.u_hover], rtol=1e-15)
    # and only that force: the agent's acceleration is the point mass's under it
    pm = Model(PAPER)
    expected = pm.rhs(0.0, x[:pm.layout.size], force)
    np.testing.assert_allclose(model.rhs(0.0, x, model.hover_input())[:pm.layout.size],
                               expected, rtol=0, atol=1e-12)


def test_total_momentum_changes_by_the_external_forces():
    # linear momentum of payload, cable elements and agents: d/dt = thrust + drag + gravity
    model = _model()
    x = model.hover_state()
    st = model.layout.view(x)
    rng = np.random.default_rng(3)
    st.v_a[:] += rng.normal(scale=0.5, size=st.v_a.shape)
    st.w_v[:] = rng.normal(scale=0.5, size=st.w_v.shape)
    st.thrust[:] *= rng.uniform(0.5, 1.5, PAPER.n)
    u = model.hover_input() + rng.normal(scale=5.0, size=(PAPER.n, 3))
    d = model.layout.view(model.rhs(0.0, x, u))
    p = PAPER
    dp = p.m_P * d.v_P + p.m_t * d.sd.sum(axis=(0, 1)) + p.m * d.v_a.sum(axis=0)
    total_mass = p.m_P + p.n * (p.m + p.t_n * p.m_t)
    external = (model.vehicle_forces(x).sum(axis=0) - p.c_agent * st.v_a.sum(axis=0)
                - p.c_payload * st.v_P - [0, 0, total_mass * p.g])
    np.testing.assert_allclose(dp, external, atol=1e-9)


def _one_vehicle_response(model, u, seconds):
    x = model.hover_state()
    stepper = Stepper(model)
    tilt, rates, thrusts = [], [], []
    for _ in range(int(round(seconds / stepper.control_period))):
        stepper.advance(x, u)
        st = model.layout.view(x)
        b3 = st.R_v[0][:, 2]
        norm = np.linalg.norm(u[0])
        tilt.append(np.arccos(np.clip(b3 @ u[0] / norm, -1, 1)) if norm else np.nan)
        rates.append(np.linalg.norm(st.w_v[0]))
        thrusts.append(st.thrust[0])
    return np.array(tilt), np.array(rates), np.array(thrusts)


def test_the_attitude_loop_tracks_the_commanded_direction_at_its_time_constant():
    tau = 0.05
    model = _model(attitude_time_constant=tau, max_body_rate=50.0)
    u = model.hover_input()
    u[0] = PAPER.u_hover * np.array([np.sin(0.2), 0.0, np.cos(0.2)])  # 0.2 rad off vertical
    tilt, rates, _ = _one_vehicle_response(model, u, 1.0)
    # critically damped second order (w_n = 2 / tau): 0.2 rad off at the start, about 60 %
    # left after one tau, less than 1 % after 5 tau
    assert 0.4 * 0.2 < tilt[int(tau / 0.01) - 1] < 0.8 * 0.2, tilt[:6]
    assert tilt[int(5 * tau / 0.01)] < 0.01 * 0.2, tilt[:30]
    assert rates.max() > 1.0   # it did turn


def test_body_rates_stay_within_their_bound():
    model = _model(max_body_rate=1.0)
    u = model.hover_input()
    u[0] = PAPER.u_hover * np.array([np.sin(1.0), 0.0, np.cos(1.0)])  # 1 rad at once
    tilt, rates, _ = _one_vehicle_response(model, u, 3.0)
    assert rates.max() <= 1.0 + 1e-9 and rates.max() > 0.99
    assert tilt[-1] < 1e-3   # it gets there, at the bounded rate


def test_saturated_thrust_keeps_the_commanded_direction():
    model = _model(thrust_to_weight=1.5)
    u = model.hover_input()
    u[0] = 10.0 * PAPER.u_hover * np.array([np.sin(0.3), 0.0, np.cos(0.3)])
    tilt, _, thrusts = _one_vehicle_response(model, u, 2.0)
    t_max = 1.5 * PAPER.u_hover
    assert thrusts.max() <= t_max + 1e-9
    assert abs(thrusts[-1] - t_max) < 1e-6 * t_max
    assert tilt[-1] < 1e-3   # along u, not clipped per axis


def test_no_command_gives_no_thrust():
    model = _model()
    _, _, thrusts = _one_vehicle_response(model, np.zeros((PAPER.n, 3)), 0.3)
    # first-order motors: e^(-0.3 / 0.03) of the hover thrust is left
    assert thrusts[-1] < 1e-4 * PAPER.u_hover * 1.1


def test_fixed_step_agrees_with_solve_ivp_on_the_same_rhs():
    model = _model(attitude_time_constant=0.05)
    u = model.hover_input()
    u[3] += [8.0, -4.0, 6.0]
    u[5] += [-5.0, 0.0, -3.0]
    x0 = model.hover_state()
    ref = solve_ivp(lambda t, y: model.rhs(t, y, u), (0.0, 1.0), x0, method='DOP853',
                    rtol=1e-10, atol=1e-10, t_eval=[1.0]).y[:, -1]
    x = x0.copy()
    Stepper(model).advance(x, u, periods=100)
    st, rf = model.layout.view(x), model.layout.view(ref)
    assert np.linalg.norm(rf.r_a[3] - x0[model.layout.slices['r_a']].reshape(-1, 3)[3]) > 0.1
    assert np.abs(st.r_a - rf.r_a).max() < 2e-3
    assert np.abs(st.r_P - rf.r_P).max() < 2e-3
    assert np.abs(st.R_v - rf.R_v).max() < 2e-3
    assert np.abs(st.thrust - rf.thrust).max() < 1e-2


def test_bad_vehicle_parameters_name_the_field():
    with pytest.raises(PhysicsError, match='vehicle.model'):
        VehicleParams(model='helicopter')
    with pytest.raises(PhysicsError, match='thrust_to_weight'):
        VehicleParams(thrust_to_weight=1.0)
    with pytest.raises(PhysicsError, match='motor_time_constant'):
        Stepper(_model(motor_time_constant=1e-4))
    raw = read_raw(CASE1)
    with pytest.raises(ScenarioError) as err:
        with_changes(raw, {'vehicle.model': 'blimp', 'vehicle.max_body_rate': -1,
                           'vehicle.mass': 2})
    text = '\n'.join(err.value.errors)
    assert 'vehicle.model' in text and 'vehicle.max_body_rate' in text and \
        'vehicle.mass: unknown key' in text
    with pytest.raises(ScenarioError, match='attitude_time_constant'):
        with_changes(raw, {'vehicle.model': 'multirotor',
                           'vehicle.attitude_time_constant': 5e-4})


@pytest.mark.slow
def test_the_multirotor_converges_to_the_point_mass_as_its_loops_get_fast():
    raw = read_raw(CASE1)
    seconds = 30.0
    ref = inprocess.run(with_changes(raw, {}), duration=seconds).traj['r_P']
    diffs = []
    for tau in (0.1, 0.02, 0.004):
        sc = with_changes(raw, {'vehicle.model': 'multirotor',
                                'vehicle.attitude_time_constant': tau,
                                'vehicle.motor_time_constant': tau / 4,
                                'vehicle.max_body_rate': 100.0,
                                'vehicle.thrust_to_weight': 10.0})
        diffs.append(np.abs(inprocess.run(sc, duration=seconds).traj['r_P'] - ref).max())
    # about first order in the time constants while they dominate: a fifth of them, about a
    # fifth of the difference (the step's own error shows below a few ms)
    assert diffs[0] > diffs[1] > diffs[2], diffs
    assert 2.5 < diffs[0] / diffs[1] < 10 and diffs[2] < diffs[0] / 10, diffs
