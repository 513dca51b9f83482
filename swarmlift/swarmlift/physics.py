"""Physics core of swarmlift: rigid payload, lumped-mass cables that go slack, point-mass agents.

Implements Eq. 29-38 of the paper. World frame: x, y horizontal, z up; gravity (0, 0, -g).
The payload is a rigid body (Eq. 35-37) with body-frame angular velocity; each agent k hangs
the payload by a cable of ``t_n`` lumped masses ``m_t`` joined by ``t_n + 1`` spring-dampers
(``k_t``, ``b_t``, rest length ``l_free``) that transmit nothing when shorter than ``l_free``
(the switch alpha of Eq. 29). Agents are point masses with linear drag and a control force u_k
(Eq. 38); u_k = 0 is loss of control.

State: one flat float64 array; ``Layout.view`` gives named views of it:

    r_P (3)        payload CoM position, m, world
    v_P (3)        payload CoM velocity, m/s, world
    R (3, 3)       attitude, body to world (columns b_x, b_y, b_z of Eq. 27)
    w (3)          payload angular velocity, rad/s, body frame
    r_a (n, 3)     agent positions, m            v_a (n, 3)  agent velocities, m/s
    s (n, t_n, 3)  cable element positions, m    sd (n, t_n, 3) their velocities, m/s
                   (element 1 next to the payload, element t_n next to the agent)

``rhs(t, x, u, params)`` is dx/dt of these equations (for scipy's ``solve_ivp``; R evolves by
dR/dt = R [w]x, Eq. 37). ``Stepper`` integrates the same accelerations with a fixed-step
semi-implicit (symplectic) Euler scheme and an exact rotation update, compiled with numba.
This module never imports rclpy.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numba
import numpy as np

from swarmlift.multirotor import hover as vehicles_at_hover
from swarmlift.multirotor import vehicle_rates
from swarmlift.physics_params import (
    NO_GROUND,
    GroundParams,
    PhysicsError,
    PhysicsParams,
    VehicleParams,
    check_rates,
)


class State(NamedTuple):
    """Named views of the state vector: payload, agents and cable elements."""

    r_P: np.ndarray
    v_P: np.ndarray
    R: np.ndarray
    w: np.ndarray
    r_a: np.ndarray
    v_a: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    # the multirotor vehicles only (swarmlift.multirotor): attitude, body rate, thrust
    R_v: np.ndarray | None = None
    w_v: np.ndarray | None = None
    thrust: np.ndarray | None = None


# The flat state, one home for its offsets: Layout's named views and the compiled kernels both
# read these. r_P, v_P (3 each), R (9, row-major), w (3), then per agent r_a, v_a (3 n each),
# then per cable element s, sd (3 n t_n each); multirotor vehicles add R_v (9 n), w_v (3 n) and
# thrust (n) at the end, so the point-mass kernels read the same offsets either way.
O_RP, O_VP, O_R, O_W, O_RA = 0, 3, 6, 15, 18


@numba.njit(cache=True, inline='always')
def _offsets(n, tn):
    """Offsets of v_a, s, sd and the size of the flat state of n agents, t_n elements each."""
    o_va = O_RA + 3 * n
    o_s = o_va + 3 * n
    o_sd = o_s + 3 * n * tn
    return o_va, o_s, o_sd, o_sd + 3 * n * tn


class Layout:
    """Offsets of the named parts in the flat state of n agents with t_n elements each."""

    def __init__(self, n: int, t_n: int, vehicles: bool = False) -> None:
        self.n, self.t_n = n, t_n
        o_va, o_s, o_sd, self.o_v = _offsets.py_func(n, t_n)
        starts = [('r_P', O_RP, O_VP), ('v_P', O_VP, O_R), ('R', O_R, O_W), ('w', O_W, O_RA),
                  ('r_a', O_RA, o_va), ('v_a', o_va, o_s), ('s', o_s, o_sd),
                  ('sd', o_sd, self.o_v)]
        self._shapes = {'r_P': (3,), 'v_P': (3,), 'R': (3, 3), 'w': (3,), 'r_a': (n, 3),
                        'v_a': (n, 3), 's': (n, t_n, 3), 'sd': (n, t_n, 3)}
        self.size = self.o_v
        if vehicles:
            o = self.o_v
            starts += [('R_v', o, o + 9 * n), ('w_v', o + 9 * n, o + 12 * n),
                       ('thrust', o + 12 * n, o + 13 * n)]
            self._shapes.update(R_v=(n, 3, 3), w_v=(n, 3), thrust=(n,))
            self.size = o + 13 * n
        self.slices: dict[str, slice] = {name: slice(a, b) for name, a, b in starts}

    def view(self, x: np.ndarray) -> State:
        """Named views (not copies) into ``x``; writing to them writes ``x``."""
        if x.shape != (self.size,):
            raise PhysicsError(f'state must have shape ({self.size},), got {x.shape}')
        return State(*(x[self.slices[k]].reshape(self._shapes[k]) for k in State._fields
                       if k in self.slices))

    def zeros(self) -> np.ndarray:
        """Return a zero state vector (every rotation the identity)."""
        x = np.zeros(self.size)
        x[self.slices['R']] = np.eye(3).ravel()
        if 'R_v' in self.slices:
            x[self.slices['R_v']] = np.tile(np.eye(3).ravel(), self.n)
        return x


# --- compiled kernels ------------------------------------------------------------------------
# (the offsets of the flat state are the O_* constants and _offsets above)

@numba.njit(cache=True, inline='always')
def _segment(plx, ply, plz, vlx, vly, vlz, pux, puy, puz, vux, vuy, vuz, k_t, b_t, l_free):
    """Tension (N) and unit vector lower->upper of one spring-damper (Eq. 29; 0 when slack)."""
    d0 = pux - plx
    d1 = puy - ply
    d2 = puz - plz
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    u0 = d0 / length
    u1 = d1 / length
    u2 = d2 / length
    stretch = length - l_free
    if stretch > 0.0:
        rate = u0 * (vux - vlx) + u1 * (vuy - vly) + u2 * (vuz - vlz)
        tension = k_t * stretch + b_t * rate
    else:
        tension = 0.0
    return tension, u0, u1, u2


@numba.njit(cache=True)
def _xdot(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, out, tensions, contact):
    """dx/dt of the full model into ``out``; segment tensions (n, t_n + 1) into ``tensions``.

    With a ground (gnd[0] > 0, GroundParams.packed) its contact forces are added, and their
    normal parts summed into ``contact`` (payload, cable elements, agents), N.
    """
    n = int(prm[0])
    tn = int(prm[1])
    m_P = prm[2]
    m = prm[3]
    m_t = prm[4]
    l_free = prm[5]
    k_t = prm[6]
    b_t = prm[7]
    c_a = prm[8]
    c_P = prm[9]
    g = prm[10]
    o_ra = O_RA
    o_va, o_s, o_sd, _ = _offsets(n, tn)
    r00, r01, r02 = x[O_R], x[O_R + 1], x[O_R + 2]
    r10, r11, r12 = x[O_R + 3], x[O_R + 4], x[O_R + 5]
    r20, r21, r22 = x[O_R + 6], x[O_R + 7], x[O_R + 8]
    w0, w1, w2 = x[O_W], x[O_W + 1], x[O_W + 2]
    # kinematics: positions change with velocities, dR/dt = R [w]x (Eq. 37)
    for i in range(3):
        out[O_RP + i] = x[O_VP + i]
        ri0, ri1, ri2 = x[O_R + 3 * i], x[O_R + 1 + 3 * i], x[O_R + 2 + 3 * i]
        out[O_R + 3 * i] = ri1 * w2 - ri2 * w1
        out[O_R + 1 + 3 * i] = ri2 * w0 - ri0 * w2
        out[O_R + 2 + 3 * i] = ri0 * w1 - ri1 * w0
    for i in range(o_ra, o_va):
        out[i] = x[i + 3 * n]
    for i in range(o_s, o_sd):
        out[i] = x[i + 3 * n * tn]
    # payload: drag, gravity, wind (Eq. 35)
    Fx = -c_P * x[O_VP] + f_ext[0]
    Fy = -c_P * x[O_VP + 1] + f_ext[1]
    Fz = -c_P * x[O_VP + 2] + f_ext[2] - m_P * g
    tx = 0.0  # moment about the CoM, world frame
    ty = 0.0
    tz = 0.0
    # angular velocity in the world frame, for anchor velocities (Eq. 33)
    wx = r00 * w0 + r01 * w1 + r02 * w2
    wy = r10 * w0 + r11 * w1 + r12 * w2
    wz = r20 * w0 + r21 * w1 + r22 * w2
    for k in range(n):
        # anchor c_k^I and its velocity (Eq. 32-33)
        ax = r00 * anchors[k, 0] + r01 * anchors[k, 1] + r02 * anchors[k, 2]
        ay = r10 * anchors[k, 0] + r11 * anchors[k, 1] + r12 * anchors[k, 2]
        az = r20 * anchors[k, 0] + r21 * anchors[k, 1] + r22 * anchors[k, 2]
        plx = x[O_RP] + ax
        ply = x[O_RP + 1] + ay
        plz = x[O_RP + 2] + az
        vlx = x[O_VP] + wy * az - wz * ay
        vly = x[O_VP + 1] + wz * ax - wx * az
        vlz = x[O_VP + 2] + wx * ay - wy * ax
        acc_prev = -1  # slot in out of the lower node's acceleration (-1: the payload)
        for j in range(tn + 1):
            if j < tn:
                base = o_s + 3 * (k * tn + j)
                a = o_sd + 3 * (k * tn + j)  # acceleration slot = the velocity's slot
            else:
                base = o_ra + 3 * k
                a = o_va + 3 * k
            pux, puy, puz = x[base], x[base + 1], x[base + 2]
            vux, vuy, vuz = x[a], x[a + 1], x[a + 2]
            T, u0, u1, u2 = _segment(plx, ply, plz, vlx, vly, vlz, pux, puy, puz,
                                     vux, vuy, vuz, k_t, b_t, l_free)
            tensions[k, j] = T
            fx = T * u0
            fy = T * u1
            fz = T * u2
            if acc_prev < 0:  # force on the anchor: payload force and moment (Eq. 35-36)
                Fx += fx
                Fy += fy
                Fz += fz
                tx += ay * fz - az * fy
                ty += az * fx - ax * fz
                tz += ax * fy - ay * fx
            else:  # force on the lower cable element (Eq. 30, 34)
                out[acc_prev] += fx / m_t
                out[acc_prev + 1] += fy / m_t
                out[acc_prev + 2] += fz / m_t
            # the upper node: the opposite force, plus its own gravity (and drag, input)
            if j < tn:
                out[a] = -fx / m_t
                out[a + 1] = -fy / m_t
                out[a + 2] = -fz / m_t - g
            else:  # the agent (Eq. 38)
                out[a] = (-fx - c_a * vux + u[k, 0]) / m
                out[a + 1] = (-fy - c_a * vuy + u[k, 1]) / m
                out[a + 2] = (-fz - c_a * vuz + u[k, 2]) / m - g
            acc_prev = a
            plx, ply, plz = pux, puy, puz
            vlx, vly, vlz = vux, vuy, vuz
    out[O_VP] = Fx / m_P
    out[O_VP + 1] = Fy / m_P
    out[O_VP + 2] = Fz / m_P
    # Euler's equation in the body frame (Eq. 36): I dw/dt = -w x (I w) + M_B, M_B = R^T M
    tb0 = r00 * tx + r10 * ty + r20 * tz
    tb1 = r01 * tx + r11 * ty + r21 * tz
    tb2 = r02 * tx + r12 * ty + r22 * tz
    Iw0 = inertia[0, 0] * w0 + inertia[0, 1] * w1 + inertia[0, 2] * w2
    Iw1 = inertia[1, 0] * w0 + inertia[1, 1] * w1 + inertia[1, 2] * w2
    Iw2 = inertia[2, 0] * w0 + inertia[2, 1] * w1 + inertia[2, 2] * w2
    e0 = tb0 - (w1 * Iw2 - w2 * Iw1)
    e1 = tb1 - (w2 * Iw0 - w0 * Iw2)
    e2 = tb2 - (w0 * Iw1 - w1 * Iw0)
    for i in range(3):
        out[O_W + i] = inertia_inv[i, 0] * e0 + inertia_inv[i, 1] * e1 + inertia_inv[i, 2] * e2
    if gnd[0] > 0.0:
        _ground(x, gnd, rim, prm, inertia_inv, out, contact)


@numba.njit(cache=True, inline='always')
def _friction(vx, vy, fn, mu, vs):
    """Return the x-y friction force on a point sliding at (vx, vy) under normal force fn."""
    s = mu * fn / math.sqrt(vx * vx + vy * vy + vs * vs)
    return -s * vx, -s * vy


@numba.njit(cache=True)
def _ground(x, gnd, rim, prm, inertia_inv, out, contact):
    """Add the ground's contact accelerations to ``out`` (GroundParams has the model)."""
    n = int(prm[0])
    tn = int(prm[1])
    m_P = prm[2]
    o_va, o_s, o_sd, _ = _offsets(n, tn)
    h, w, zeta, mu, vs = gnd[1], gnd[2], gnd[3], gnd[4], gnd[5]
    kk = w * w            # stiffness and damping per kg of the body a point belongs to
    bb = 2.0 * zeta * w
    contact[0] = contact[1] = contact[2] = 0.0
    # the payload's rim points: force and moment about the CoM
    share = m_P   # each rim point as stiff as the whole payload on one point
    r00, r01, r02 = x[O_R], x[O_R + 1], x[O_R + 2]
    r10, r11, r12 = x[O_R + 3], x[O_R + 4], x[O_R + 5]
    r20, r21, r22 = x[O_R + 6], x[O_R + 7], x[O_R + 8]
    w0, w1, w2 = x[O_W], x[O_W + 1], x[O_W + 2]
    wx = r00 * w0 + r01 * w1 + r02 * w2
    wy = r10 * w0 + r11 * w1 + r12 * w2
    wz = r20 * w0 + r21 * w1 + r22 * w2
    Fx = Fy = Fz = tx = ty = tz = 0.0
    for i in range(rim.shape[0]):
        az = r20 * rim[i, 0] + r21 * rim[i, 1] + r22 * rim[i, 2]
        depth = h - x[O_RP + 2] - az
        if depth <= 0.0:
            continue
        ax = r00 * rim[i, 0] + r01 * rim[i, 1] + r02 * rim[i, 2]
        ay = r10 * rim[i, 0] + r11 * rim[i, 1] + r12 * rim[i, 2]
        vx = x[O_VP] + wy * az - wz * ay
        vy = x[O_VP + 1] + wz * ax - wx * az
        vz = x[O_VP + 2] + wx * ay - wy * ax
        fn = share * (kk * depth - bb * vz)
        if fn <= 0.0:   # the ground pushes, never pulls
            continue
        fx, fy = _friction(vx, vy, fn, mu, vs)
        Fx += fx
        Fy += fy
        Fz += fn
        tx += ay * fn - az * fy
        ty += az * fx - ax * fn
        tz += ax * fy - ay * fx
        contact[0] += fn
    out[O_VP] += Fx / m_P
    out[O_VP + 1] += Fy / m_P
    out[O_VP + 2] += Fz / m_P
    tb0 = r00 * tx + r10 * ty + r20 * tz
    tb1 = r01 * tx + r11 * ty + r21 * tz
    tb2 = r02 * tx + r12 * ty + r22 * tz
    for i in range(3):
        out[O_W + i] += inertia_inv[i, 0] * tb0 + inertia_inv[i, 1] * tb1 + \
            inertia_inv[i, 2] * tb2
    # the point masses: cable elements (m_t), then agents (m); accelerations per kg
    for j in range(n * tn + n):
        if j < n * tn:
            p, v, mass, c = o_s + 3 * j, o_sd + 3 * j, prm[4], 1
        else:
            p, v, mass, c = O_RA + 3 * (j - n * tn), o_va + 3 * (j - n * tn), prm[3], 2
        depth = h - x[p + 2]
        if depth <= 0.0:
            continue
        an = kk * depth - bb * x[v + 2]
        if an <= 0.0:
            continue
        fx, fy = _friction(x[v], x[v + 1], an, mu, vs)
        out[v] += fx
        out[v + 1] += fy
        out[v + 2] += an
        contact[c] += mass * an


