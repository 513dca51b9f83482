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


class ControlError(ValueError):
    """A control parameter or input is invalid; the message names it."""


def _vec3(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ControlError(f'{name} must be 3 finite numbers, got {value!r}')
    return arr


@dataclass(frozen=True)
class ControlParams:
    """Gains of Table 1 (diagonals as 3-vectors), k_z of Eq. 5, and what the agent knows of
    the system it is part of: cable length L (m) and its gravity compensation u_g (N)."""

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
    cable_length: float = 4.5
    u_g: float = (20.0 / 7 + 1.3 + 2 * 0.003) * 9.8

    def __post_init__(self) -> None:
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
        for name in ('beta', 'C_R', 'C_o', 'k_z', 'u_g'):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0:
                raise ControlError(f'{name} must be finite and >= 0, got {v!r}')
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class Mission:
    """What every agent is told: goal r_g (m), desired azimuth and elevation (rad) of the
    normal of the anchor plane, swarm size n, start time (s) and p(start) (m)."""

    goal: np.ndarray
    azimuth: float
    elevation: float
    n: int
    start_time: float = 0.0
    start_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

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

    @property
    def normal(self) -> np.ndarray:
        """n' of Eq. 42."""
        c = math.cos(self.elevation)
        return np.array([c * math.cos(self.azimuth), c * math.sin(self.azimuth),
                         math.sin(self.elevation)])


def transport_field(rho: float | np.ndarray, beta: float) -> float | np.ndarray:
    """f_xy of Eq. 64 at horizontal distance rho (m) from p: 0 at 0, increasing, in [0, 1)."""
    a = (1.0 + np.exp(beta)) ** 2
    return 1.0 - a / ((1.0 + np.exp(beta - rho)) * (1.0 + np.exp(beta + rho)))


def transport_field_slope(rho: float, beta: float) -> float:
    """d f_xy / d rho."""
    a = (1.0 + math.exp(beta)) ** 2
    d = (1.0 + math.exp(beta - rho)) * (1.0 + math.exp(beta + rho))
    return a * (math.exp(beta + rho) - math.exp(beta - rho)) / (d * d)


def height_offset(normal: np.ndarray, dx: float, dy: float) -> float:
    """delta_k of Eq. 43 for the horizontal offset (dx, dy) of the agent from p."""
    return (-normal[0] * dx - normal[1] * dy) / normal[2]


def centre_rate(p: np.ndarray, goal: np.ndarray, C_S: np.ndarray, L_S: float) -> np.ndarray:
    """dp/dt of Eq. 65 with zeta = r_g - p and the sign that moves p toward the goal."""
    zeta = goal - p
    dist = float(np.linalg.norm(zeta))
    if dist < 1e-12:
        return np.zeros(3)
    ez = math.exp(-abs(zeta[2]))
    gain = (1.0 - math.exp(-dist / L_S)) / L_S
    return gain * np.array([ez, ez, 1.0]) * C_S * zeta / dist


def repulsion(r: np.ndarray, points: np.ndarray, C: float, L: float) -> np.ndarray:
    """-grad of sum C exp(-|r - r_j| / L) over ``points`` (k, 3) (Eq. 6 and 45), N."""
    if points.size == 0:
        return np.zeros(3)
    d = r - points
    dist = np.linalg.norm(d, axis=1)
    dist = np.maximum(dist, 1e-9)
    w = (C / L) * np.exp(-dist / L) / dist
    return (w[:, None] * d).sum(axis=0)


class AgentController:
    """The law of one agent. Call ``update`` once per control tick, in tick order."""

    def __init__(self, params: ControlParams, mission: Mission, control_period: float) -> None:
        if not control_period > 0:
            raise ControlError(f'control_period must be > 0, got {control_period!r}')
        self.params = params
        self.mission = mission
        self.control_period = float(control_period)
        self._normal = mission.normal
        self._p = mission.start_centre.copy()
        self._p_tick = 0           # p holds p(start_time + _p_tick * T_c)
        self.integral = np.zeros(3)

    @property
    def centre(self) -> np.ndarray:
        """The agent's own swarm centre p at the last tick, m."""
        return self._p.copy()

    def _tick_of(self, t: float) -> int:
        return int(round((t - self.mission.start_time) / self.control_period))

    def _advance_centre(self, tick: int) -> None:
        """Integrate Eq. 65 (RK4 on the tick grid) up to ``tick``; identical in every agent."""
        m, prm, h = self.mission, self.params, self.control_period
        while self._p_tick < tick:
            p = self._p
            k1 = centre_rate(p, m.goal, prm.C_S, prm.L_S)
            k2 = centre_rate(p + 0.5 * h * k1, m.goal, prm.C_S, prm.L_S)
            k3 = centre_rate(p + 0.5 * h * k2, m.goal, prm.C_S, prm.L_S)
            k4 = centre_rate(p + h * k3, m.goal, prm.C_S, prm.L_S)
            self._p = p + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            self._p_tick += 1

    def attractive_field(self, r: np.ndarray, v: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
        """[f_A]_k of Eq. 66 and its time derivative, from own state and own p, dp/dt."""
        prm = self.params
        p = self._p
        p_dot = centre_rate(p, self.mission.goal, prm.C_S, prm.L_S)
        dx, dy = r[0] - p[0], r[1] - p[1]
        ddx, ddy = v[0] - p_dot[0], v[1] - p_dot[1]
        rho = math.hypot(dx, dy)
        f = np.zeros(3)
        f_dot = np.zeros(3)
        if rho > 1e-9:
            g = float(transport_field(rho, prm.beta)) / rho          # f_xy / rho
            g_slope = (transport_field_slope(rho, prm.beta) - g) / rho
            rho_dot = (dx * ddx + dy * ddy) / rho
            f[0], f[1] = g * dx, g * dy
            f_dot[0] = g * ddx + g_slope * rho_dot * dx
            f_dot[1] = g * ddy + g_slope * rho_dot * dy
        n = self._normal
        delta = height_offset(n, dx, dy)
        delta_dot = height_offset(n, ddx, ddy)
        z_target = p[2] + prm.cable_length + delta                      # Eq. 5, z_g = p_z
        f[2] = prm.k_z * (r[2] - z_target)
        f_dot[2] = prm.k_z * (v[2] - p_dot[2] - delta_dot)
        return f, f_dot

    def update(self, t: float, r: np.ndarray, v: np.ndarray,
               neighbours: np.ndarray | None = None,
               obstacles: np.ndarray | None = None) -> np.ndarray:
        """u_k (3,), N, world frame, for tick time t (s), own position r (m) and velocity v
        (m/s), neighbour positions (k, 3) and obstacle points (m, 3) as sensed."""
        r = np.asarray(r, dtype=float)
        v = np.asarray(v, dtype=float)
        if r.shape != (3,) or v.shape != (3,) or not (np.all(np.isfinite(r)) and
                                                     np.all(np.isfinite(v))):
            raise ControlError('own position and velocity must be 3 finite numbers each')
        tick = self._tick_of(t)
        if tick < self._p_tick:
            raise ControlError(f'time went backwards: tick {tick} after {self._p_tick}')
        self._advance_centre(tick)
        prm = self.params
        f, f_dot = self.attractive_field(r, v)
        e = -f
        u_pid = prm.Kp * e + prm.Ki * self.integral - prm.Kd * f_dot
        self.integral += e * self.control_period
        u = u_pid
        u[2] += prm.u_g                                                     # Eq. 56
        if neighbours is not None and len(neighbours):
            u += repulsion(r, np.asarray(neighbours, dtype=float).reshape(-1, 3),
                           prm.C_R, prm.L_R)                                # Eq. 6
        if obstacles is not None and len(obstacles):
            u += repulsion(r, np.asarray(obstacles, dtype=float).reshape(-1, 3),
                           prm.C_o, prm.L_o)                                # Eq. 45
        return u
