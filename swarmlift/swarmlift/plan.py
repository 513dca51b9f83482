"""A delivery's plan: the swarm centre p(t), the attitude n(t) and the phase at every time.

Every agent builds the same plan from what it is told (the mission: where the payload rests at
the start, the waypoints, the goal, whether to lift off and to set down), so all agents hold the
same p(t) without talking, as they do with the paper's p(t) (Eq. 65). A plan is a chain of
segments, each a minimum-jerk move of the centre and a rotation of the normal between two rests,
so the payload starts and stops without a jerk; the phases around them:

    climb    the agents rise from where they landed to their slots, the cables coming taut
    lift     each takes up its share of the payload's weight, smoothly, the payload still resting
    carry    the centre moves: up off the ground, through the waypoints, to the goal
    release  the payload rests on the ground; each agent lets go of its share, smoothly
    land     each flies out and down to a spot clear of the payload, and stops its motors

Pure (no rclpy, no numpy): the agents evaluate it every tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec = tuple[float, float, float]

PHASES = ('climb', 'lift', 'carry', 'release', 'land', 'landed')


@dataclass(frozen=True)
class PlanTiming:
    """The plan's fixed durations (s) and limits; the same in every agent."""

    climb: float = 8.0          # from landed to the slot, cable taut at its end
    ramp: float = 5.0           # taking up (lift) or letting go of (release) the weight share
    dwell: float = 3.0          # a rest at each waypoint, for the swing to settle
    land: float = 8.0           # from the slot to the landing spot
    lift_height: float = 3.0    # m the payload rises straight up before it moves on
    speed: float = 1.0          # m/s, the centre's top speed on a move
    descent_speed: float = 0.3  # m/s, top speed of the set-down's last, vertical move
    turn_rate: float = 0.15     # rad/s, the normal's top rate on a move
    shortest: float = 3.0       # s, the shortest move
    press: float = 0.05         # m the set-down aims below where the payload rests


@dataclass(frozen=True)
class Segment:
    """A move of the centre from p0 (at velocity v0) to a rest at p1, and of the normal n0 to n1.

    The centre follows the quintic with zero acceleration at both ends (the minimum-jerk move
    when v0 is zero); the normal turns on the great circle by the minimum-jerk profile.
    """

    t0: float
    duration: float
    p0: Vec
    p1: Vec
    n0: Vec
    n1: Vec
    v0: Vec = (0.0, 0.0, 0.0)

    @property
    def t1(self) -> float:
        """Return when the move ends, s."""
        return self.t0 + self.duration

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Return the centre, its rate and the normal at time t (held after the end)."""
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        t2 = tau * tau
        p, v = [], []
        for a, b, w in zip(self.p0, self.p1, self.v0, strict=True):
            V = w * T                      # the start's rate, in units of tau
            D = b - a - V
            c3, c4, c5 = 10.0 * D + 4.0 * V, -15.0 * D - 7.0 * V, 6.0 * D + 3.0 * V
            p.append(a + V * tau + t2 * tau * (c3 + tau * (c4 + tau * c5)))
            v.append((V + t2 * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5))) / T
                     if t < self.t1 else 0.0)
        return tuple(p), tuple(v), slerp(self.n0, self.n1, min_jerk(tau)[0])


def min_jerk(tau: float) -> tuple[float, float]:
    """Return s and ds/dtau of the minimum-jerk profile at tau in [0, 1] (clamped)."""
    tau = min(max(tau, 0.0), 1.0)
    t2 = tau * tau
    return t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - tau) ** 2


def _angle(a: Vec, b: Vec) -> float:
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    return math.acos(min(max(dot, -1.0), 1.0))


def slerp(a: Vec, b: Vec, s: float) -> Vec:
    """Return the unit vector a fraction s of the way from a to b on the great circle."""
    ang = _angle(a, b)
    if ang < 1e-9:
        return a
    wa, wb = math.sin((1.0 - s) * ang) / math.sin(ang), math.sin(s * ang) / math.sin(ang)
    return tuple(wa * x + wb * y for x, y in zip(a, b, strict=True))


def normal(azimuth: float, elevation: float) -> Vec:
    """Return n' of Eq. 42 at ``azimuth`` and ``elevation`` (rad), as plain floats."""
    c = math.cos(elevation)
    return (c * math.cos(azimuth), c * math.sin(azimuth), math.sin(elevation))


UP: Vec = (0.0, 0.0, 1.0)


