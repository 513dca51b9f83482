"""The multirotor vehicle: thrust along body z, a first-order motor, an onboard attitude loop.

What a flight controller does with the law's force u_k (world frame, N): it becomes a desired
thrust magnitude min(|u_k|, T_max) along the desired body z axis b3d = u_k / |u_k| (saturation
keeps the commanded direction), with the yaw held at zero (b1 towards world x). The attitude
is tracked by a geometric controller on SO(3) (Lee, Leok, McClamroch, "Geometric tracking
control of a quadrotor UAV on SE(3)", CDC 2010): the attitude error
e_R = vee(Rd^T R - R^T Rd) / 2 sets desired body rates w_d = -k_R e_R, bounded in norm by the
vehicle's largest body rate, and a rate loop w' = k_w (w_d - w) (k_w = 4 k_R: critically damped)
sets the torque J w' + w x J w, bounded per axis by what one rotor at full thrust gives at the
arm (yaw: a tenth of it, the rotors' drag). The motors follow the thrust command
T_d (b3d . b3) clipped to [0, T_max] with a first-order lag. The vehicle's force on the
agent's point mass is T b3; everything else (drag, the cable) is the point mass's own.

Per agent k the state holds R_k (body to world, row-major), w_k (body rate, rad/s, body) and
T_k (N). The law and the agent node do not change: they still send u_k.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# indices into VehicleParams.packed
T_MAX, INV_TAU_M, K_R, K_W, W_MAX, TORQUE_MAX, J0, J1, J2 = range(9)
YAW_TORQUE_SHARE = 0.1   # the rotors' drag torque against their thrust's lever


@numba.njit(cache=True, inline='always')
def _clip(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@numba.njit(cache=True, inline='always')
def flight_controller(r00, r01, r02, r10, r11, r12, r20, r21, r22, w0, w1, w2, ux, uy, uz, vprm):
    """Return the flight controller's thrust command (N) and bounded body torques (N m).

    From the vehicle's attitude (row-major), body rate and the law's force u_k: the collective
    thrust T_d (b3d . b3) clipped to [0, T_max] and the rate loop's torque, per axis bounded.
    """
    t_max = vprm[T_MAX]
    k_r = vprm[K_R]
    k_w = vprm[K_W]
    w_max = vprm[W_MAX]
    tq = vprm[TORQUE_MAX]
    j0, j1, j2 = vprm[J0], vprm[J1], vprm[J2]
    un = math.sqrt(ux * ux + uy * uy + uz * uz)
    if un > 1e-9:
        d0, d1, d2 = ux / un, uy / un, uz / un
        t_des = min(un, t_max)
    else:   # no command: no thrust, the attitude held
        d0, d1, d2 = r02, r12, r22
        t_des = 0.0
    # b2d = b3d x (1, 0, 0) / |.|, b1d = b2d x b3d: yaw held at zero
    s = math.sqrt(d1 * d1 + d2 * d2)
    if s > 1e-9:
        c0, c1, c2 = 0.0, d2 / s, -d1 / s
    else:   # thrust along world x: any b2d normal to it
        c0, c1, c2 = 0.0, 1.0, 0.0
    a0 = c1 * d2 - c2 * d1
    a1 = c2 * d0 - c0 * d2
    a2 = c0 * d1 - c1 * d0
    # A = Rd^T R, Rd's columns (a, c, d); e_R = vee(A - A^T) / 2
    A01 = a0 * r01 + a1 * r11 + a2 * r21
    A02 = a0 * r02 + a1 * r12 + a2 * r22
    A10 = c0 * r00 + c1 * r10 + c2 * r20
    A12 = c0 * r02 + c1 * r12 + c2 * r22
    A20 = d0 * r00 + d1 * r10 + d2 * r20
    A21 = d0 * r01 + d1 * r11 + d2 * r21
    e0 = 0.5 * (A21 - A12)
    e1 = 0.5 * (A02 - A20)
    e2 = 0.5 * (A10 - A01)
    wd0, wd1, wd2 = -k_r * e0, -k_r * e1, -k_r * e2
    wn = math.sqrt(wd0 * wd0 + wd1 * wd1 + wd2 * wd2)
    if wn > w_max:
        wd0, wd1, wd2 = wd0 * w_max / wn, wd1 * w_max / wn, wd2 * w_max / wn
    # torque of the rate loop, bounded
    g0 = w1 * j2 * w2 - w2 * j1 * w1   # w x J w
    g1 = w2 * j0 * w0 - w0 * j2 * w2
    g2 = w0 * j1 * w1 - w1 * j0 * w0
    m0 = _clip(j0 * k_w * (wd0 - w0) + g0, -tq, tq)
    m1 = _clip(j1 * k_w * (wd1 - w1) + g1, -tq, tq)
    m2 = _clip(j2 * k_w * (wd2 - w2) + g2, -YAW_TORQUE_SHARE * tq, YAW_TORQUE_SHARE * tq)
    t_cmd = _clip(t_des * (d0 * r02 + d1 * r12 + d2 * r22), 0.0, t_max)
    return t_cmd, m0, m1, m2


@numba.njit(cache=True)
def vehicle_rates(x, u, vprm, n, o_v, out, force):  # pragma: no cover - compiled
    """Write every vehicle's dR/dt, dw/dt and dT/dt into ``out``, its thrust force (n, 3) N.

    ``o_v`` is the offset of the vehicles' part of the flat state: R (9 n), w (3 n), T (n).
    """
    o_w = o_v + 9 * n
    o_t = o_w + 3 * n
    j0, j1, j2 = vprm[J0], vprm[J1], vprm[J2]
    for k in range(n):
        o = o_v + 9 * k
        r00, r01, r02 = x[o], x[o + 1], x[o + 2]
        r10, r11, r12 = x[o + 3], x[o + 4], x[o + 5]
        r20, r21, r22 = x[o + 6], x[o + 7], x[o + 8]
        ow = o_w + 3 * k
        w0, w1, w2 = x[ow], x[ow + 1], x[ow + 2]
        thrust = x[o_t + k]
        t_cmd, m0, m1, m2 = flight_controller(r00, r01, r02, r10, r11, r12, r20, r21, r22,
                                              w0, w1, w2, u[k, 0], u[k, 1], u[k, 2], vprm)
        # Euler's equation
        g0 = w1 * j2 * w2 - w2 * j1 * w1   # w x J w
        g1 = w2 * j0 * w0 - w0 * j2 * w2
        g2 = w0 * j1 * w1 - w1 * j0 * w0
        out[ow] = (m0 - g0) / j0
        out[ow + 1] = (m1 - g1) / j1
        out[ow + 2] = (m2 - g2) / j2
        # dR/dt = R [w]x
        for i in range(3):
            ri0, ri1, ri2 = x[o + 3 * i], x[o + 1 + 3 * i], x[o + 2 + 3 * i]
            out[o + 3 * i] = ri1 * w2 - ri2 * w1
            out[o + 1 + 3 * i] = ri2 * w0 - ri0 * w2
            out[o + 2 + 3 * i] = ri0 * w1 - ri1 * w0
        out[o_t + k] = (t_cmd - thrust) * vprm[INV_TAU_M]
        force[k, 0] = thrust * r02
        force[k, 1] = thrust * r12
        force[k, 2] = thrust * r22


def hover(n: int, u_hover: float) -> np.ndarray:
    """Return the vehicles' part of the flat state at hover: level, at rest, thrust u_hover."""
    tail = np.zeros(13 * n)
    tail[:9 * n] = np.tile(np.eye(3).ravel(), n)
    tail[12 * n:] = u_hover
    return tail
