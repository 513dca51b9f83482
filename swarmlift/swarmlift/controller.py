"""The decentralized control law of one agent (Eq. 5, 40-45, 56, 64-66). Never imports rclpy.

An agent knows: its own position and velocity, the positions of the neighbours inside its
sensing radius, the obstacle points inside its detection radius, the mission (goal r_g, desired
azimuth psi and elevation theta of the anchor-plane normal, swarm size n, start time and start
centre) and the time. It never learns the payload's state.

    u_k = u_g + f_pid(-[f_A]_k) - grad U_R - grad U_O                        (Eq. 40)

with [f_A]_k the attractive field of Eq. 66: the bounded transport field f_xy of Eq. 64 toward
the swarm centre p(t) in x-y, and the height field f_z of Eq. 5 toward the plane through p with
normal n' (Eq. 42-43), z_g(t) = p_z(t). The set point of the PID is the origin of f_A, so its
error is e = -f_A. The centre p(t) follows Eq. 65, with the sign turned so that p moves toward
the goal (zeta = r_g - p; the equation as printed moves it away). Every agent integrates p(t)
alone from the mission start, on the grid of control ticks, so all agents hold the same p and a
restarted agent rebuilds it exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from swarmlift.attitude import normal_of


class ControlError(ValueError):
    """A control parameter or input is invalid; the message names it."""


def _vec3(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ControlError(f'{name} must be 3 finite numbers, got {value!r}')
    return arr


# the fields of ControlParams: 3-vectors (diagonals) and scalars; the agent's ROS parameters
PARAM_VECTORS = ('C_S', 'Kp', 'Ki', 'Kd')
PARAM_SCALARS = ('L_S', 'beta', 'C_R', 'L_R', 'C_o', 'L_o', 'k_z', 'integral_leak_time',
                 'cable_length', 'u_g')


@dataclass(frozen=True)
class ControlParams:
    """Hold the gains of one agent's law and what it knows of the system.

    The gains are Table 1's (diagonals as 3-vectors) and k_z of Eq. 5; what it knows of the
    system: its cable length L (m) and u_g (N), the weight it carries, (m_P / n + m + t_n m_t)
    g (Eq. 56). u_g has no default: it is the system's, and the scenario derives it from its
    physics (PhysicsParams.u_hover).

    ``integral_leak_time`` tau (s) is not the paper's: with tau > 0 the PID integral leaks,
    dI/dt = e - I / tau. The paper's law (tau = 0, no leak) leaves the split of the load among
    the agents a neutral mode of the integrals: after an agent rejoins, the others keep the
    share they took while it was gone, for good. A leak makes the split unique again.
    """

    C_S: np.ndarray = field(default_factory=lambda: np.array([2.0, 2.0, 20.0]))
    L_S: float = 5.0
    beta: float = 2.0
    Kp: np.ndarray = field(default_factory=lambda: np.array([2.0, 2.0, 4.0]))
    Ki: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.5]))
    Kd: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 8.0]))
    C_R: float = 0.1
    L_R: float = 1.0
    C_o: float = 500.0
    L_o: float = 3.0
    k_z: float = 2.0
    integral_leak_time: float = 0.0
    cable_length: float = 4.5
    u_g: float = math.nan   # required: see above

    def __post_init__(self) -> None:
        if not math.isfinite(float(self.u_g)):
            raise ControlError('u_g must be given: the weight this agent carries, '
                               '(m_P / n + m + t_n m_t) g, N (Eq. 56; a scenario derives it '
                               f'from its physics), got {self.u_g!r}')
        for name in ('C_S', 'Kp', 'Ki', 'Kd'):
            arr = _vec3(name, getattr(self, name))
            if np.any(arr < 0):
                raise ControlError(f'{name} must be >= 0, got {arr.tolist()}')
            object.__setattr__(self, name, arr)
        for name in ('L_S', 'L_R', 'L_o', 'cable_length'):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0:
                raise ControlError(f'{name} must be finite and > 0, got {v!r}')
            object.__setattr__(self, name, v)
        for name in ('beta', 'C_R', 'C_o', 'k_z', 'u_g', 'integral_leak_time'):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0:
                raise ControlError(f'{name} must be finite and >= 0, got {v!r}')
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class Mission:
    """Hold what every agent is told of its mission.

    Goal r_g (m), desired azimuth and elevation (rad) of the normal of the anchor plane, swarm size
    n, start time (s) and p(start) (m). A delivery (swarmlift.plan) adds the waypoints flown
    before the goal, each (goal, azimuth, elevation), whether the payload starts resting on the
    ground (``lift_off``) and is set down at the goal (``set_down``), and ``rest_height``, the
    payload centre's height when it rests on the ground (NaN: no ground).
    """

    goal: np.ndarray
    azimuth: float
    elevation: float
    n: int
    start_time: float = 0.0
    start_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    waypoints: tuple = ()
    lift_off: bool = False
    set_down: bool = False
    rest_height: float = math.nan
    wait: bool = False   # wait_for_goals: no goal of its own; it holds until one comes

    @property
    def target(self) -> np.ndarray:
        """Return where the payload's centre is to end: the goal, or on the ground below it."""
        if self.set_down:
            return np.array([self.goal[0], self.goal[1], self.rest_height])
        return self.goal

    @property
    def delivery(self) -> bool:
        """Return whether the mission is a delivery: waypoints, a lift-off, a set-down, a wait."""
        return bool(self.waypoints or self.lift_off or self.set_down or self.wait)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'goal', _vec3('goal', self.goal))
        object.__setattr__(self, 'start_centre', _vec3('start_centre', self.start_centre))
        if not -math.pi / 2 < float(self.elevation) <= math.pi / 2:
            raise ControlError(f'elevation must be in (-90, 90] deg, got '
                               f'{math.degrees(self.elevation)!r}')
        if math.sin(self.elevation) <= 1e-6:
            raise ControlError('elevation must be > 0: the anchor-plane normal must point up '
                               f'(Eq. 43 divides by n_z), got {math.degrees(self.elevation)!r}')
        if int(self.n) < 3:
            raise ControlError(f'n must be >= 3 (assumption 3), got {self.n!r}')
        points = []
        for i, w in enumerate(self.waypoints):
            try:
                q, az, el = w
                points.append((_vec3(f'waypoints[{i}].goal', q), float(az), float(el)))
            except (TypeError, ValueError):
                raise ControlError(f'waypoints[{i}] must be (goal, azimuth, elevation), got '
                                   f'{w!r}') from None
            if not 0 < el <= math.pi / 2:
                raise ControlError(f'waypoints[{i}]: elevation must be in (0, 90] deg')
        object.__setattr__(self, 'waypoints', tuple(points))
        if (self.lift_off or self.set_down) and not math.isfinite(self.rest_height):
            raise ControlError('lift_off and set_down need a ground (world.ground)')

    @property
    def normal(self) -> np.ndarray:
        """Return n', the desired normal of the anchor plane (Eq. 42), a unit 3-vector."""
        return normal_of(self.azimuth, self.elevation)


