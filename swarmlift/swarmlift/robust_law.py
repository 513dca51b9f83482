"""A decentralized law built against what the envelope measured: ``law: robust``.

Still local-only: each agent is told the mission (as in the paper), the anchors of the
formation (its own and the others') and what the payload is (radius and length), and it senses
only its own estimate, its neighbours and the obstacle points within its radii. It never reads
the payload's state. Its parts, each against a failure the paper's law showed (docs/laws.md
has the measurements):

- **Slots** (the case 3 offset, the tilt left): agent k flies to its own place in the formation,
  s_k = p(t) + R_d c_k + L e_z, with p(t) the paper's centre (Eq. 65), R_d the smallest rotation
  taking e_z to the commanded normal n' (Eq. 42) and c_k its anchor in the body frame. With
  every live agent on its slot the payload hangs at p with its normal n', whoever is lost: the
  paper's attraction of every agent to the one point p leaves the split of the ring to the
  cables, and an agent lost shifts it (0.96 m).
- **A softer height loop** (latency and lag): the paper's derivative gain, 16 N s/m on a 1.3 kg
  vehicle, crosses over near 12 rad/s, which a 0.1 s delay makes unstable; 4 N s/m holds 0.3 s.
- **Its own estimate, low-passed** (late links, a noisy estimate): the PID acts on its position
  and velocity through a first-order filter of ``state_filter`` (0.1 s). An agent bounces on
  its taut cable faster than the swarm moves; damping that bounce through a late link (50 ms
  and more) drove it instead, and a noisy estimate excited it: the cables went slack in 60-85 %
  of the ticks. The filter leaves the bounce to the cable's own damping.
- **Damping and a small integral in x-y** (the swing, what is left of an offset): the paper has
  none in x-y; the integral is slow so that the formation still yields to an obstacle.
- **Its neighbours' slots** (the drifting bias): each agent's integrals also take the mean
  offset of the neighbours it sees from their slots, relative to its own (``formation_gain``
  times it);
  told every agent's anchor (``LawSetup.formation``), it needs no more than it senses. With the
  neighbours' positions measured by a relative sensor of its own (``estimate.neighbours:
  measured``) those offsets carry no bias, and the formation's shape, so the payload's tilt,
  follows them rather than each agent's drifting estimate; a neighbour off by more than
  ``formation_gate`` (a lost agent hanging from its anchor) is not followed. Agent k's integrand
  is e_k + g (e_k - mean of its neighbours' e_j): a bias b_k leaves b_k / (1 + g) of the shape,
  and the shape integrates at (1 + g) ki. So g is large (8) and ki_z small (0.22): the shape
  at 2 N/(m s), as a slow vehicle or a late command link still allow (4 N/(m s) swung the
  payload in a 20 s cycle with 0.4 s motors), and a ninth of the bias left.
- **The payload's own clearance** (the swing into an obstacle only the agents see): an agent
  that detects an obstacle point near where it estimates the payload's cylinder (its own
  position less its slot offset, the cylinder along n') pushes itself, and so the payload, away
  from it; the force vanishes 3 m from the cylinder, so that no far point traps the swarm. The
  agent's own repulsion (Eq. 45) acts within ``agent_obstacle_range`` only. The paper's 7 m
  detection radius does not reach the payload's lower half from the agents 4.5 m above its
  anchors; the envelope flies this law with a 15 m obstacle sensor too (docs/laws.md).

Plain floats, as swarmlift.controller, for the per-tick cost. Never imports rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from swarmlift import plan
from swarmlift.controller import AgentController, repulsion
from swarmlift.laws import Law, LawSetup, Observation, Vec


@dataclass(frozen=True)
class RobustParams:
    """The robust law's settings (the scenario's ``law_params``); an ablation sets one to 0."""

    kp_xy: float = 1.0          # N/m, toward the slot in x-y
    sat_xy: float = 1.0         # m: the x-y error is bounded to this (the pull to kp_xy sat_xy)
    kd_xy: float = 2.0          # N s/m, on the velocity relative to the slot's
    ki_xy: float = 0.05         # N / (m s)
    kp_z: float = 8.0           # N/m (the paper's Kp_z k_z)
    kd_z: float = 4.0           # N s/m (the paper's Kd_z k_z is 16)
    # N / (m s), on its own height error: the formation's common height; its shape, the
    # neighbours' offsets too, at (1 + formation_gain) ki_z, 2 N / (m s) (module docstring)
    ki_z: float = 0.22
    clearance_force: float = 20.0    # N: the push at the payload's surface; 0 turns it off
    clearance_range: float = 3.0     # m from the payload's cylinder where the push ends
    payload_radius: float = 5.0      # m, the payload's cylinder (told, as the mission is)
    payload_length: float = 10.0     # m, along its body z, centred at its centre
    agent_obstacle_range: float = 6.0   # m: Eq. 45 acts on obstacle points this near
    formation_gain: float = 8.0      # the neighbours' offsets from their slots, against its own
    formation_gate: float = 1.5      # m: a neighbour farther off than this is not followed
    payload_mass: float = 20.0       # kg (told): its share of the weight is taken up on a lift
    gravity: float = 9.8             # m/s^2
    landing_clearance: float = 2.0   # m: where it lands, outside its anchor's radius
    state_filter: float = 0.1        # s: the low-pass on its own estimate that its PID acts on

    @classmethod
    def of(cls, params: dict) -> RobustParams:
        """Return the settings ``params`` gives; ValueError names an unknown or bad one."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ValueError(f'unknown law_params {unknown} (the robust law has '
                             f'{sorted(known)})')
        out = {}
        for k, v in params.items():
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValueError(f'law_params.{k} must be a number, got {v!r}') from None
            if not math.isfinite(v) or v < 0:
                raise ValueError(f'law_params.{k} must be finite and >= 0, got {v!r}')
            out[k] = v
        p = cls(**out)
        for k in ('sat_xy', 'clearance_range', 'payload_radius', 'payload_length',
                  'formation_gate', 'landing_clearance'):
            if getattr(p, k) <= 0:
                raise ValueError(f'law_params.{k} must be > 0, got {getattr(p, k)!r}')
        return p


