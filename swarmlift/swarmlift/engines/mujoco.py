"""MuJoCo as the physics engine: the same scenario, integrated by a simulator nobody here wrote.

The model is written as MJCF from the scenario (``mjcf``):

- the payload: a body with the paper's mass and inertia tensor, a cylinder of the payload's
  shape, free in translation (three slide joints, damped by ``c_payload``: the paper's linear
  drag, integrated implicitly) and rotation (a ball joint, undamped as in Eq. 36);
- each cable: a spatial tendon from its anchor to its agent, ``limited`` to [0, L]: slack and
  without mass when shorter than L, a stiff constraint at L, its tension the limit force
  (``tendonlimitfrc``). The lumped engine's cable stretches by T / k_t a segment and carries
  its t_n elements' mass; this one does not stretch, and its agent carries the cable's mass
  (so the hover input is the same); docs/engines.md measures what that changes. With
  ``physics.mujoco_cable: chain`` the cable is the lumped one instead: t_n point masses joined
  by tendon springs dead below l_free, with their dampers (which MuJoCo keeps on when slack);
- each agent, a point mass on three damped slides pushed by u_k (``vehicle.model:
  point_mass``), or a rigid multirotor (``multirotor``): the slides plus a ball joint, the
  vehicle's inertia, four rotors in an X at the arm whose thrusts are bounded actuators with
  the motor's first-order lag, a yaw torque of YAW_TORQUE_SHARE x arm per newton of thrust, and
  swarmlift.multirotor's attitude and rate loop mixed to the rotors every physics step;
- the ground (a plane) and the obstacle points (small spheres) as geoms with contact: the
  payload meets both, an agent only the ground.

The engine keeps the lumped layout's flat state up to date after every control period (a
tendon's elements on the straight line anchor to agent: it has no shape), so everything
downstream of the World reads the same arrays. MuJoCo is deterministic and steps on one thread
(no thread pool is made), so the lock-step and the in-process runs agree bit for bit.
"""

from __future__ import annotations

import ctypes.util
import math
import os

import numba
import numpy as np

from swarmlift.multirotor import YAW_TORQUE_SHARE, flight_controller
from swarmlift.physics import O_R, O_RA, O_RP, O_VP, O_W, Model, _offsets
from swarmlift.physics_params import PhysicsError, check_rates

AGENT_RADIUS = 0.05       # m: an agent's contact sphere (point mass) or half-height (vehicle)
OBSTACLE_RADIUS = 0.1     # m: an obstacle point's contact sphere
ELEMENT_RADIUS = 0.01     # m: a chain's cable element's contact sphere
SPIN = (1.0, -1.0, 1.0, -1.0)   # rotor k's spin: the sign of its drag torque about body z
# contact bits: the ground meets payload and agents, an obstacle only the payload
GROUND, PAYLOAD, AGENT, OBSTACLE = 1, 2, 4, 8


def _import_mujoco():
    # MuJoCo picks its renderer's GL back end once, at import: a renderer made later in this
    # process (swarmlift_plots.render_mujoco) needs EGL chosen by then, where there is one
    if 'MUJOCO_GL' not in os.environ and ctypes.util.find_library('EGL'):
        os.environ['MUJOCO_GL'] = 'egl'
    try:
        import mujoco
    except ImportError:
        raise PhysicsError('physics.engine: mujoco needs the mujoco package, which '
                           'scripts/setup installs (requirements.lock)') from None
    except (RuntimeError, OSError) as exc:   # its renderer's set-up runs at import: MUJOCO_GL
        raise PhysicsError(f'physics.engine: mujoco cannot be imported here ({exc}); the '
                           'physics needs no renderer: unset MUJOCO_GL') from None
    return mujoco


def _f(v) -> str:
    return ' '.join(f'{float(a):.17g}' for a in np.ravel(v))


def rotors(arm: float) -> np.ndarray:
    """Return the rotors' positions (4, 3) m in the body frame: an X, rotor 0 at +x +y."""
    ang = np.radians([45.0, 135.0, 225.0, 315.0])
    return np.stack([arm * np.cos(ang), arm * np.sin(ang), np.zeros(4)], axis=1)