@numba.njit(cache=True)
def _rotate(x, dt):
    """R <- R exp([w dt]x) (Rodrigues) on the flat state, exact for a constant body rate."""
    _rotate_at(x, O_R, O_W, dt)


@numba.njit(cache=True, inline='always')
def _rotate_at(x, o_r, o_w, dt):
    """Rotate the R at ``o_r`` of the flat state by the body rate at ``o_w`` over dt."""
    t0 = x[o_w] * dt
    t1 = x[o_w + 1] * dt
    t2 = x[o_w + 2] * dt
    th2 = t0 * t0 + t1 * t1 + t2 * t2
    if th2 < 1e-24:
        return
    if th2 < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    # E = I + a K + b K^2 with K = [t]x; K^2 = t t^T - |t|^2 I
    e00 = 1.0 + b * (t0 * t0 - th2)
    e11 = 1.0 + b * (t1 * t1 - th2)
    e22 = 1.0 + b * (t2 * t2 - th2)
    e01 = -a * t2 + b * t0 * t1
    e10 = a * t2 + b * t0 * t1
    e02 = a * t1 + b * t0 * t2
    e20 = -a * t1 + b * t0 * t2
    e12 = -a * t0 + b * t1 * t2
    e21 = a * t0 + b * t1 * t2
    for i in range(3):
        o = o_r + 3 * i
        ri0, ri1, ri2 = x[o], x[o + 1], x[o + 2]
        x[o] = ri0 * e00 + ri1 * e10 + ri2 * e20
        x[o + 1] = ri0 * e01 + ri1 * e11 + ri2 * e21
        x[o + 2] = ri0 * e02 + ri1 * e12 + ri2 * e22


