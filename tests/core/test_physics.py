"""Physics core (Eq. 29-38): equilibria, slack, energy, linear modes, rigid body, solve_ivp."""

import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from swarmlift.attitude import angles
from swarmlift.physics import Layout, Model, Stepper
from swarmlift.physics_params import PhysicsError, PhysicsParams, check_rates

PAPER = PhysicsParams()  # Table 1


def test_core_does_not_import_rclpy():
    import subprocess
    code = ('import sys; import swarmlift.physics, swarmlift.sensing; '
            'sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


def test_layout_views_write_through():
    lay = Layout(3, 2)
    x = lay.zeros()
    v = lay.view(x)
    v.s[1, 0, 2] = 7.0
    v.r_a[2] = [1, 2, 3]
    assert x[lay.slices['s']][3 * 2 + 2] == 7.0
    assert list(x[lay.slices['r_a']][6:9]) == [1, 2, 3]
    assert lay.size == 18 + 6 * 3 + 6 * 3 * 2


@pytest.mark.parametrize('n,t_n', [(7, 2), (3, 1), (4, 5)])
def test_hover_is_an_equilibrium(n, t_n):
    # Eq. 55-57 with the cable-mass term: u_k = (m_P / n + m + t_n m_t) g, cables vertical.
    p = PhysicsParams(n=n, t_n=t_n)
    model = Model(p)
    x = model.hover_state([1.0, -2.0, 3.0])
    x0 = x.copy()
    Stepper(model).advance(x, model.hover_input(), periods=1000)  # 10 s
    assert np.abs(x - x0).max() < 1e-6
    expected = p.m_P * p.g / n + np.arange(t_n + 1) * p.m_t * p.g  # element weights add up
    np.testing.assert_allclose(model.tensions(x), np.tile(expected, (n, 1)), rtol=1e-9)


def test_rhs_is_zero_at_hover():
    model = Model(PAPER)
    x = model.hover_state()
    # round-off only: terms of the element accelerations are T / m_t ~ 1e4 m/s^2
    scale = model.tensions(x).max() / PAPER.m_t
    assert np.abs(model.rhs(0.0, x, model.hover_input())).max() < 1e-12 * scale


def test_slack_cable_transmits_nothing_and_taut_one_does():
    p = PhysicsParams(n=3, t_n=1)
    model = Model(p)
    x = model.hover_state()
    st = model.layout.view(x)
    # cable 0: agent pushed down so both segments are shorter than l_free
    st.s[0, 0, 2] = st.r_P[2] + 1.0
    st.r_a[0, 2] = st.r_P[2] + 1.8
    xd = model.layout.view(model.rhs(0.0, x, np.zeros((3, 3))))
    tens = model.tensions(x)
    assert np.all(tens[0] == 0.0)
    np.testing.assert_allclose(xd.sd[0, 0], [0, 0, -p.g], atol=1e-12)  # only gravity
    np.testing.assert_allclose(xd.v_a[0], [0, 0, -p.g], atol=1e-12)
    # cable 1: taut by exactly 1 mm per segment, at rest: tension k_t * 1e-3 (Eq. 29)
    st.s[1, 0] = st.r_P + p.anchors[1] + [0, 0, p.l_free + 1e-3]
    st.r_a[1] = st.s[1, 0] + [0, 0, p.l_free + 1e-3]
    np.testing.assert_allclose(model.tensions(x)[1], p.k_t * 1e-3, rtol=1e-9)


def _swinging_state(model):
    """Hover, then cable 1 swung 4 deg about its anchor, the payload moving and spinning, and
    every cable element moving with its cable (no stiff axial mode excited)."""
    p = model.params
    x = model.hover_state()
    st = model.layout.view(x)
    rot = Rotation.from_euler('x', 4, degrees=True).as_matrix()
    anchor = st.r_P + p.anchors[0]
    st.s[0] = anchor + (st.s[0] - anchor) @ rot.T
    st.r_a[0] = anchor + (st.r_a[0] - anchor) @ rot.T
    st.v_P[:] = [0.4, -0.3, 0.0]
    st.w[:] = [0.0, 0.0, 0.1]
    st.v_a[:] = st.v_P + np.cross([0.0, 0.0, 0.1], p.anchors)
    st.sd[:] = st.v_a[:, None, :]
    return x


def test_energy_is_conserved_without_dissipation():
    # b_t = c = 0 and a constant input (a conservative force field -u . r): total energy must
    # stay put. Semi-implicit Euler keeps it within an O(dt) band without drift.
    p = PhysicsParams(b_t=0.0, c_agent=0.0, c_payload=0.0)
    model = Model(p)
    u = model.hover_input()
    x = _swinging_state(model)
    e0 = model.energy(x, u)
    swing = e0 - model.energy(model.hover_state(), u)  # the energy put into the motion
    assert swing > 5.0
    stepper = Stepper(model)
    errs = []
    for _ in range(100):  # 10 s
        stepper.advance(x, u, periods=10)
        errs.append(abs(model.energy(x, u) - e0))
    # measured 1.4e-5 of the swing energy at dt = 0.25 ms (and O(dt) below)
    assert max(errs) < 1e-4 * swing, max(errs) / swing
    # with damping on, the same motion loses energy
    dmodel = Model(PAPER)
    xd = _swinging_state(dmodel)
    e0d = dmodel.energy(xd, u)
    Stepper(dmodel).advance(xd, u, periods=1000)
    assert dmodel.energy(xd, u) < e0d - 0.3 * swing, (e0d - dmodel.energy(xd, u)) / swing


def _fit_mode(t, y):
    """Angular frequency (from zero crossings) and decay rate (from the peak envelope)."""
    zc = t[1:][np.sign(y[1:]) != np.sign(y[:-1])]
    omega = np.pi / np.mean(np.diff(zc))
    peaks = [i for i in range(1, len(y) - 1) if abs(y[i]) >= abs(y[i - 1]) and
             abs(y[i]) >= abs(y[i + 1])]
    tp, yp = t[peaks], np.log(np.abs(y[peaks]))
    sigma = -np.polyfit(tp, yp, 1)[0]
    return omega, sigma


def test_linearized_modes_match_eq_62():
    # Eq. 58-63: an agent on a cable of length gamma at static tension. To see one agent's
    # mode alone the payload must stay still, so the perturbation is a pattern of the agents
    # that exerts no net force or moment on it (by symmetry of the ring of 7).
    p = PAPER
    model = Model(p)
    stepper = Stepper(model, dt=1e-4)
    u = model.hover_input()
    x_h = model.hover_state()
    h = model.layout.view(x_h)
    heights = h.s[0, :, 2] - 0.0, h.r_a[0, 2]
    gamma = h.r_a[0, 2] - h.r_P[2]
    L = p.cable_length
    k_lat = p.k_t * (gamma - L) / (gamma * (p.t_n + 1))
    ang = 2 * np.pi * np.arange(p.n) / p.n

    # lateral (x-y): every agent moved radially by 5 cm, cable elements in proportion
    x = x_h.copy()
    st = model.layout.view(x)
    radial = np.stack([np.cos(ang), np.sin(ang), np.zeros(p.n)], 1)
    st.r_a[:] += 0.05 * radial
    st.s[:] += 0.05 * radial[:, None, :] * (heights[0][None, :, None] / gamma)
    ts, ys = [], []
    for i in range(800):  # 8 s at 100 Hz
        stepper.advance(x, u)
        ts.append(0.01 * (i + 1))
        ys.append((st.r_a[0] - h.r_a[0]) @ radial[0])
    omega, sigma = _fit_mode(np.array(ts), np.array(ys))
    lam_re = -p.c_agent / (2 * p.m)                              # Eq. 63, x-y roots
    lam_im = np.sqrt(k_lat / p.m - lam_re ** 2)
    assert omega == pytest.approx(lam_im, rel=0.01)
    assert sigma == pytest.approx(-lam_re, rel=0.05)
    assert np.abs(st.r_P - h.r_P).max() < 1e-4  # the payload did stay still

    # vertical: the second harmonic of the ring, 2 mm. Eq. 62's z damping,
    # (c + b_t / (t_n + 1)) / (2 m), holds; its stiffness does not: it was derived for an
    # inextensible cable and keeps only the pendulum term k_t (gamma - L) / (gamma (t_n + 1)).
    # The real axial stiffness of t_n + 1 springs in series is k_t / (t_n + 1).
    x = x_h.copy()
    st = model.layout.view(x)
    dz = 0.002 * np.cos(2 * ang)
    st.r_a[:, 2] += dz
    st.s[:, :, 2] += dz[:, None] * (np.arange(1, p.t_n + 1) / (p.t_n + 1))[None, :]
    ts, ys = [], []
    sub = Stepper(model, dt=1e-4, control_period=1e-3)
    for i in range(2000):  # 2 s at 1 kHz
        sub.advance(x, u)
        ts.append(1e-3 * (i + 1))
        ys.append(st.r_a[0, 2] - h.r_a[0, 2])
    omega, sigma = _fit_mode(np.array(ts), np.array(ys))
    lam_re = -(p.c_agent + p.b_t / (p.t_n + 1)) / (2 * p.m)       # Eq. 62-63, z roots
    lam_im = np.sqrt(p.k_t / ((p.t_n + 1) * p.m) - lam_re ** 2)
    assert omega == pytest.approx(lam_im, rel=0.01)
    assert sigma == pytest.approx(-lam_re, rel=0.05)


def test_torque_free_payload_conserves_angular_momentum():
    # Cables that can never be taut (l_free 100 m): the payload is a free rigid body.
    p = PhysicsParams(n=3, t_n=1, l_free=100.0, inertia=[291.67, 250.0, 180.0],
                      c_payload=0.0)
    model = Model(p)
    x = model.hover_state()
    st = model.layout.view(x)
    st.s[..., 2] -= 99.0
    st.r_a[..., 2] -= 198.0
    st.w[:] = [0.4, 1.0, 0.3]  # close to the unstable middle axis: a tumbling motion
    stepper = Stepper(model)
    L0 = st.R @ (p.inertia @ st.w)
    for _ in range(500):  # 5 s
        stepper.advance(x, None)
        assert np.all(stepper.last_tensions == 0.0)
    L = st.R @ (p.inertia @ st.w)
    assert np.linalg.norm(L - L0) < 2e-3 * np.linalg.norm(L0)
    np.testing.assert_allclose(st.R.T @ st.R, np.eye(3), atol=1e-12)
    assert np.linalg.det(st.R) == pytest.approx(1.0, abs=1e-12)
    # the kinetic energy of a free rigid body is conserved too
    e = 0.5 * st.w @ p.inertia @ st.w
    assert e == pytest.approx(0.5 * np.array([0.4, 1.0, 0.3]) @ p.inertia @ [0.4, 1.0, 0.3],
                              rel=2e-3)


def _nontrivial_start(model):
    """Tilted, swinging, spinning payload; agent 1's cable starts slack."""
    x = model.hover_state()
    st = model.layout.view(x)
    rot = Rotation.from_euler('xy', [10, -6], degrees=True).as_matrix()
    anchors = model.params.anchors @ rot.T
    shift = anchors - model.params.anchors
    st.R[:] = rot
    st.s[:] += shift[:, None, :]
    st.r_a[:] += shift
    st.v_P[:] = [0.5, -0.2, 0.1]
    st.w[:] = [0.05, 0.1, -0.2]
    st.r_a[0, 2] -= 0.3        # slack for the first part of the run
    st.s[0, :, 2] -= [0.1, 0.2]
    return x


def _reference(model, x0, u, t_end):
    sol = solve_ivp(lambda t, y: model.rhs(t, y, u), (0.0, t_end), x0, method='DOP853',
                    rtol=1e-10, atol=1e-10, t_eval=[t_end])
    assert sol.success
    return sol.y[:, -1]


def test_fixed_step_agrees_with_solve_ivp_and_converges_first_order():
    model = Model(PAPER)
    u = model.hover_input()
    u[3] += [2.0, -1.0, 3.0]  # an asymmetric push: the payload tilts and swings
    u[0, 2] -= PAPER.m_P * PAPER.g / PAPER.n - 2.0  # agent 1 rises gently into its slack cable
    x0 = _nontrivial_start(model)
    assert model.tensions(x0)[0].max() == 0.0  # agent 1's cable starts slack
    # Before the snatch (t < 0.6 s) the motion is smooth: the error shrinks with dt.
    ref = _reference(model, x0, u, 0.5)
    err = {}
    for dt in (2.5e-4, 6.25e-5):
        x = x0.copy()
        Stepper(model, dt=dt).advance(x, u, periods=50)
        err[dt] = np.abs(x - ref)[:3].max()
    assert err[2.5e-4] < 2e-4 and err[2.5e-4] / err[6.25e-5] > 2.0, err
    # Over 5 s with the snatch. Stated bounds: the payload within 2 mm, the agents on taut
    # cables within 3 mm; agent 1, whose cable snatches taut (a jump of the damper force of
    # Eq. 29 at the slack switch), within 3 cm.
    ref = _reference(model, x0, u, 5.0)
    x = x0.copy()
    stepper = Stepper(model)
    peak = 0.0
    for _ in range(500):
        stepper.advance(x, u)
        peak = max(peak, model.tensions(x)[0].max())
    st, rf = model.layout.view(x), model.layout.view(ref)
    assert np.abs(st.r_P - rf.r_P).max() < 2e-3
    agent_err = np.abs(st.r_a - rf.r_a).max(axis=1)
    assert agent_err[1:].max() < 3e-3 and agent_err[0] < 3e-2, agent_err
    # and the motion was non-trivial: the payload moved, agent 1's cable did snatch taut
    assert np.linalg.norm(rf.r_P) > 0.5 and peak > 30.0


@pytest.mark.parametrize('field,value', [
    ('m_P', -1.0), ('m', 0.0), ('k_t', 0.0), ('m_t', float('nan')), ('l_free', float('inf')),
    ('b_t', -0.1), ('n', 0), ('t_n', 1.5), ('inertia', [1.0, -2.0, 3.0]),
    ('inertia', [[1, 0], [0, 1]]), ('anchors', np.zeros((3, 3))),
])
def test_bad_parameters_raise_typed_errors_naming_the_field(field, value):
    with pytest.raises(PhysicsError, match=field):
        PhysicsParams(**{field: value})


def test_bad_rates_and_inputs():
    with pytest.raises(PhysicsError, match='divide'):
        check_rates(3e-4, 0.01)
    with pytest.raises(PhysicsError, match='exceed'):
        check_rates(0.02, 0.01)
    assert check_rates(2.5e-4, 0.01) == 40
    model = Model(PAPER)
    with pytest.raises(PhysicsError, match='u must have shape'):
        model.rhs(0.0, model.hover_state(), np.zeros((3, 3)))
    with pytest.raises(PhysicsError, match='finite'):
        model.rhs(0.0, model.hover_state(), np.full((7, 3), np.nan))
    with pytest.raises(PhysicsError, match='state must have shape'):
        Stepper(model).advance(np.zeros(5))


def test_one_bad_number_is_caught():
    """The compiled finiteness check: one NaN or inf anywhere in u is refused, and a state
    that blows up (dt far beyond the cable's stability limit) raises instead of going on."""
    from swarmlift.physics import _all_finite
    model = Model(PAPER)
    rng = np.random.default_rng(3)
    for bad in (np.nan, np.inf, -np.inf):
        for _ in range(20):
            u = model.hover_input()
            u[rng.integers(7), rng.integers(3)] = bad
            with pytest.raises(PhysicsError, match='u must be finite'):
                Stepper(model).advance(model.hover_state(), u)
            x = rng.normal(size=50)
            assert _all_finite(x)
            x[rng.integers(50)] = bad
            assert not _all_finite(x)
    x = model.hover_state()
    x[model.layout.slices['r_a']][0] += 0.5   # a stretched cable, released
    with pytest.raises(PhysicsError, match='non-finite'):
        Stepper(model, dt=5e-3).advance(x, model.hover_input(), periods=200)


def test_attitude_angles():
    # the body z axis at azimuth -60 deg, elevation 60 deg (Eq. 42)
    psi, theta = np.radians(-60), np.radians(60)
    n = np.array([np.cos(theta) * np.cos(psi), np.cos(theta) * np.sin(psi), np.sin(theta)])
    rot, _ = Rotation.align_vectors([n], [[0, 0, 1]])
    az, el = angles(rot.as_matrix())
    assert az == pytest.approx(psi, abs=1e-9)
    assert el == pytest.approx(theta, abs=1e-9)