def mixer(arm: float) -> np.ndarray:
    """Return the matrix (4, 4) of [T, M_x, M_y, M_z] to the four rotor thrusts."""
    p = rotors(arm)
    wrench = np.array([np.ones(4), p[:, 1], -p[:, 0],
                       np.array(SPIN) * YAW_TORQUE_SHARE * arm])
    return np.linalg.inv(wrench)


def mjcf(sc, visual: bool = True) -> str:
    """Return the MJCF of scenario ``sc``: payload, cables, agents, ground and obstacles."""
    p, v = sc.physics, sc.vehicle
    rgba = (lambda c: f' rgba="{c}"') if visual else (lambda c: '')
    mu = 0.6 if sc.ground is None else sc.ground.friction
    half = 0.5 * sc.payload_length
    ends = np.array([sc.mission.start_centre, sc.mission.goal, *(w[0] for w in
                                                                 sc.mission.waypoints)])
    centre = 0.5 * (ends.min(axis=0) + ends.max(axis=0))
    extent = float(np.ptp(ends, axis=0).max()) + 4 * (sc.payload_radius + p.cable_length)
    out = ['<mujoco model="swarmlift">',
           f'  <option timestep="{sc.physics_dt:.17g}" gravity="0 0 {-p.g:.17g}" '
           'integrator="implicitfast"/>',
           # the world's size (for the shadows' reach), not the bodies' at their qpos0
           f'  <statistic extent="{extent:.6g}" center="{_f(centre)}"/>',
           '  <visual><global offwidth="1280" offheight="960"/>'
           '<headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55"/>'
           '<map znear="0.05" zfar="600"/></visual>',
           '  <asset><texture name="grid" type="2d" builtin="checker" width="512" height="512" '
           'rgb1="0.82 0.84 0.86" rgb2="0.72 0.75 0.78"/><material name="grid" '
           'texture="grid" texrepeat="80 80"/><texture name="sky" type="skybox" '
           'builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.95 0.97 1" width="256" '
           'height="256"/></asset>',
           f'  <default><geom friction="{mu:.17g} 0.005 0.0001"/></default>',
           '  <worldbody>',
           '    <light pos="0 0 60" dir="0.3 0.2 -1" directional="true" diffuse="0.7 0.7 0.7" '
           'castshadow="true"/>']
    if sc.ground is not None:
        out.append(f'    <geom name="ground" type="plane" size="200 200 1" '
                   f'pos="0 0 {sc.ground.height:.17g}" contype="{GROUND}" '
                   f'conaffinity="{PAYLOAD | AGENT}" material="grid"/>')
    elif visual:   # no ground in the world: a floor to see the height by, that nothing meets
        low = min(sc.mission.start_centre[2], sc.mission.goal[2]) - sc.payload_length
        out.append(f'    <geom type="plane" size="200 200 1" pos="0 0 {low:.6g}" contype="0" '
                   'conaffinity="0" group="1" material="grid"/>')
    for i, o in enumerate(sc.obstacles):
        out.append(f'    <geom name="obstacle{i}" type="sphere" size="{OBSTACLE_RADIUS}" '
                   f'pos="{_f(o)}" contype="{OBSTACLE}" conaffinity="{PAYLOAD}"'
                   f'{rgba("0.85 0.2 0.2 1")}/>')
        if visual:   # its repulsion's reach, as the lumped scene draws it
            out.append(f'    <geom type="sphere" size="{sc.control.L_o:.6g}" pos="{_f(o)}" '
                       'contype="0" conaffinity="0" group="1" rgba="0.85 0.2 0.2 0.15"/>')
    i6 = [p.inertia[0, 0], p.inertia[1, 1], p.inertia[2, 2], p.inertia[0, 1], p.inertia[0, 2],
          p.inertia[1, 2]]
    out += ['    <body name="payload">',
            *(f'      <joint name="payload_{a}" type="slide" axis="{ax}" '
              f'damping="{p.c_payload:.17g}"/>' for a, ax in
              (('x', '1 0 0'), ('y', '0 1 0'), ('z', '0 0 1'))),
            '      <joint name="payload_rot" type="ball"/>',
            f'      <inertial pos="0 0 0" mass="{p.m_P:.17g}" fullinertia="'
            f'{_f(i6)}"/>',
            f'      <geom name="payload" type="cylinder" size="{sc.payload_radius:.17g} '
            f'{half:.17g}" contype="{PAYLOAD}" conaffinity="{GROUND | OBSTACLE}" '
            f'mass="0"{rgba("0.35 0.55 0.85 0.45")}/>',
            *(f'      <site name="anchor{k}" pos="{_f(a)}" size="0.08"/>'
              for k, a in enumerate(p.anchors)),
            '    </body>']
    arm = v.arm_length
    chain = sc.mujoco_cable == 'chain'
    m_agent = p.m if chain else p.m + p.t_n * p.m_t   # a tendon's agent carries its mass
    for k in range(p.n if chain else 0):
        for j in range(p.t_n):
            out += [f'    <body name="element{k}_{j}">',
                    *(f'      <joint name="element{k}_{j}_{a}" type="slide" axis="{ax}"/>'
                      for a, ax in (('x', '1 0 0'), ('y', '0 1 0'), ('z', '0 0 1'))),
                    f'      <inertial pos="0 0 0" mass="{p.m_t:.17g}" '
                    'diaginertia="1e-9 1e-9 1e-9"/>',
                    f'      <geom type="sphere" size="{ELEMENT_RADIUS}" contype="{AGENT}" '
                    f'conaffinity="{GROUND}" mass="0"{rgba("0.1 0.1 0.1 1")}/>',
                    f'      <site name="element{k}_{j}"/>', '    </body>']
    for k in range(p.n):
        out.append(f'    <body name="agent{k}">')
        out += [f'      <joint name="agent{k}_{a}" type="slide" axis="{ax}" '
                f'damping="{p.c_agent:.17g}"/>' for a, ax in
                (('x', '1 0 0'), ('y', '0 1 0'), ('z', '0 0 1'))]
        if v.multirotor:
            out += [f'      <joint name="agent{k}_rot" type="ball"/>',
                    f'      <inertial pos="0 0 0" mass="{m_agent:.17g}" '
                    f'diaginertia="{_f(v.inertia)}"/>',
                    f'      <geom type="box" size="{arm / math.sqrt(2):.6g} '
                    f'{arm / math.sqrt(2):.6g} {AGENT_RADIUS}" contype="{AGENT}" '
                    f'conaffinity="{GROUND}" mass="0"{rgba("0.2 0.2 0.2 1")}/>']
            out += [f'      <site name="rotor{k}_{i}" pos="{_f(r)}" size="0.06"/>'
                    for i, r in enumerate(rotors(arm))]
            if visual:   # drawn larger than life: a 0.5 m vehicle is a speck at 40 m
                out += [f'      <geom type="cylinder" size="{2 * arm:.6g} 0.03" '
                        f'pos="{_f(3 * r)}" contype="0" conaffinity="0" mass="0" '
                        f'group="1" rgba="0.2 0.2 0.2 0.8"/>' for r in rotors(arm)]
        else:
            out += [f'      <inertial pos="0 0 0" mass="{m_agent:.17g}" '
                    'diaginertia="1e-4 1e-4 1e-4"/>',
                    f'      <geom type="sphere" size="{AGENT_RADIUS}" contype="{AGENT}" '
                    f'conaffinity="{GROUND}" mass="0"{rgba("0.9 0.6 0.1 1")}/>']
            if visual:
                out.append('      <geom type="sphere" size="0.4" contype="0" conaffinity="0" '
                           'mass="0" group="1" rgba="0.95 0.55 0.1 1"/>')
        out += [f'      <site name="agent{k}"/>', '    </body>']
    out += ['  </worldbody>', '  <tendon>']
    if chain:   # each segment a spring-damper whose spring is dead below l_free
        ends = lambda k: [f'anchor{k}', *(f'element{k}_{j}' for j in range(p.t_n)),  # noqa
                          f'agent{k}']
        out += [f'    <spatial name="cable{k}_{j}" stiffness="{p.k_t:.17g}" '
                f'damping="{p.b_t:.17g}" springlength="0 {p.l_free:.17g}" width="0.03"'
                f'{rgba("0.1 0.1 0.1 1")}><site site="{ends(k)[j]}"/>'
                f'<site site="{ends(k)[j + 1]}"/></spatial>'
                for k in range(p.n) for j in range(p.t_n + 1)]
        out.append('  </tendon>')
    else:
        width = 0.08 if visual else 0.03
        out += [f'    <spatial name="cable{k}" limited="true" '
                f'range="0 {p.cable_length:.17g}" width="{width}"{rgba("0.1 0.1 0.1 1")}>'
                f'<site site="anchor{k}"/><site site="agent{k}"/></spatial>'
                for k in range(p.n)]
        out += ['  </tendon>', '  <sensor>']
        out += [f'    <tendonlimitfrc name="tension{k}" tendon="cable{k}"/>'
                for k in range(p.n)]
        out.append('  </sensor>')
    if v.multirotor:
        t_rotor = v.thrust_to_weight * p.u_hover / 4.0
        kappa = YAW_TORQUE_SHARE * arm
        out.append('  <actuator>')
        out += [f'    <general name="rotor{k}_{i}" site="rotor{k}_{i}" gear="0 0 1 0 0 '
                f'{SPIN[i] * kappa:.17g}" dyntype="filter" '
                f'dynprm="{v.motor_time_constant:.17g}" gainprm="1" ctrllimited="true" '
                f'ctrlrange="0 {t_rotor:.17g}"/>' for k in range(p.n) for i in range(4)]
        out.append('  </actuator>')
    out.append('</mujoco>')
    return '\n'.join(out)