@numba.njit(cache=True)
def _orthonormalize(R):
    """Nearest-rotation fix of round-off (Gram-Schmidt on the columns)."""
    c0 = R[:, 0] / math.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2 + R[2, 0] ** 2)
    c1 = R[:, 1] - np.sum(c0 * R[:, 1]) * c0
    c1 = c1 / math.sqrt(np.sum(c1 * c1))
    c2 = np.array([c0[1] * c1[2] - c0[2] * c1[1], c0[2] * c1[0] - c0[0] * c1[2],
                   c0[0] * c1[1] - c0[1] * c1[0]])
    R[:, 0] = c0
    R[:, 1] = c1
    R[:, 2] = c2


@numba.njit(cache=True, inline='always')
def _euler(x, xd, dt, n, tn):
    """One semi-implicit Euler step of the point-mass model's part of ``x`` from ``xd``.

    Velocities from accelerations at the current state, then positions from the new velocities,
    attitude by the exact rotation of the new body rate.
    """
    o_va, o_s, o_sd, size = _offsets(n, tn)
    for i in range(O_VP, O_VP + 3):
        x[i] += dt * xd[i]
    for i in range(O_W, O_W + 3):
        x[i] += dt * xd[i]
    for i in range(o_va, o_s):
        x[i] += dt * xd[i]
    for i in range(o_sd, size):
        x[i] += dt * xd[i]
    for i in range(3):
        x[O_RP + i] += dt * x[O_VP + i]
    for i in range(O_RA, o_va):
        x[i] += dt * x[i + 3 * n]
    for i in range(o_s, o_sd):
        x[i] += dt * x[i + 3 * n * tn]
    _rotate(x, dt)