class Plan:
    """The centre, the normal and the phase of a delivery at every time (module docstring).

    ``start`` is the payload's centre at ``t_start`` (resting on the ground when ``lift_off``;
    moving at ``v_start`` with the normal ``n_start`` otherwise), ``stops`` the (centre, normal)
    rests the swarm flies to in turn, the last one the goal; with ``set_down`` the payload is
    lowered, level, from above the goal to ``rest_height`` (the centre's height when it rests
    on the ground) and let go. A plan that lifts off with no stops waits on the ground: its
    phase is ``landed`` until a goal (``replan``) gives it somewhere to go.
    """

    def __init__(self, start: Vec, stops: list[tuple[Vec, Vec]], lift_off: bool,
                 set_down: bool, rest_height: float = math.nan,
                 timing: PlanTiming = PlanTiming(), t_start: float = 0.0,
                 n_start: Vec = UP, v_start: Vec = (0.0, 0.0, 0.0)) -> None:
        if (lift_off or set_down) and not math.isfinite(rest_height):
            raise ValueError('a plan that lifts off or sets down needs the ground '
                             '(rest_height)')
        self.timing = tm = timing
        self.start, self.t_start, self.stops = tuple(start), t_start, list(stops)
        self.lift_off, self.set_down = lift_off, set_down
        self.rest_height = rest_height
        self.segments: list[Segment] = []
        self.t_release = self.t_land = self.t_landed = math.inf
        self.waiting = lift_off and not stops
        if self.waiting:   # on the ground, agents landed, until a goal comes
            self.t_climb = self.t_lift = self.t_carry = math.inf
            self.t_release = self.t_land = self.t_landed = -math.inf
            self.t_end = t_start
            self._hold = (self.start, UP)
            self._hold_v = (0.0, 0.0, 0.0)
            return
        t = self.t_climb = self.t_lift = self.t_carry = t_start
        if lift_off:
            self.t_lift = t + tm.climb
            self.t_carry = t = self.t_lift + tm.ramp
        p, n, v = self.start, tuple(n_start), tuple(v_start)
        self._hold = (p, n)
        self._hold_v = (0.0, 0.0, 0.0)
        if lift_off:   # straight up off the ground first
            t, p, n = self._move(t, p, n, (p[0], p[1], p[2] + tm.lift_height), n)
        route = list(stops)
        if set_down:
            goal = route.pop()[0]
            route.append(((goal[0], goal[1], max(goal[2], rest_height + tm.lift_height)), UP))
        for q, m in route:
            t, p, n = self._move(t, p, n, tuple(q), tuple(m), v0=v)
            v = (0.0, 0.0, 0.0)
        if set_down:
            down = (p[0], p[1], rest_height - tm.press)
            t, p, n = self._move(t, p, n, down, UP, tm.descent_speed)
            self.t_release = t
            self.t_land = t + tm.ramp
            self.t_landed = self.t_land + tm.land
        self.t_end = t

    def _move(self, t: float, p: Vec, n: Vec, q: Vec, m: Vec, speed: float | None = None,
              v0: Vec = (0.0, 0.0, 0.0)) -> tuple[float, Vec, Vec]:
        """Append a move from (p, n) to (q, m) at t; return when and where it ends."""
        tm = self.timing
        dist = math.dist(p, q)
        # the minimum-jerk profile's top rate is 1.875 times its mean
        duration = max(tm.shortest, 1.875 * dist / (speed or tm.speed),
                       1.875 * _angle(n, m) / tm.turn_rate)
        self.segments.append(Segment(t, duration, p, q, n, m, v0))
        return t + duration + tm.dwell, q, m

    def phase(self, t: float) -> str:
        """Return the phase at time t (s)."""
        if self.waiting:
            return 'landed'
        if t < self.t_lift:
            return 'climb'
        if t < self.t_carry:
            return 'lift'
        if t < self.t_release:
            return 'carry'
        if t < self.t_land:
            return 'release'
        return 'land' if t < self.t_landed else 'landed'

    def share(self, t: float) -> float:
        """Return the fraction of its weight share an agent carries at time t, in [0, 1]."""
        if self.waiting:
            return 0.0
        if t < self.t_lift:
            return 0.0 if self.lift_off else 1.0
        if t < self.t_carry:
            return min_jerk((t - self.t_lift) / self.timing.ramp)[0]
        if t < self.t_release:
            return 1.0
        return 1.0 - min_jerk((t - self.t_release) / self.timing.ramp)[0]

    def at(self, t: float) -> tuple[Vec, Vec, Vec]:
        """Return the centre p (m), its rate dp/dt (m/s) and the normal n at time t (s)."""
        seg = None
        for s in self.segments:
            if s.t0 > t:
                break
            seg = s
        if seg is None:   # before the first move (or none): where it starts
            p, n = self._hold
            return p, self._hold_v, n
        return seg.at(t)

    def replan(self, t: float, stops: list[tuple[Vec, Vec]], set_down: bool,
               cancel: bool = False) -> Plan:
        """Return the plan after a goal at time t: ``stops`` (cancel: hold where it is).

        While it lifts off, the lift goes on and the new stops follow it (cancel: it holds at
        the lift's height). While it carries, the new route starts where and as fast as the
        centre is (cancel: it comes to rest as soon as it smoothly can). Landed, a goal lifts the
        payload off again from where it rests. While it sets down there is nothing to change
        (``goal_problem`` says so).
        """
        phase = self.phase(t)
        if phase in ('climb', 'lift'):
            return Plan(self.start, [] if cancel else stops, True, False if cancel else set_down,
                        self.rest_height, self.timing, self.t_start) if stops or cancel else \
                self
        if phase == 'landed':
            if cancel:
                return self
            p, _, _ = self.at(t)
            return Plan((p[0], p[1], self.rest_height), stops, True, set_down,
                        self.rest_height, self.timing, t)
        if phase != 'carry':
            return self
        p, v, n = self.at(t)
        if cancel:   # to rest half a stopping time ahead: the quintic's gentlest stop
            T = self.timing.shortest
            q = tuple(a + 0.5 * T * b for a, b in zip(p, v, strict=True))
            stops, set_down = [(q, n)], False
        return Plan(p, stops, False, set_down, self.rest_height, self.timing, t, n, v)

    def goal_problem(self, t: float) -> str:
        """Return why a goal at time t cannot change the plan ('' if it can)."""
        phase = self.phase(t)
        if phase in ('release', 'land'):
            return (f'the swarm is setting the payload down ({phase}); send the goal once it '
                    'has landed')
        return ''


