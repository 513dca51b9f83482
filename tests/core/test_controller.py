"""The control law of each agent (swarmlift.controller): every equation on its own, the PID, a
restarted agent, and inputs it refuses."""

import math
import subprocess
import sys

import numpy as np
import pytest

from swarmlift.controller import (
    AgentController,
    ControlError,
    ControlParams,
    Mission,
    _centre_rate,
    _transport,
    height_offset,
)
from swarmlift.controller import (
    repulsion as _repulsion,
)
from swarmlift.physics_params import PhysicsParams

PRM = ControlParams(u_g=PhysicsParams().u_hover)


# --- the paper's equations, written with numpy: the references of the law's float forms ----

def transport_field(rho, beta: float):
    """f_xy of Eq. 64 at horizontal distances rho (m) from p."""
    rho = np.asarray(rho, dtype=float)
    return 1.0 - (1.0 + np.exp(beta)) ** 2 / ((1.0 + np.exp(beta - rho)) *
                                               (1.0 + np.exp(beta + rho)))


def centre_rate(p, goal, C_S, L_S: float) -> np.ndarray:
    """dp/dt of Eq. 65, zeta = r_g - p (the sign that moves p toward the goal)."""
    zeta = np.asarray(goal, dtype=float) - np.asarray(p, dtype=float)
    dist = np.linalg.norm(zeta)
    if dist == 0:
        return np.zeros(3)
    shape = np.diag([np.exp(-abs(zeta[2])), np.exp(-abs(zeta[2])), 1.0]) @ np.diag(C_S)
    return (1.0 - np.exp(-dist / L_S)) / L_S * shape @ (zeta / dist)


def repulsion(r, points, C: float, L: float) -> np.ndarray:
    """-grad of sum_j C exp(-|r - r_j| / L) (Eq. 6 and 45), analytically."""
    d = np.asarray(r, dtype=float) - np.asarray(points, dtype=float).reshape(-1, 3)
    dist = np.linalg.norm(d, axis=1)
    return ((C / L) * np.exp(-dist / L) / dist) @ d if len(d) else np.zeros(3)