@numba.njit(cache=True)
def _orthonormalize_at(x, o_r):
    """Fix the round-off of the R at ``o_r`` of the flat state (row-major)."""
    R = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R[i, j] = x[o_r + 3 * i + j]
    _orthonormalize(R)
    for i in range(3):
        for j in range(3):
            x[o_r + 3 * i + j] = R[i, j]


@numba.njit(cache=True)
def _integrate(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, dt, nsteps,
               tensions, contact):
    """Take nsteps of semi-implicit Euler with an exact rotation update (point masses)."""
    n = int(prm[0])
    tn = int(prm[1])
    xd = np.empty(_offsets(n, tn)[3])
    for _ in range(nsteps):
        _xdot(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, xd, tensions,
              contact)
        _euler(x, xd, dt, n, tn)
    _orthonormalize_at(x, O_R)


@numba.njit(cache=True)
def _xdot_mr(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, vprm, out, tensions,
             force, contact):
    """dx/dt with multirotor vehicles: the vehicles' rates, then the rest under their thrust."""
    n = int(prm[0])
    o_v = _offsets(n, int(prm[1]))[3]
    vehicle_rates(x, u, vprm, n, o_v, out, force)
    _xdot(x, force, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, out, tensions,
          contact)


@numba.njit(cache=True)
def _integrate_mr(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, vprm, dt,
                  nsteps, tensions, force, contact):
    """Take nsteps of semi-implicit Euler with multirotor vehicles.

    The vehicles' body rates and thrusts step with the velocities, their attitudes by the exact
    rotation of the new body rate, as the payload's.
    """
    n = int(prm[0])
    tn = int(prm[1])
    o_v = _offsets(n, tn)[3]
    o_w = o_v + 9 * n
    size = o_v + 13 * n
    xd = np.empty(size)
    for _ in range(nsteps):
        _xdot_mr(x, u, f_ext, prm, anchors, inertia, inertia_inv, gnd, rim, vprm, xd, tensions,
                 force, contact)
        _euler(x, xd, dt, n, tn)
        for i in range(o_w, size):
            x[i] += dt * xd[i]
        for k in range(n):
            _rotate_at(x, o_v + 9 * k, o_w + 3 * k, dt)
    _orthonormalize_at(x, O_R)
    for k in range(n):
        _orthonormalize_at(x, o_v + 9 * k)