def tilt_to(n: Vec) -> tuple[Vec, Vec, Vec]:
    """Return the rows of the smallest rotation taking e_z to the unit vector n."""
    nx, ny, nz = n
    s = math.hypot(nx, ny)
    if s < 1e-12:
        return (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    kx, ky = -ny / s, nx / s        # the axis e_z x n / |e_z x n|
    c, w = nz, 1.0 - nz
    return ((c + kx * kx * w, kx * ky * w, ky * s),
            (kx * ky * w, c + ky * ky * w, -kx * s),
            (-ky * s, kx * s, c))


class RobustLaw(Law):
    """The robust law of one agent (module docstring)."""

    accepts_goals = True

    def __init__(self, setup: LawSetup) -> None:
        super().__init__(setup)
        self.p = RobustParams.of(setup.params)
        self._centre = AgentController(setup.control, setup.mission, setup.control_period)
        self._n = tuple(float(c) for c in setup.mission.normal)
        rows = tilt_to(self._n)
        length = setup.control.cable_length

        def offset(a):   # a slot's place relative to p: R_d c + L e_z
            return tuple(sum(rows[i][j] * a[j] for j in range(3)) + (length if i == 2 else 0.0)
                         for i in range(3))
        self._offset = offset(setup.anchor)
        self._offsets = {j + 1: offset(a) for j, a in enumerate(setup.formation)}
        self._period = setup.control_period
        self._integral = (0.0, 0.0, 0.0)
        self._plan = plan.of_mission(setup.mission) if setup.mission.delivery else None
        self._p = tuple(float(c) for c in setup.mission.start_centre)
        self._phase = ''
        self._share = self.p.payload_mass * self.p.gravity / setup.mission.n
        self._filtered: tuple | None = None   # (stamp, position, velocity), its own, low-passed
        self._goals: list = []   # given, not yet in force (swarmlift.goals.Goal), in order

    def goal(self, goal) -> None:
        """Take a goal at run time: from its tick on, the plan goes where it says."""
        self._goals.append(goal)

    def _take_goals(self, tick: int) -> None:
        """Replan for each goal in force by ``tick``, from the plan's state at the goal's tick."""
        m, h = self.setup.mission, self._period
        while self._goals and self._goals[0].tick <= tick:
            g = self._goals.pop(0)
            t = m.start_time + g.tick * h
            if self._plan is None:   # from p(t) of Eq. 65, as it moves at the goal's tick
                p, v = self._centre.centre_at(t)
                self._plan = plan.moving(p, v, self._n, t, m.rest_height)
            self._plan = self._plan.replan(t, g.plan_stops(), g.set_down, g.cancel)

    @property
    def centre(self) -> Vec:
        """Return p(t): the plan's on a delivery, else Eq. 65 as this agent integrates it."""
        return self._p if self._plan is not None else self._centre.centre

    @property
    def phase(self) -> str:
        """Return the phase of the delivery at the last tick (swarmlift.plan; '' if none)."""
        return self._phase

    def _tilt(self, n: Vec) -> None:
        """Take n as the commanded normal: the slots' offsets follow it."""
        if n == self._n:
            return
        self._n = n
        rows = tilt_to(n)
        length = self.setup.control.cable_length

        def offset(a):
            return tuple(sum(rows[i][j] * a[j] for j in range(3)) + (length if i == 2 else 0.0)
                         for i in range(3))
        self._offset = offset(self.setup.anchor)
        self._offsets = {j + 1: offset(a) for j, a in enumerate(self.setup.formation)}

    def _landing(self, centre: Vec) -> Vec:
        """Return where this agent lands beside a payload resting at ``centre``: clear of it."""
        ax, ay, _ = self.setup.anchor
        radius = math.hypot(ax, ay)
        scale = (radius + self.p.landing_clearance) / max(radius, 1e-9)
        ground = self.setup.mission.rest_height - 0.5 * self.p.payload_length
        return centre[0] + scale * ax, centre[1] + scale * ay, ground

    def _delivery(self, obs: Observation):
        """Return the target, its velocity, the weight to carry and whether the formation acts.

        None for the motors off: landed. Each phase from the plan and the agent's own state.
        """
        pl, ctl = self._plan, self.setup.control
        # on the tick grid, as p(t) of Eq. 65 is: a stamp decoded from a message may be an ulp
        # off the in-process runner's tick times, and the plan must not see it
        h, t0 = self._period, self.setup.mission.start_time
        t = t0 + round((obs.t - t0) / h) * h
        phase = pl.phase(t)
        if phase != self._phase and phase in ('climb', 'lift', 'land'):
            self._integral = (0.0, 0.0, 0.0)
        self._phase = phase
        p, v, n = pl.at(t)
        self._p = p
        self._tilt(n)
        own = ctl.u_g - self._share
        if phase in ('climb', 'land', 'landed'):
            if phase == 'climb':
                a = self._landing(p)
                b = tuple(c + o for c, o in zip(p, self._offset, strict=True))
                s, ds = plan.min_jerk((t - pl.t_climb) / pl.timing.climb)
                rate = ds / pl.timing.climb
            else:
                a = tuple(c + o for c, o in zip(p, self._offset, strict=True))
                b = self._landing(p)
                b = (b[0], b[1], b[2] - 0.1)   # a little below the ground: it settles there
                s, ds = plan.min_jerk((t - pl.t_land) / pl.timing.land)
                rate = ds / pl.timing.land if t < pl.t_landed else 0.0
                if phase == 'landed' and obs.position[2] < b[2] + 0.25:
                    return None
            target = tuple(x + s * (y - x) for x, y in zip(a, b, strict=True))
            vel = tuple(rate * (y - x) for x, y in zip(a, b, strict=True))
            return target, vel, own, False
        target = tuple(c + o for c, o in zip(p, self._offset, strict=True))
        return target, v, own + pl.share(t) * self._share, True

    def update(self, obs: Observation) -> Vec:
        """Return u_k: gravity, the slot's PID, the repulsions and the payload's clearance."""
        prm, ctl = self.p, self.setup.control
        rx, ry, rz = obs.position
        carry, formation = ctl.u_g, True
        if self._goals:
            self._take_goals(round((obs.t - self.setup.mission.start_time) / self._period))
        if self._plan is None:
            (px, py, pz), (vx_p, vy_p, vz_p) = self._centre.centre_at(obs.t)
            ox, oy, oz = self._offset
            sx, sy, sz = px + ox, py + oy, pz + oz
        else:
            got = self._delivery(obs)
            if got is None:
                return 0.0, 0.0, 0.0   # landed: motors off
            (sx, sy, sz), (vx_p, vy_p, vz_p), carry, formation = got
            ox, oy, oz = self._offset
        qx, qy, qz, wx, wy, wz = self._low_pass(obs.t, obs.position, obs.velocity)
        ex, ey, ez = sx - qx, sy - qy, sz - qz
        fx = fy = fz = 0.0
        if formation and prm.formation_gain > 0 and obs.neighbours and self._offsets:
            fx, fy, fz = self._formation(rx, ry, rz, obs.neighbours)
        rho = math.hypot(ex, ey)
        if rho > prm.sat_xy:   # a bounded pull: what an obstacle's push can overcome
            ex, ey = ex * prm.sat_xy / rho, ey * prm.sat_xy / rho
        ix, iy, iz = self._integral
        ux = prm.kp_xy * ex + prm.kd_xy * (vx_p - wx) + prm.ki_xy * ix
        uy = prm.kp_xy * ey + prm.kd_xy * (vy_p - wy) + prm.ki_xy * iy
        uz = carry + prm.kp_z * ez + prm.kd_z * (vz_p - wz) + prm.ki_z * iz
        # the neighbours' offsets enter the integral only: a bias drifts slowly, and in the
        # proportional path they would raise the loop's gain and shrink its delay margin
        h, g = self._period, prm.formation_gain
        self._integral = (ix + (ex + g * fx) * h, iy + (ey + g * fy) * h,
                          iz + (ez + g * fz) * h)
        if obs.neighbours:
            ax, ay, az = repulsion(rx, ry, rz, [q for _, q, _ in obs.neighbours],
                                   ctl.C_R, ctl.L_R)
            ux, uy, uz = ux + ax, uy + ay, uz + az
        if obs.obstacles:
            reach = prm.agent_obstacle_range ** 2
            near = [q for q in obs.obstacles
                    if (q[0] - rx) ** 2 + (q[1] - ry) ** 2 + (q[2] - rz) ** 2 <= reach]
            if near:
                ax, ay, az = repulsion(rx, ry, rz, near, ctl.C_o, ctl.L_o)
                ux, uy, uz = ux + ax, uy + ay, uz + az
            if prm.clearance_force > 0 and formation:
                cx, cy = self._clearance(rx - ox, ry - oy, rz - oz, obs.obstacles)
                ux, uy = ux + cx, uy + cy
        return ux, uy, uz

    def _low_pass(self, t: float, r: Vec, v: Vec) -> tuple[float, ...]:
        """Return its own position and velocity estimate through the first-order state_filter.

        Each state enters with the time since the last one by their stamps: a state lost, or
        one held again, must not slow the filter (with 9 states in 10 lost, a per-tick gain
        made its 0.1 s a second, and flipped the payload). The neighbours' offsets and the
        repulsions keep the raw estimate: a measured neighbour is its own estimate plus the
        offset sensed, so only the raw one cancels from it.
        """
        tau = self.p.state_filter
        if tau <= 0:
            return (*r, *v)
        if self._filtered is None:
            self._filtered = (t, r, v)
        t0, r0, v0 = self._filtered
        # whole ticks: a stamp decoded from a message may be an ulp off the in-process
        # runner's, and the distributed run must equal it bit for bit
        dt = round((t - t0) / self._period) * self._period
        if dt > 0:
            a = dt / (tau + dt)
            r0 = tuple(f + a * (x - f) for f, x in zip(r0, r, strict=True))
            v0 = tuple(f + a * (x - f) for f, x in zip(v0, v, strict=True))
            self._filtered = (t, r0, v0)
        return (*r0, *v0)

    def _formation(self, rx: float, ry: float, rz: float, neighbours) -> Vec:
        """Return the mean offset of the neighbours from their slots, relative to its own (m).

        Each is (q_j - r) - (o_j - o_k): where neighbour j is seen from here, less where its
        slot is from this agent's. With the neighbours measured (estimate.neighbours:
        measured) it is free of every bias; one farther off than the gate (a lost agent
        hanging from its anchor) is left out.
        """
        ox, oy, oz = self._offset
        gate = self.p.formation_gate ** 2
        sx = sy = sz = 0.0
        count = 0
        for j, (qx, qy, qz), _ in neighbours:
            o = self._offsets.get(j)
            if o is None:
                continue
            dx, dy, dz = qx - rx - (o[0] - ox), qy - ry - (o[1] - oy), qz - rz - (o[2] - oz)
            if dx * dx + dy * dy + dz * dz > gate:
                continue
            sx, sy, sz = sx + dx, sy + dy, sz + dz
            count += 1
        return (sx / count, sy / count, sz / count) if count else (0.0, 0.0, 0.0)

    def _clearance(self, cx: float, cy: float, cz: float, points) -> tuple[float, float]:
        """Return the x-y push away from the points near the payload estimated at c (m)."""
        prm = self.p
        nx, ny, nz = self._n
        half = 0.5 * prm.payload_length
        fx = fy = 0.0
        for qx, qy, qz in points:
            dx, dy, dz = qx - cx, qy - cy, qz - cz
            a = dx * nx + dy * ny + dz * nz            # along the payload's axis
            sx, sy, sz = dx - a * nx, dy - a * ny, dz - a * nz
            gap = math.hypot(max(math.sqrt(sx * sx + sy * sy + sz * sz) - prm.payload_radius,
                                 0.0), max(abs(a) - half, 0.0))
            if gap >= prm.clearance_range:
                continue
            norm = max(math.hypot(sx, sy), 1e-9)    # away from the point, horizontally
            w = prm.clearance_force * (1.0 - gap / prm.clearance_range) ** 2 / norm
            fx -= w * sx
            fy -= w * sy
        return fx, fy