def test_the_law_s_float_forms_are_the_paper_s_equations():
    """Each float form the agent evaluates equals its equation written with numpy."""
    a = (1.0 + math.exp(2.0)) ** 2
    for rho in (0.0, 0.3, 2.0, 7.5, 30.0):
        assert _transport(rho, 2.0, a)[0] == pytest.approx(transport_field(rho, 2.0), abs=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(20):
        p, goal = rng.normal(size=3) * 10, rng.normal(size=3) * 10
        np.testing.assert_allclose(_centre_rate(*p, tuple(goal), tuple(PRM.C_S), PRM.L_S),
                                   centre_rate(p, goal, PRM.C_S, PRM.L_S), rtol=1e-12,
                                   atol=1e-15)
        r, pts = rng.normal(size=3), rng.normal(size=(4, 3)) * 3
        np.testing.assert_allclose(_repulsion(*r, pts.tolist(), 500.0, 3.0),
                                   repulsion(r, pts, 500.0, 3.0), rtol=1e-12)


MISSION = Mission(goal=[15, 15, 10], azimuth=math.radians(-60), elevation=math.radians(60),
                  n=7)


def test_control_core_does_not_import_rclpy():
    code = ('import sys; import swarmlift.controller, swarmlift.scenario, swarmlift.metrics, '
            'swarmlift.inprocess; sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


def test_transport_field_eq_64():
    rho = np.linspace(0, 20, 2001)  # beyond ~35 m, 1 - f is below double precision
    f = transport_field(rho, 2.0)
    assert f[0] == 0.0
    assert np.all(f >= 0) and np.all(f < 1)
    assert np.all(np.diff(f) > 0)
    assert transport_field(50.0, 2.0) == pytest.approx(1.0, abs=1e-12)  # saturates at 1
    # the law's slope is the derivative
    for r in (0.3, 2.0, 5.0):
        h = 1e-6
        fd = (transport_field(r + h, 2.0) - transport_field(r - h, 2.0)) / (2 * h)
        assert _transport(r, 2.0, (1.0 + math.exp(2.0)) ** 2)[1] == pytest.approx(fd, rel=1e-6)


def test_height_offsets_eq_43():
    level = np.array([0.0, 0.0, 1.0])
    assert height_offset(level, 3.0, -4.0) == 0.0
    n = MISSION.normal
    np.testing.assert_allclose(n, [0.25, -math.sqrt(3) / 4, math.sqrt(3) / 2], atol=1e-12)
    # the offset puts the point on the plane through p with normal n' (Eq. 42)
    for dx, dy in [(5, 0), (0, 5), (-3, 2)]:
        dz = height_offset(n, dx, dy)
        assert np.dot(n, [dx, dy, dz]) == pytest.approx(0.0, abs=1e-12)
    # an agent 5 m along the azimuth direction sits tan(30 deg) * 5 lower
    assert height_offset(n, 5 * math.cos(-math.pi / 3), 5 * math.sin(-math.pi / 3)) == \
        pytest.approx(-5 * math.tan(math.radians(30)))


@pytest.mark.parametrize('C,L', [(0.1, 1.0), (500.0, 3.0)])
def test_repulsion_is_minus_gradient_of_eq_6_and_45(C, L):
    rng = np.random.default_rng(1)
    r = rng.normal(size=3)
    pts = rng.normal(size=(4, 3)) * 3

    def U(q):
        return np.sum(C * np.exp(-np.linalg.norm(q - pts, axis=1) / L))

    h = 1e-6
    grad = np.array([(U(r + h * e) - U(r - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(_repulsion(*r, pts.tolist(), C, L), -grad, rtol=1e-6,
                               atol=1e-9)
    assert _repulsion(*r, [], C, L) == (0.0, 0.0, 0.0)


def test_centre_moves_toward_goal_and_stops():
    ctrl = AgentController(PRM, MISSION, 0.01)
    dists = []
    for j in range(0, 40001, 100):  # 400 s
        ctrl._advance_centre(j)
        dists.append(np.linalg.norm(MISSION.goal - ctrl.centre))
    assert np.all(np.diff(dists) <= 1e-12)
    assert dists[-1] < 1e-3
    # z responds first (Eq. 65's diag(e^-|zeta_z|, ., 1)): at 10 s, z is mostly done, x-y not
    c = AgentController(PRM, MISSION, 0.01)
    c._advance_centre(1000)
    assert c.centre[2] > 8.0 and c.centre[0] < 1.0
    assert _centre_rate(*MISSION.goal, tuple(MISSION.goal), tuple(PRM.C_S), PRM.L_S) == \
        (0.0, 0.0, 0.0)


def test_u_g_at_equilibrium_is_eq_56():
    # An agent exactly at its formation place (on the tilted plane through p = goal, a cable
    # length above it), at rest, sees f_A = 0: u = u_g z = (m_P / n + m + t_n m_t) g z
    p = PhysicsParams()
    prm = ControlParams(u_g=p.u_hover, cable_length=p.cable_length)
    mission = Mission(goal=[15, 15, 10], azimuth=0.3, elevation=1.2, n=7,
                      start_centre=[15, 15, 10])
    ctrl = AgentController(prm, mission, 0.01)
    r = np.array([15.0, 15.0, 10.0 + p.cable_length])
    u = ctrl.update(0.0, r, np.zeros(3))
    np.testing.assert_allclose(u, [0, 0, (20 / 7 + 1.3 + 2 * 0.003) * 9.8], atol=1e-12)
    assert p.u_hover == pytest.approx((p.m_P / p.n + p.m + p.t_n * p.m_t) * p.g)


def test_pid_terms():
    prm = ControlParams(Kp=[2, 2, 4], Ki=[0, 0, 0.5], Kd=[0, 0, 8], k_z=2.0, u_g=0.0)
    mission = Mission(goal=[0, 0, 0], azimuth=0, elevation=math.pi / 2, n=3)
    ctrl = AgentController(prm, mission, 0.01)
    # 1 m too high, moving up at 0.5 m/s: f_z = k_z (z - (p_z + L)) = 2, d f_z/dt = 1
    u = ctrl.update(0.0, np.array([0, 0, prm.cable_length + 1.0]), np.array([0, 0, 0.5]))
    assert u[2] == pytest.approx(-4 * 2 - 8 * 1.0)
    u = ctrl.update(0.01, np.array([0, 0, prm.cable_length + 1.0]), np.zeros(3))
    assert u[2] == pytest.approx(-4 * 2 + 0.5 * (-2 * 0.01))  # the integral has one step
    # x-y: pulled toward p by Kp_xy f_xy, directed along -Delta
    u = ctrl.update(0.02, np.array([3.0, 4.0, prm.cable_length]), np.zeros(3))
    f = transport_field(5.0, prm.beta)
    np.testing.assert_allclose(u[:2], -2 * f * np.array([0.6, 0.8]), rtol=1e-12)


def test_restarted_controller_rebuilds_centre():
    a = AgentController(PRM, MISSION, 0.01)
    for j in range(3001):
        a.update(j * 0.01, np.array([0, 0, 4.5]), np.zeros(3))
    b = AgentController(PRM, MISSION, 0.01)
    b.update(30.0, np.array([0, 0, 4.5]), np.zeros(3))
    np.testing.assert_array_equal(a.centre, b.centre)
    with pytest.raises(ControlError, match='backwards'):
        b.update(29.0, np.zeros(3), np.zeros(3))


def test_bad_mission_and_gains():
    with pytest.raises(ControlError, match='n must be >= 3'):
        Mission(goal=[0, 0, 0], azimuth=0, elevation=1, n=2)
    with pytest.raises(ControlError, match='elevation'):
        Mission(goal=[0, 0, 0], azimuth=0, elevation=0.0, n=3)
    with pytest.raises(ControlError, match='Kp'):
        ControlParams(Kp=[1, -1, 1], u_g=1.0)
    with pytest.raises(ControlError, match='u_g must be given'):
        ControlParams()   # it baked in case 1's masses: the system's, not the law's
    with pytest.raises(ControlError, match='goal'):
        Mission(goal=[0, float('nan'), 0], azimuth=0, elevation=1, n=3)


@pytest.mark.parametrize('bad', ['position', 'velocity', 'neighbour', 'obstacle'])
def test_controller_refuses_non_finite_inputs(bad):
    # the agent node drops such a state: the law must never turn it into a command
    ctrl = AgentController(PRM, MISSION, 0.01)
    r, v = [0.0, 0.0, 4.5], [0.0, 0.0, 0.0]
    nb, ob = [(1.0, 0.0, 4.5)], [(3.0, 0.0, 0.0)]
    {'position': r, 'velocity': v}.get(bad, [0.0])[0] = math.nan
    if bad == 'neighbour':
        nb = [(math.inf, 0.0, 4.5)]
    if bad == 'obstacle':
        ob = [(3.0, math.nan, 0.0)]
    with pytest.raises(ControlError, match='finite'):
        ctrl.update(0.0, r, v, nb, ob)
    assert np.all(np.isfinite(AgentController(PRM, MISSION, 0.01).update(
        0.0, [0.0, 0.0, 4.5], [0.0] * 3, [(1.0, 0.0, 4.5)], [(3.0, 0.0, 0.0)])))
