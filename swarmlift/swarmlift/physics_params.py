"""The physical parameters of swarmlift (Table 1 of the paper) and their checks.

Apart from the compiled physics (``swarmlift.physics``) so that what reads a scenario (the
recorder, the summary, the agents' parameter checks) need not import numba: that import is
some 0.4 s of a process's start. Never imports rclpy or numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

G_DEFAULT = 9.8


class PhysicsError(ValueError):
    """A physical parameter or input is out of its allowed range; the message names it."""


def _check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PhysicsError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rng = '>= 0' if allow_zero else '> 0'
        raise PhysicsError(f'{name} must be finite and {rng}, got {value!r}')
    return v


def ring_anchors(n: int, radius: float) -> np.ndarray:
    """Return n anchors equally spaced on a circle in the body x-y plane.

    Anchors c_k^B, (n, 3) m, body frame, on a circle through the CoM: anchor k (1-based) at
    angle 2 pi (k - 1) / n from body x.
    """
    ang = 2.0 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], axis=1)


@dataclass(frozen=True)
class PhysicsParams:
    """Physical parameters (SI units). Table 1 of the paper plus the drag the paper leaves open.

    ``anchors`` (n, 3): c_k^B in the payload body frame; ``inertia`` (3,) principal moments or
    (3, 3) tensor, kg m^2, body frame.
    """

    n: int = 7
    t_n: int = 2
    m_P: float = 20.0
    inertia: np.ndarray = field(default_factory=lambda: np.array([291.67, 291.67, 250.0]))
    m: float = 1.3
    m_t: float = 0.003
    l_free: float = 1.5
    k_t: float = 10073.0
    b_t: float = 0.1
    c_agent: float = 1.0
    c_payload: float = 1.0
    g: float = G_DEFAULT
    anchors: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ('n', 't_n'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise PhysicsError(f'{name} must be an integer >= 1, got {v!r}')
            object.__setattr__(self, name, int(v))
        for name in ('m_P', 'm', 'm_t', 'l_free', 'k_t'):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name)))
        for name in ('b_t', 'c_agent', 'c_payload', 'g'):
            object.__setattr__(self, name, _check_positive(name, getattr(self, name), True))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise PhysicsError(f'inertia must be 3 finite moments or a 3x3 tensor, got '
                               f'shape {inertia.shape}')
        if not np.allclose(inertia, inertia.T) or np.linalg.eigvalsh(inertia).min() <= 0:
            raise PhysicsError('inertia must be symmetric positive definite, got '
                               f'{inertia.tolist()}')
        object.__setattr__(self, 'inertia', inertia)
        anchors = ring_anchors(self.n, 5.0) if self.anchors is None else \
            np.asarray(self.anchors, dtype=float)
        if anchors.shape != (self.n, 3) or not np.all(np.isfinite(anchors)):
            raise PhysicsError(f'anchors must be finite with shape ({self.n}, 3), got shape '
                               f'{anchors.shape}')
        object.__setattr__(self, 'anchors', anchors)

    @property
    def cable_length(self) -> float:
        """L = l_free (t_n + 1), the unstretched cable length, m."""
        return self.l_free * (self.t_n + 1)

    @property
    def u_hover(self) -> float:
        """Gravity compensation magnitude of one agent, N: (m_P / n + m + t_n m_t) g.

        Eq. 56 of the paper is the m_t -> 0 limit; the term t_n m_t g (from the derivation
        before Eq. 113) makes the hover an exact equilibrium of the lumped-mass model.
        """
        return (self.m_P / self.n + self.m + self.t_n * self.m_t) * self.g

    def packed(self) -> np.ndarray:
        """Scalars in the order the compiled kernels read them."""
        return np.array([self.n, self.t_n, self.m_P, self.m, self.m_t, self.l_free, self.k_t,
                         self.b_t, self.c_agent, self.c_payload, self.g], dtype=np.float64)


def check_rates(dt: float, control_period: float) -> int:
    """Return the number of physics steps per control period; the step must divide it."""
    _check_positive('physics dt', dt)
    _check_positive('control period', control_period)
    if dt > control_period:
        raise PhysicsError(f'physics dt ({dt} s) must not exceed the control period '
                           f'({control_period} s)')
    ratio = control_period / dt
    steps = int(round(ratio))
    if abs(ratio - steps) > 1e-9 * ratio:
        raise PhysicsError(f'physics dt ({dt} s) must divide the control period '
                           f'({control_period} s) exactly; ratio is {ratio:.6g}')
    return steps


def default_dt(engine: str, cable: str = 'tendon') -> float:
    """Return the physics step an engine takes when sim.physics_dt is not given, s.

    The lumped cable's axial mode needs 0.25 ms (swarmlift.physics.Stepper), and so does
    MuJoCo's chain of the same masses and springs; MuJoCo's inextensible tendons take 1 ms
    (docs/engines.md measures them).
    """
    return 1e-3 if engine == 'mujoco' and cable == 'tendon' else 2.5e-4


# The PX4 SITL model of the 3DR Iris (Tools/sitl_gazebo, models/iris/iris.sdf): a 1.5 kg
# quadrotor, the published vehicle closest to the paper's 1.3 kg agents; its principal moments
# of inertia (kg m^2) and arm (m, motor to the centre).
IRIS_INERTIA = (0.029125, 0.029125, 0.055225)
IRIS_ARM = 0.25
VEHICLES = ('point_mass', 'multirotor')


@dataclass(frozen=True)
class VehicleParams:
    """How an agent's vehicle turns the law's force u_k into a force on it (SI units).

    ``point_mass``: at once and exactly (the paper). ``multirotor``: a rigid body whose only
    force is its collective thrust along its body z axis, in [0, thrust_to_weight * u_hover],
    with a first-order motor response, the thrust's direction set by an onboard attitude
    controller (swarmlift.multirotor) of time constant ``attitude_time_constant``, body rates
    bounded by ``max_body_rate`` and torques by what one rotor at full thrust gives at
    ``arm_length``.
    """

    model: str = 'point_mass'
    inertia: tuple = IRIS_INERTIA
    arm_length: float = IRIS_ARM
    thrust_to_weight: float = 2.0
    motor_time_constant: float = 0.03
    attitude_time_constant: float = 0.15   # PX4's default roll and pitch gain, 6.5 1/s
    max_body_rate: float = 3.84            # rad/s: PX4's default limit, 220 deg/s

    def __post_init__(self) -> None:
        if self.model not in VEHICLES:
            raise PhysicsError(f'vehicle.model must be one of {list(VEHICLES)}, got '
                               f'{self.model!r}')
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3,) or not np.all(np.isfinite(inertia)) or inertia.min() <= 0:
            raise PhysicsError(f'vehicle.inertia must be 3 principal moments > 0, got '
                               f'{self.inertia!r}')
        object.__setattr__(self, 'inertia', tuple(float(v) for v in inertia))
        for name in ('arm_length', 'motor_time_constant', 'attitude_time_constant',
                     'max_body_rate'):
            object.__setattr__(self, name, _check_positive(f'vehicle.{name}',
                                                           getattr(self, name)))
        ttw = _check_positive('vehicle.thrust_to_weight', self.thrust_to_weight)
        if ttw <= 1.0:
            raise PhysicsError(f'vehicle.thrust_to_weight must be > 1 (it must lift its share '
                               f'of the payload), got {self.thrust_to_weight!r}')
        object.__setattr__(self, 'thrust_to_weight', ttw)

    @property
    def multirotor(self) -> bool:
        """Return whether the vehicle is the multirotor model."""
        return self.model == 'multirotor'

    def check_step(self, dt: float) -> None:
        """Refuse a physics step the explicit motor and rate loops cannot follow stably."""
        for name, tau in (('motor_time_constant', self.motor_time_constant),
                          ('attitude_time_constant / 4 (the rate loop)',
                           self.attitude_time_constant / 4)):
            if tau < dt:
                raise PhysicsError(f'vehicle.{name} ({tau:g} s) must be at least the physics '
                                   f'dt ({dt:g} s)')

    def packed(self, u_hover: float) -> np.ndarray:
        """Scalars in the order the compiled multirotor kernel reads them."""
        t_max = self.thrust_to_weight * u_hover
        k_r = 1.0 / self.attitude_time_constant
        torque_max = self.arm_length * t_max / 4.0   # one rotor at full thrust
        return np.array([t_max, 1.0 / self.motor_time_constant, k_r, 4.0 * k_r,
                         self.max_body_rate, torque_max, *self.inertia], dtype=np.float64)


@dataclass(frozen=True)
class GroundParams:
    """A flat ground at z = ``height``: compliant contact with regularized Coulomb friction.

    Every contact point (the payload's two rims, each cable element, each agent) is a
    spring-damper against the plane, scaled to the body it belongs to so that one setting fits
    a 3 g cable element and a 20 kg payload: a point mass resting on the ground sinks
    g / frequency^2 (2.7 mm at 60 rad/s), with ``damping_ratio`` of its critical damping, and
    so does the payload resting on one rim point (resting flat on a rim, g / (rim_points
    frequency^2)), so that a corner landing does not sink deep. The normal force only pushes.
    Friction opposes the point's sliding velocity v_t with ``friction`` times the normal force,
    smoothed below ``slip_speed`` (|F_t| = mu N |v_t| / sqrt(|v_t|^2 + v_s^2)), so it never
    adds energy. The payload meets the ground at
    ``rim_points`` points equally spaced on each rim of its cylinder (payload_shape).
    """

    height: float = 0.0
    frequency: float = 60.0       # rad/s
    damping_ratio: float = 1.0
    friction: float = 0.6
    slip_speed: float = 0.02      # m/s
    rim_points: int = 16

    def __post_init__(self) -> None:
        h = float(self.height)
        if not math.isfinite(h):
            raise PhysicsError(f'world.ground.height must be finite, got {self.height!r}')
        object.__setattr__(self, 'height', h)
        for name in ('frequency', 'slip_speed'):
            object.__setattr__(self, name, _check_positive(f'world.ground.{name}',
                                                           getattr(self, name)))
        for name in ('damping_ratio', 'friction'):
            object.__setattr__(self, name, _check_positive(f'world.ground.{name}',
                                                           getattr(self, name), True))
        k = self.rim_points
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 3:
            raise PhysicsError(f'world.ground.rim_points must be an integer >= 3, got {k!r}')
        object.__setattr__(self, 'rim_points', int(k))

    def check_step(self, dt: float) -> None:
        """Refuse a physics step the explicit contact cannot follow stably."""
        # semi-implicit Euler on a damped oscillator is stable for dt w (zeta + sqrt(1 +
        # zeta^2)) < 2 (kept below 1); the stiffest mode is the payload flat on a rim, w and
        # zeta both sqrt(rim_points) times; the friction's stiffest rate is mu g / v_s
        root = math.sqrt(self.rim_points)
        w, zeta = self.frequency * root, self.damping_ratio * root
        if dt * w * (zeta + math.sqrt(1.0 + zeta ** 2)) >= 1.0 or \
                dt * self.friction * 9.81 / self.slip_speed >= 1.0:
            raise PhysicsError(f'world.ground: the physics dt ({dt:g} s) is too long for '
                               f'frequency {self.frequency:g} rad/s, damping_ratio '
                               f'{self.damping_ratio:g}, '
                               f'friction {self.friction:g} and slip_speed {self.slip_speed:g} '
                               'm/s: lower the frequency or raise the slip speed')

    def rim(self, radius: float, length: float) -> np.ndarray:
        """Return the payload's contact points (2 rim_points, 3), m, body frame."""
        ang = 2.0 * np.pi * np.arange(self.rim_points) / self.rim_points
        ring = np.stack([radius * np.cos(ang), radius * np.sin(ang),
                         np.zeros(self.rim_points)], axis=1)
        lo, hi = ring.copy(), ring.copy()
        lo[:, 2], hi[:, 2] = -0.5 * length, 0.5 * length
        return np.concatenate([lo, hi])

    def packed(self) -> np.ndarray:
        """Scalars in the order the compiled contact kernel reads them (first: on)."""
        return np.array([1.0, self.height, self.frequency, self.damping_ratio, self.friction,
                         self.slip_speed, float(self.rim_points)], dtype=np.float64)


NO_GROUND = np.zeros(7)   # the packed form of no ground: the kernels skip the contact