@numba.njit(cache=True, inline='always')
def _quat_rows(q, i, x, o):  # pragma: no cover - compiled
    """Write the rotation matrix (row-major) of the quaternion q[i:i + 4] (w first) at x[o:]."""
    w, a, b, c = q[i], q[i + 1], q[i + 2], q[i + 3]
    s = 1.0 / math.sqrt(w * w + a * a + b * b + c * c)
    w, a, b, c = w * s, a * s, b * s, c * s
    x[o], x[o + 1], x[o + 2] = 1 - 2 * (b * b + c * c), 2 * (a * b - c * w), 2 * (a * c + b * w)
    x[o + 3], x[o + 4], x[o + 5] = 2 * (a * b + c * w), 1 - 2 * (a * a + c * c), \
        2 * (b * c - a * w)
    x[o + 6], x[o + 7], x[o + 8] = 2 * (a * c - b * w), 2 * (b * c + a * w), \
        1 - 2 * (a * a + b * b)


@numba.njit(cache=True)
def _mirror(qpos, qvel, act, idx, anchors, n, tn, o_v, chain, x):  # pragma: no cover
    """Write MuJoCo's qpos, qvel (and rotor act) into the flat state x of the lumped layout.

    ``idx``: the addresses of payload position (3), quaternion (4), velocity (3), body rate
    (3), then per agent position (3 n), velocity (3 n), vehicle quaternion (4 n) and body
    rate (3 n), then the cable elements' positions and velocities (3 n t_n each); ``o_v`` the
    vehicles' offset in x (-1: point masses). Without a ``chain`` the cable elements go on the
    chord anchor to agent, with velocities to match.
    """
    o_va, o_s, o_sd, _ = _offsets(n, tn)
    for i in range(3):
        x[O_RP + i] = qpos[idx[i]]
        x[O_VP + i] = qvel[idx[7 + i]]
        x[O_W + i] = qvel[idx[10 + i]]
    _quat_rows(qpos, idx[3], x, O_R)   # a ball joint's quaternion: consecutive addresses
    R = x[O_R:O_R + 9].reshape(3, 3)
    w0, w1, w2 = x[O_W], x[O_W + 1], x[O_W + 2]
    wx = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2   # the body rate in the world frame
    wy = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    wz = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    for k in range(n):
        for i in range(3):
            x[O_RA + 3 * k + i] = qpos[idx[13 + 3 * k + i]]
            x[o_va + 3 * k + i] = qvel[idx[13 + 3 * n + 3 * k + i]]
        ax = R[0, 0] * anchors[k, 0] + R[0, 1] * anchors[k, 1] + R[0, 2] * anchors[k, 2]
        ay = R[1, 0] * anchors[k, 0] + R[1, 1] * anchors[k, 1] + R[1, 2] * anchors[k, 2]
        az = R[2, 0] * anchors[k, 0] + R[2, 1] * anchors[k, 1] + R[2, 2] * anchors[k, 2]
        p = (x[O_RP] + ax, x[O_RP + 1] + ay, x[O_RP + 2] + az)
        v = (x[O_VP] + wy * az - wz * ay, x[O_VP + 1] + wz * ax - wx * az,
             x[O_VP + 2] + wx * ay - wy * ax)
        for j in range(tn):
            f = (j + 1.0) / (tn + 1.0)
            for i in range(3):
                e = 3 * (k * tn + j) + i
                if chain:
                    x[o_s + e] = qpos[idx[13 + 13 * n + e]]
                    x[o_sd + e] = qvel[idx[13 + 13 * n + 3 * n * tn + e]]
                else:
                    x[o_s + e] = p[i] + f * (x[O_RA + 3 * k + i] - p[i])
                    x[o_sd + e] = v[i] + f * (x[o_va + 3 * k + i] - v[i])
        if o_v >= 0:
            _quat_rows(qpos, idx[13 + 6 * n + 4 * k], x, o_v + 9 * k)
            for i in range(3):
                x[o_v + 9 * n + 3 * k + i] = qvel[idx[13 + 10 * n + 3 * k + i]]
            x[o_v + 12 * n + k] = act[4 * k] + act[4 * k + 1] + act[4 * k + 2] + \
                act[4 * k + 3]