def moving(p: Vec, v: Vec, n: Vec, t: float, rest_height: float = math.nan,
           timing: PlanTiming = PlanTiming()) -> Plan:
    """Return a plan that carries on at p, moving at v with the normal n at t, until replanned.

    What a centre that was not planned (p(t) of Eq. 65) becomes at a goal: ``replan`` starts
    the new route where and as fast as it moves.
    """
    pl = Plan(p, [], False, False, rest_height, timing, t, n)
    pl._hold_v = tuple(v)   # what replan reads at t
    return pl


def of_mission(mission, timing: PlanTiming = PlanTiming()) -> Plan:
    """Return the plan of a mission (swarmlift.controller.Mission): waypoints, then the goal."""
    stops = [(tuple(float(c) for c in q), normal(az, el)) for q, az, el in mission.waypoints]
    stops.append((tuple(float(c) for c in mission.goal), normal(mission.azimuth,
                                                                mission.elevation)))
    if mission.wait:   # no goal of its own: it holds (on the ground, or where it starts)
        stops = []
    start = tuple(float(c) for c in mission.start_centre)
    return Plan(start, stops, mission.lift_off, mission.set_down and bool(stops),
                mission.rest_height, timing, mission.start_time)


def pieces(mission, goals=(), period: float = 0.01, centre=None,
           timing: PlanTiming = PlanTiming()) -> list[tuple[float, Plan]]:
    """Return the plans a run flies, each with the time it takes over.

    The mission's, then one a goal (swarmlift.goals.Goal, in order) as every agent replans it.
    A mission without a plan of its own has none before its first goal, which replans from
    ``centre(t)``: p and dp/dt of Eq. 65 at t (swarmlift.controller.AgentController.centre_at).
    """
    out = [(mission.start_time, of_mission(mission, timing))] if mission.delivery else []
    for g in goals:
        t = mission.start_time + g.tick * period
        if not out:
            p, v = centre(t)
            out.append((mission.start_time,
                        moving(p, v, normal(mission.azimuth, mission.elevation), t,
                               mission.rest_height, timing)))
        out.append((t, out[-1][1].replan(t, g.plan_stops(), g.set_down, g.cancel)))
    return out


def target(mission, goals=(), period: float = 0.01, centre=None, plans=None
           ) -> tuple[Vec, Vec]:
    """Return where the payload's centre is to end, and its normal there, after every goal.

    ``plans``: the ``pieces`` of these goals when the caller has them already.
    """
    plans = pieces(mission, goals, period, centre) if plans is None else plans
    if not plans:
        return tuple(float(c) for c in mission.goal), normal(mission.azimuth, mission.elevation)
    last = plans[-1][1]
    if not last.segments:
        return last.at(last.t_start)[0], last.at(last.t_start)[2]
    end = last.segments[-1]
    if last.set_down:
        return (end.p1[0], end.p1[1], last.rest_height), end.n1
    return end.p1, end.n1