# The law's equations on plain floats: an agent evaluates them every tick, and numpy's call
# overhead on 3-vectors would be most of its time. tests/core/test_controller.py checks each
# against the paper's form, written there with numpy.

def _transport(rho: float, beta: float, a: float) -> tuple[float, float]:
    """Return f_xy of Eq. 64 and d f_xy / d rho at rho (m), with a = (1 + e^beta)^2.

    f_xy = 1 - a / ((1 + e^(beta - rho)) (1 + e^(beta + rho))): 0 at 0, increasing, below 1.
    """
    em, ep = math.exp(beta - rho), math.exp(beta + rho)
    d = (1.0 + em) * (1.0 + ep)
    return 1.0 - a / d, a * (ep - em) / (d * d)


def height_offset(normal: np.ndarray, dx: float, dy: float) -> float:
    """Return delta_k of Eq. 43 (m) for the agent's horizontal offset (dx, dy) from p (m)."""
    return (-normal[0] * dx - normal[1] * dy) / normal[2]


def _centre_rate(px: float, py: float, pz: float, goal: tuple, C_S: tuple, L_S: float
                 ) -> tuple[float, float, float]:
    """Return dp/dt of Eq. 65 at p, with zeta = r_g - p and the sign that moves p to the goal.

    The agent evaluates it five times a tick (the RK4 of the centre, and its law).
    """
    zx, zy, zz = goal[0] - px, goal[1] - py, goal[2] - pz
    dist = math.sqrt(zx * zx + zy * zy + zz * zz)
    if dist < 1e-12:
        return 0.0, 0.0, 0.0
    ez = math.exp(-abs(zz))
    gain = (1.0 - math.exp(-dist / L_S)) / L_S / dist
    return gain * ez * C_S[0] * zx, gain * ez * C_S[1] * zy, gain * C_S[2] * zz