@numba.njit(cache=True)
def _rotor_commands(xmat, qvel, bodies, rates, u, vprm, mix, ctrl):  # pragma: no cover
    """Write the rotor thrusts (4 n) the flight controller asks for into ``ctrl``.

    Each vehicle's attitude is its body's xmat (row-major), its body rate qvel[rates[k]]; its
    thrust and torques (swarmlift.multirotor) are mixed to the rotors by ``mix`` (4, 4).
    """
    for k in range(bodies.shape[0]):
        b = bodies[k]
        q = rates[k]
        c = flight_controller(xmat[b, 0], xmat[b, 1], xmat[b, 2], xmat[b, 3], xmat[b, 4],
                              xmat[b, 5], xmat[b, 6], xmat[b, 7], xmat[b, 8], qvel[q[0]],
                              qvel[q[1]], qvel[q[2]], u[k, 0], u[k, 1], u[k, 2], vprm)
        for i in range(4):
            ctrl[4 * k + i] = mix[i, 0] * c[0] + mix[i, 1] * c[1] + mix[i, 2] * c[2] + \
                mix[i, 3] * c[3]


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (4,), w first, of a rotation matrix (3, 3)."""
    mujoco = _import_mujoco()
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


class Engine:
    """The scenario on MuJoCo, stepped one control period at a time."""

    name = 'mujoco'

    def __init__(self, sc) -> None:
        self.mj = _import_mujoco()
        self.sc = sc
        p = sc.physics
        self.n, self.t_n = p.n, p.t_n
        # the lumped model lends its layout, start states and the drawing of a state
        self._lumped = Model(p, sc.vehicle, sc.ground, (sc.payload_radius, sc.payload_length))
        self.layout = self._lumped.layout
        self.multirotor = self._lumped.multirotor
        self.substeps = check_rates(sc.physics_dt, sc.control_period)
        if self.multirotor:
            sc.vehicle.check_step(sc.physics_dt)
        self.xml = mjcf(sc, visual=False)
        self.model = self.mj.MjModel.from_xml_string(self.xml)
        self.data = self.mj.MjData(self.model)
        m = self.model
        jnt = lambda name: m.joint(name)   # noqa: E731
        self._pos = [int(jnt('payload_x').qposadr[0]) + i for i in range(3)]
        self._quat = [int(jnt('payload_rot').qposadr[0]) + i for i in range(4)]
        self._vel = [int(jnt('payload_x').dofadr[0]) + i for i in range(3)]
        self._rate = [int(jnt('payload_rot').dofadr[0]) + i for i in range(3)]
        self._a_pos = np.array([[int(jnt(f'agent{k}_x').qposadr[0]) + i for i in range(3)]
                                for k in range(p.n)])
        self._a_vel = np.array([[int(jnt(f'agent{k}_x').dofadr[0]) + i for i in range(3)]
                                for k in range(p.n)])
        self._payload = m.body('payload').id
        self._agents = np.array([m.body(f'agent{k}').id for k in range(p.n)])
        if self.multirotor:
            self._v_quat = np.array([[int(jnt(f'agent{k}_rot').qposadr[0]) + i
                                      for i in range(4)] for k in range(p.n)])
            self._v_rate = np.array([[int(jnt(f'agent{k}_rot').dofadr[0]) + i
                                      for i in range(3)] for k in range(p.n)])
            self._vprm = sc.vehicle.packed(p.u_hover)
            self._mix = mixer(sc.vehicle.arm_length)
        self.chain = sc.mujoco_cable == 'chain'
        e = [f'element{k}_{j}_x' for k in range(p.n) for j in range(p.t_n)] if self.chain \
            else []
        self._e_pos = np.array([[int(jnt(name).qposadr[0]) + i for i in range(3)]
                                for name in e], dtype=int).reshape(-1)
        self._e_vel = np.array([[int(jnt(name).dofadr[0]) + i for i in range(3)]
                                for name in e], dtype=int).reshape(-1)
        # qpos and qvel addresses, in the order _mirror reads them
        v_q = self._v_quat if self.multirotor else np.zeros((p.n, 4), dtype=int)
        v_w = self._v_rate if self.multirotor else np.zeros((p.n, 3), dtype=int)
        self._index = np.concatenate([self._pos, self._quat, self._vel, self._rate,
                                      self._a_pos.ravel(), self._a_vel.ravel(), v_q.ravel(),
                                      v_w.ravel(), self._e_pos, self._e_vel]).astype(np.int64)
        self._no_act = np.zeros(4 * p.n)
        self._tensions = np.zeros((p.n, p.t_n + 1))
        self._bad = int(self.mj.mjtWarning.mjWARN_BADQACC)

    # --- the flat state and MuJoCo's ---------------------------------------------------

    def _load(self, d, x: np.ndarray) -> None:
        """Write the flat state x into MuJoCo's data d (a tendon's elements are not read)."""
        st = self.layout.view(x)
        d.qpos[self._pos] = st.r_P
        d.qpos[self._quat] = matrix_to_quat(st.R)
        d.qvel[self._vel] = st.v_P
        d.qvel[self._rate] = st.w
        d.qpos[self._a_pos] = st.r_a
        d.qvel[self._a_vel] = st.v_a
        if self.multirotor:
            for k in range(self.n):
                d.qpos[self._v_quat[k]] = matrix_to_quat(st.R_v[k])
            d.qvel[self._v_rate] = st.w_v
            d.act[:] = np.repeat(st.thrust / 4.0, 4)
            d.ctrl[:] = d.act
        if self.chain:
            d.qpos[self._e_pos] = st.s.ravel()
            d.qvel[self._e_vel] = st.sd.ravel()

    def _store(self, d, x: np.ndarray) -> None:
        """Write MuJoCo's data d into the flat state x, the cable elements on the chords."""
        act = d.act if self.multirotor else self._no_act
        _mirror(d.qpos, d.qvel, act, self._index, self.sc.physics.anchors, self.n, self.t_n,
                self.layout.o_v if self.multirotor else -1, self.chain, x)

    def _read_tensions(self, d, out: np.ndarray) -> None:
        """Write the cables' tensions of d's last forward pass into out (n, t_n + 1) N."""
        if not self.chain:   # a tendon's one tension: its limit's force
            out[:] = d.sensordata[:self.n, None]
            return
        p = self.sc.physics   # what a segment pulls with, as the lumped engine reports it
        stretch = d.ten_length.reshape(out.shape) - p.l_free
        out[:] = np.where(stretch > 0, p.k_t * stretch +
                          p.b_t * d.ten_velocity.reshape(out.shape), 0.0)

    def initial_state(self) -> np.ndarray:
        """Return the state at the mission's start, landed for a lift-off, else hovering.

        The lumped engine's start, each body moved to where MuJoCo's holds it: a cable at its
        length L (the lumped cable is longer by its static stretch), a landed body resting on
        its contact geom. A cable at exactly L reads no tension until its first step (a limit
        acts once it is reached).
        """
        ms, p = self.sc.mission, self.sc.physics
        x = self._lumped.landed_state(ms.start_centre) if ms.lift_off \
            else self._lumped.hover_state(ms.start_centre)
        st = self.layout.view(x)
        anchors = st.r_P + p.anchors @ st.R.T
        chord = st.r_a - anchors
        length = np.linalg.norm(chord, axis=1)
        over = length > p.cable_length
        if not self.chain:   # the chain is the lumped cable: its hover is MuJoCo's too
            st.r_a[over] = anchors[over] + chord[over] * (p.cable_length /
                                                          length[over])[:, None]
        if ms.lift_off:
            h = self.sc.ground.height
            st.r_P[2] = h + 0.5 * self.sc.payload_length
            st.r_a[:, 2] = h + AGENT_RADIUS
            st.s[..., 2] = h + ELEMENT_RADIUS
        d = self.data
        self.mj.mj_resetData(self.model, d)
        self._load(d, x)
        self.mj.mj_forward(self.model, d)
        self._read_tensions(d, self._tensions)
        self._store(d, x)
        return x

    # --- stepping ------------------------------------------------------------------------

    def advance(self, x: np.ndarray, u: np.ndarray, f_ext: np.ndarray) -> None:
        """Step one control period with u (n, 3) N and f_ext (3,) N held; mirror it into x.

        Point masses take u as a force at their centre for the whole period (one call of
        mj_step for all its steps); a multirotor's flight controller runs every step.
        """
        u = self._lumped.check_u(u)
        mj, m, d = self.mj, self.model, self.data
        d.xfrc_applied[self._payload, :3] = f_ext
        if not self.multirotor:
            d.xfrc_applied[self._agents, :3] = u
            mj.mj_step(m, d, self.substeps)
        else:
            for _ in range(self.substeps):
                mj.mj_step1(m, d)   # positions and velocities: the attitude the loop reads
                _rotor_commands(d.xmat, d.qvel, self._agents, self._v_rate, u, self._vprm,
                                self._mix, d.ctrl)
                mj.mj_step2(m, d)
        if d.warning[self._bad].number > 0 or not np.all(np.isfinite(d.qpos)):
            raise PhysicsError('MuJoCo: the state became non-finite (bad accelerations at '
                               f't = {d.time:g} s): physics dt too large? '
                               f'(dt = {self.sc.physics_dt} s)')
        self._read_tensions(d, self._tensions)
        self._store(d, x)

    @property
    def last_tensions(self) -> np.ndarray:
        """Each cable's tension at the start of the last physics step, (n, t_n + 1) N.

        A tendon has one tension along its length: every segment's column holds it.
        """
        return self._tensions.copy()

    def tensions(self, x: np.ndarray) -> np.ndarray:
        """Return each cable's tension in state x (n, t_n + 1) N (from a scratch copy)."""
        d = self.mj.MjData(self.model)
        self._load(d, x)
        self.mj.mj_forward(self.model, d)
        out = np.zeros((self.n, self.t_n + 1))
        self._read_tensions(d, out)
        return out

    def node_positions(self, x: np.ndarray) -> np.ndarray:
        """Return anchor, cable points and agent of every cable (n, t_n + 2, 3) m."""
        return self._lumped.node_positions(x)

    def vehicle_forces(self, x: np.ndarray) -> np.ndarray | None:
        """Return each multirotor's thrust force (n, 3) N; None for point masses."""
        return self._lumped.vehicle_forces(x)

    def hover_input(self) -> np.ndarray:
        """Return the input that holds every agent at hover (n, 3) N."""
        return self._lumped.hover_input()