@numba.njit(cache=True)
def _all_finite(a):  # pragma: no cover - compiled
    """Return whether every element of ``a`` is finite.

    np.all(np.isfinite(a)) without temporaries: the sim asks it twice a control period.
    """
    for v in a.flat:
        if not np.isfinite(v):
            return False
    return True


# --- public API ------------------------------------------------------------------------------

class KernelConstants(NamedTuple):
    """The arrays the compiled kernels take of a Model besides the state.

    Packed parameters (PhysicsParams.packed), anchors (n, 3) m body, the payload's inertia and
    its inverse (3, 3), the ground (GroundParams.packed, or NO_GROUND) and the payload's contact
    points (k, 3) m body.
    """

    prm: np.ndarray
    anchors: np.ndarray
    inertia: np.ndarray
    inertia_inv: np.ndarray
    ground: np.ndarray
    rim: np.ndarray


class Model:
    """The equations of one system (parameters fixed): rhs, fixed-step stepper, diagnostics."""

    def __init__(self, params: PhysicsParams, vehicle: VehicleParams | None = None,
                 ground: GroundParams | None = None, shape: tuple[float, float] = (5.0, 10.0)
                 ) -> None:
        """Hold the equations of ``params``; ``ground`` None: none (the paper's world).

        ``shape`` is the payload's cylinder (radius, length) m, along its body z and centred at
        its CoM, where the ground meets it.
        """
        self.params = params
        self.vehicle = VehicleParams() if vehicle is None else vehicle
        self.ground = ground
        self.shape = (float(shape[0]), float(shape[1]))
        self.multirotor = self.vehicle.multirotor
        self.layout = Layout(params.n, params.t_n, vehicles=self.multirotor)
        self.constants = KernelConstants(
            params.packed(), np.ascontiguousarray(params.anchors),
            np.ascontiguousarray(params.inertia),
            np.ascontiguousarray(np.linalg.inv(params.inertia)),
            NO_GROUND if ground is None else ground.packed(),
            np.zeros((0, 3)) if ground is None else ground.rim(*self.shape))
        self.vehicle_constants = self.vehicle.packed(params.u_hover)
        self._contact = np.zeros(3)                              # rhs's, copied out
        self._tensions = np.zeros((params.n, params.t_n + 1))  # rhs's, copied out
        self._force = np.zeros((params.n, 3))                   # the kernel's scratch, rhs's
        self._zero_u = np.zeros((params.n, 3))

    def check_u(self, u: np.ndarray | None) -> np.ndarray:
        """U (n, 3) N as the kernels take it (contiguous float64); None: zero input."""
        if u is None:
            return self._zero_u
        u = np.ascontiguousarray(u, dtype=np.float64)
        if u.shape != (self.params.n, 3):
            raise PhysicsError(f'u must have shape ({self.params.n}, 3), got {u.shape}')
        if not _all_finite(u):
            raise PhysicsError('u must be finite')
        return u

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray | None = None,
            f_ext: np.ndarray | Callable[[float], np.ndarray] | None = None) -> np.ndarray:
        """Return dx/dt at time t for agent inputs u and an external payload force.

        t in s, u (n, 3) N, f_ext (3,) N or a function of t. Usable as ``solve_ivp(lambda t, x:
        model.rhs(t, x, u), ...)``.
        """
        fe = np.zeros(3) if f_ext is None else np.asarray(
            f_ext(t) if callable(f_ext) else f_ext, dtype=np.float64)
        out = np.zeros_like(x)
        x = np.ascontiguousarray(x, dtype=np.float64)
        if self.multirotor:
            _xdot_mr(x, self.check_u(u), fe, *self.constants, self.vehicle_constants, out,
                     self._tensions, self._force, self._contact)
        else:
            _xdot(x, self.check_u(u), fe, *self.constants, out, self._tensions, self._contact)
        return out

    def vehicle_forces(self, x: np.ndarray) -> np.ndarray | None:
        """Return each multirotor's thrust force T b3 (n, 3) N in state x; None: point masses.

        What the kernel applies to the agent (swarmlift.multirotor): the thrust the state
        holds, along the body z axis it holds, whatever the command.
        """
        if not self.multirotor:
            return None
        st = self.layout.view(x)
        return st.thrust[:, None] * st.R_v[:, :, 2]

    def tensions(self, x: np.ndarray) -> np.ndarray:
        """Segment tensions (n, t_n + 1), N; segment 0 at the anchor, t_n at the agent."""
        self.rhs(0.0, x)
        return self._tensions.copy()

    def contact(self, x: np.ndarray) -> np.ndarray:
        """Return the ground's normal force on the payload, cable elements and agents (3,) N."""
        self.rhs(0.0, x)
        return self._contact.copy()

    def energy(self, x: np.ndarray, u_const: np.ndarray | None = None) -> float:
        """Total mechanical energy, J: kinetic + gravity + springs (- u.r for a constant u)."""
        p = self.params
        st = self.layout.view(x)
        ke = 0.5 * p.m_P * st.v_P @ st.v_P + 0.5 * st.w @ p.inertia @ st.w
        ke += 0.5 * p.m * np.sum(st.v_a ** 2) + 0.5 * p.m_t * np.sum(st.sd ** 2)
        pe = p.g * (p.m_P * st.r_P[2] + p.m * st.r_a[:, 2].sum() + p.m_t * st.s[..., 2].sum())
        nodes = self.node_positions(x)
        lengths = np.linalg.norm(np.diff(nodes, axis=1), axis=2)
        stretch = np.maximum(lengths - p.l_free, 0.0)
        pe += 0.5 * p.k_t * np.sum(stretch ** 2)
        if self.ground is not None:   # the contact springs: 1/2 k depth^2, k per point's kg
            gr = self.ground
            k = gr.frequency ** 2
            rim_z = st.r_P[2] + (self.constants.rim @ st.R.T)[:, 2]
            pe += 0.5 * k * p.m_P * np.sum(np.maximum(gr.height - rim_z, 0) ** 2)
            pe += 0.5 * k * p.m_t * np.sum(np.maximum(gr.height - st.s[..., 2], 0) ** 2)
            pe += 0.5 * k * p.m * np.sum(np.maximum(gr.height - st.r_a[:, 2], 0) ** 2)
        if u_const is not None:
            pe -= np.sum(u_const * st.r_a)
        return float(ke + pe)

    def node_positions(self, x: np.ndarray) -> np.ndarray:
        """(n, t_n + 2, 3): anchor, cable elements 1..t_n, agent, per cable, m, world."""
        st = self.layout.view(x)
        anchors = st.r_P + self.params.anchors @ st.R.T
        return np.concatenate([anchors[:, None], st.s, st.r_a[:, None]], axis=1)

    def hover_state(self, r_P: np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Return the static equilibrium under the hover input, the payload at r_P.

        Under u_k = u_hover z: the payload level and at rest, cables vertical over their anchors,
        each segment at its static tension m_P g / n + j m_t g.
        """
        p = self.params
        x = self.layout.zeros()
        st = self.layout.view(x)
        st.r_P[:] = r_P
        tension = p.m_P * p.g / p.n + np.arange(p.t_n + 1) * p.m_t * p.g
        heights = np.cumsum(p.l_free + tension / p.k_t)  # node j+1 above the anchor
        anchors = st.r_P + p.anchors
        st.s[:] = anchors[:, None, :]
        st.s[..., 2] += heights[None, :p.t_n]
        st.r_a[:] = anchors
        st.r_a[:, 2] += heights[p.t_n]
        if self.multirotor:
            x[self.layout.o_v:] = vehicles_at_hover(p.n, p.u_hover)
        return x

    def landed_state(self, centre: np.ndarray = (0.0, 0.0), clearance: float = 2.0
                     ) -> np.ndarray:
        """Return the payload resting level on the ground at ``centre`` (x, y) m, all at rest.

        Each agent landed ``clearance`` m outside its anchor's radius, on the ground, its
        cable slack on the ground between them: every body sinks its static depth (the
        payload on its rim_points g / (rim_points frequency^2), the others g / frequency^2), an
        exact equilibrium under zero input.
        """
        if self.ground is None:
            raise PhysicsError('a landed state needs a ground (world.ground)')
        p, gr = self.params, self.ground
        sink = p.g / gr.frequency ** 2
        x = self.layout.zeros()
        st = self.layout.view(x)
        st.r_P[:2] = centre[:2]
        st.r_P[2] = gr.height + 0.5 * self.shape[1] - sink / gr.rim_points
        anchors = st.r_P + p.anchors
        radial = np.linalg.norm(p.anchors[:, :2], axis=1)
        out = p.anchors[:, :2] / np.maximum(radial, 1e-9)[:, None]
        st.r_a[:, :2] = anchors[:, :2] + clearance * out
        st.r_a[:, 2] = gr.height - sink
        if np.any(np.linalg.norm(st.r_a - anchors, axis=1) >= p.cable_length):
            raise PhysicsError(f'landed {clearance:g} m outside the anchors, the agents are '
                               f'beyond their {p.cable_length:g} m cables')
        frac = np.arange(1, p.t_n + 1) / (p.t_n + 1)   # the elements on the ground between
        st.s[..., :2] = anchors[:, None, :2] + frac[None, :, None] * (
            st.r_a[:, None, :2] - anchors[:, None, :2])
        st.s[..., 2] = gr.height - sink
        if self.multirotor:
            x[self.layout.o_v:] = vehicles_at_hover(p.n, p.u_hover)
            x[self.layout.o_v + 12 * p.n:] = 0.0   # motors off
        return x

    def hover_input(self) -> np.ndarray:
        """Return the input that holds every agent at hover."""
        u = np.zeros((self.params.n, 3))
        u[:, 2] = self.params.u_hover
        return u


class Stepper:
    """Fixed-step integration of a Model, commands held over each control period.

    ``dt`` default 0.25 ms: the explicit stability limit of the cable's axial mode
    (omega = sqrt(2 k_t / m_t) ~ 2,600 rad/s for Table 1) is 2 / omega ~ 0.77 ms.
    """

    def __init__(self, model: Model, dt: float = 2.5e-4, control_period: float = 0.01) -> None:
        self.model = model
        self.dt = float(dt)
        self.control_period = float(control_period)
        self.substeps = check_rates(self.dt, self.control_period)
        if model.multirotor:
            model.vehicle.check_step(self.dt)
        if model.ground is not None:
            model.ground.check_step(self.dt)
        # the stepper's own: no other call of the model overwrites them
        self._tensions = np.zeros((model.params.n, model.params.t_n + 1))
        self._force = np.zeros((model.params.n, 3))
        self._contact = np.zeros(3)

    def advance(self, x: np.ndarray, u: np.ndarray | None = None,
                f_ext: np.ndarray | None = None, periods: int = 1) -> np.ndarray:
        """Integrate ``x`` in place over ``periods`` control periods with u, f_ext held."""
        if x.shape != (self.model.layout.size,):
            raise PhysicsError(f'state must have shape ({self.model.layout.size},), '
                               f'got {x.shape}')
        fe = np.zeros(3) if f_ext is None else np.ascontiguousarray(f_ext, dtype=np.float64)
        m = self.model
        if m.multirotor:
            _integrate_mr(x, m.check_u(u), fe, *m.constants, m.vehicle_constants, self.dt,
                          self.substeps * periods, self._tensions, self._force,
                          self._contact)
        else:
            _integrate(x, m.check_u(u), fe, *m.constants, self.dt, self.substeps * periods,
                       self._tensions, self._contact)
        if not _all_finite(x):
            raise PhysicsError('state became non-finite: physics dt too large for the '
                               f'cable stiffness? (dt = {self.dt} s)')
        return x

    @property
    def last_tensions(self) -> np.ndarray:
        """Segment tensions at the start of the last physics step, (n, t_n + 1), N (a copy)."""
        return self._tensions.copy()

    @property
    def last_contact(self) -> np.ndarray:
        """The ground's normal force on the payload, the cable elements and the agents (3,) N.

        At the start of the last physics step, a copy; zeros without a ground.
        """
        return self._contact.copy()