def repulsion(rx: float, ry: float, rz: float, points, C: float, L: float
               ) -> tuple[float, float, float]:
    """Return -grad of sum_j C exp(-|r - r_j| / L) over ``points`` (rows of 3), N (Eq. 6, 45)."""
    ax = ay = az = 0.0
    for px, py, pz in points:
        dx, dy, dz = rx - px, ry - py, rz - pz
        dist = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
        w = (C / L) * math.exp(-dist / L) / dist
        ax += w * dx
        ay += w * dy
        az += w * dz
    return ax, ay, az


class AgentController:
    """The law of one agent. Call ``update`` once per control tick, in tick order."""

    def __init__(self, params: ControlParams, mission: Mission, control_period: float) -> None:
        if not control_period > 0:
            raise ControlError(f'control_period must be > 0, got {control_period!r}')
        self.params = params
        self.mission = mission
        self.control_period = float(control_period)
        self._normal = tuple(float(c) for c in mission.normal)
        self._p = tuple(float(c) for c in mission.start_centre)
        self._p_tick = 0           # p holds p(start_time + _p_tick * T_c)
        self._goal = tuple(float(v) for v in mission.goal)
        self._C_S = tuple(float(v) for v in params.C_S)
        self._gains = tuple(tuple(float(v) for v in g) for g in (params.Kp, params.Ki,
                                                                 params.Kd))
        self._integral = (0.0, 0.0, 0.0)   # of the PID error e = -f_A, per axis
        self._p_rate: tuple[float, float, float] | None = None  # dp/dt at _p, once known
        self._a = (1.0 + math.exp(params.beta)) ** 2            # the constant of Eq. 64
        leak = params.integral_leak_time
        self._leak_rate = 1.0 / leak if leak > 0 else 0.0

    @property
    def integral(self) -> np.ndarray:
        """The PID's integral of its error e = -[f_A]_k, per axis."""
        return np.array(self._integral)

    @property
    def centre(self) -> tuple[float, float, float]:
        """The agent's own swarm centre p at the last tick, m."""
        return self._p

    def centre_at(self, t: float) -> tuple[tuple[float, float, float],
                                            tuple[float, float, float]]:
        """Return p and dp/dt at the tick of time t (s), integrating Eq. 65 up to it."""
        tick = self._tick_of(t)
        if tick < self._p_tick:
            raise ControlError(f'time went backwards: tick {tick} after {self._p_tick}')
        self._advance_centre(tick)
        if self._p_rate is None:
            self._p_rate = _centre_rate(*self._p, self._goal, self._C_S, self.params.L_S)
        return self._p, self._p_rate

    def _tick_of(self, t: float) -> int:
        return int(round((t - self.mission.start_time) / self.control_period))

    def _advance_centre(self, tick: int) -> None:
        """Integrate Eq. 65 (RK4 on the tick grid) up to ``tick``; identical in every agent."""
        g, c, L, h = self._goal, self._C_S, self.params.L_S, self.control_period
        x, y, z = self._p
        while self._p_tick < tick:
            # dp/dt at p: the last tick's law already had it (the same function of the same p)
            a = self._p_rate if self._p_rate is not None else _centre_rate(x, y, z, g, c, L)
            self._p_rate = None
            b = _centre_rate(x + 0.5 * h * a[0], y + 0.5 * h * a[1], z + 0.5 * h * a[2], g, c, L)
            d = _centre_rate(x + 0.5 * h * b[0], y + 0.5 * h * b[1], z + 0.5 * h * b[2], g, c, L)
            e = _centre_rate(x + h * d[0], y + h * d[1], z + h * d[2], g, c, L)
            x += (h / 6.0) * (a[0] + 2 * b[0] + 2 * d[0] + e[0])
            y += (h / 6.0) * (a[1] + 2 * b[1] + 2 * d[1] + e[1])
            z += (h / 6.0) * (a[2] + 2 * b[2] + 2 * d[2] + e[2])
            self._p_tick += 1
        self._p = (x, y, z)

    def _attractive(self, rx: float, ry: float, rz: float, vx: float, vy: float, vz: float):
        """[f_A]_k of Eq. 66 and its time derivative, from own state and own p, dp/dt."""
        prm = self.params
        px, py, pz = self._p
        p_dot = self._p_rate
        if p_dot is None:
            p_dot = self._p_rate = _centre_rate(px, py, pz, self._goal, self._C_S, prm.L_S)
        dx, dy = rx - px, ry - py
        ddx, ddy = vx - p_dot[0], vy - p_dot[1]
        rho = math.hypot(dx, dy)
        fx = fy = fdx = fdy = 0.0
        if rho > 1e-9:
            f_xy, slope = _transport(rho, prm.beta, self._a)
            g = f_xy / rho                                               # f_xy / rho
            g_slope = (slope - g) / rho
            rho_dot = (dx * ddx + dy * ddy) / rho
            fx, fy = g * dx, g * dy
            fdx = g * ddx + g_slope * rho_dot * dx
            fdy = g * ddy + g_slope * rho_dot * dy
        n = self._normal
        delta = height_offset(n, dx, dy)
        delta_dot = height_offset(n, ddx, ddy)
        z_target = pz + prm.cable_length + delta                           # Eq. 5, z_g = p_z
        fz = prm.k_z * (rz - z_target)
        fdz = prm.k_z * (vz - p_dot[2] - delta_dot)
        return (fx, fy, fz), (fdx, fdy, fdz)

    def update(self, t: float, r, v, neighbours=None, obstacles=None
               ) -> tuple[float, float, float]:
        """Return the agent's command u_k for one tick, from what it senses.

        u_k (x, y, z), N, world frame, for tick time t (s), own position r (m) and velocity
        v (m/s), neighbour positions (k, 3) and obstacle points (m, 3) as sensed (arrays or
        sequences of rows).
        """
        try:
            rx, ry, rz = float(r[0]), float(r[1]), float(r[2])
            vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
            if len(r) != 3 or len(v) != 3:
                raise ValueError
        except (TypeError, ValueError, IndexError):
            raise ControlError('own position and velocity must be 3 numbers each') from None
        if not all(map(math.isfinite, (rx, ry, rz, vx, vy, vz))):
            raise ControlError('own position and velocity must be finite')
        tick = self._tick_of(t)
        if tick < self._p_tick:
            raise ControlError(f'time went backwards: tick {tick} after {self._p_tick}')
        self._advance_centre(tick)
        prm = self.params
        f, f_dot = self._attractive(rx, ry, rz, vx, vy, vz)
        kp, ki, kd = self._gains
        i = self._integral
        # the PID on e = -f_A: Kp e + Ki int(e) + Kd de/dt
        ux = kp[0] * -f[0] + ki[0] * i[0] - kd[0] * f_dot[0]
        uy = kp[1] * -f[1] + ki[1] * i[1] - kd[1] * f_dot[1]
        uz = kp[2] * -f[2] + ki[2] * i[2] - kd[2] * f_dot[2]
        h, q = self.control_period, self._leak_rate     # dI/dt = e - I / tau (tau 0: none)
        self._integral = (i[0] + (-f[0] - q * i[0]) * h, i[1] + (-f[1] - q * i[1]) * h,
                          i[2] + (-f[2] - q * i[2]) * h)
        uz += prm.u_g                                                       # Eq. 56
        for points, C, L in ((neighbours, prm.C_R, prm.L_R),                # Eq. 6
                             (obstacles, prm.C_o, prm.L_o)):                # Eq. 45
            if points is not None and len(points):
                if isinstance(points, np.ndarray):
                    points = points.reshape(-1, 3).tolist()
                ax, ay, az = repulsion(rx, ry, rz, points, C, L)
                ux, uy, uz = ux + ax, uy + ay, uz + az
        if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(uz)):
            raise ControlError('neighbour or obstacle positions must be finite')
        return ux, uy, uz
