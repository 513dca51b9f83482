"""Goals given at run time: what a goal is, when it takes effect, and why one is refused.

A goal sends the swarm through stops (waypoints, then the goal, each a point and the normal of
the anchor plane) and may set the payload down at the last; ``cancel`` holds the swarm where it
is. Each takes effect at a definite control tick: the sim stamps it (in a lock-step run, at the
tick after it came), publishes it on /mission/goals before any state of that tick, and every
AgentState says how many are in force, so every agent applies it at that tick as the in-process
runner does (a scenario's ``goals:`` list, or the goals a bag recorded). The laws that accept
goals (``Law.accepts_goals``: the robust law) replan from the plan's state at that tick
(swarmlift.plan). Pure: no rclpy, no numpy beyond reading the scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarmlift.plan import normal

Vec = tuple[float, float, float]
MAX_STOPS = 9     # the mission message's 8 waypoints and the goal

# the world a goal may send the payload to unless the scenario's world.bounds says: m
DEFAULT_BOUNDS = ((-1000.0, -1000.0, -1000.0), (1000.0, 1000.0, 1000.0))


@dataclass(frozen=True)
class Goal:
    """A goal at run time: the stops in turn (point m, azimuth rad, elevation rad), from a tick.

    ``seq`` numbers the run's goals from 1; ``tick`` is the control tick it takes effect at.
    """

    seq: int
    tick: int
    stops: tuple[tuple[Vec, float, float], ...]
    set_down: bool = False
    cancel: bool = False

    def plan_stops(self) -> list[tuple[Vec, Vec]]:
        """Return the stops as swarmlift.plan takes them: (point, normal)."""
        return [(q, normal(az, el)) for q, az, el in self.stops]

    def flat(self) -> list[float]:
        """Return the stops as x, y, z, azimuth, elevation rows, flattened (the message's)."""
        return [float(c) for q, az, el in self.stops for c in (*q, az, el)]

    @classmethod
    def of_flat(cls, seq: int, tick: int, flat, count: int, set_down: bool,
                cancel: bool) -> Goal:
        """Return the goal of the message's fields (``flat`` rows of five, ``count`` of them)."""
        rows = [tuple(float(c) for c in flat[5 * i:5 * i + 5]) for i in range(count)]
        return cls(seq, tick, tuple((r[:3], r[3], r[4]) for r in rows), bool(set_down),
                   bool(cancel))

    def as_dict(self, period: float) -> dict:
        """Return the goal as a scenario's ``goals:`` entry has it (degrees, ``at`` in s)."""
        out: dict = {'at': self.tick * period}
        if self.cancel:
            return out | {'cancel': True}
        *way, (q, az, el) = self.stops
        if way:
            out['waypoints'] = [{'goal': list(p), 'azimuth_deg': math.degrees(a),
                                 'elevation_deg': math.degrees(e)} for p, a, e in way]
        return out | {'goal': list(q), 'azimuth_deg': math.degrees(az),
                      'elevation_deg': math.degrees(el), 'set_down': self.set_down}


def problems(stops, set_down: bool, cancel: bool, bounds=DEFAULT_BOUNDS,
             rest_height: float = math.nan) -> list[str]:
    """Return why a goal is refused: every reason, each naming the value (empty: none).

    ``stops`` (point, azimuth rad, elevation rad) each; ``bounds`` (low, high) corners of the
    world the payload's centre must stay in; ``rest_height`` the centre's height resting on the
    ground (NaN: no ground), below which no stop may be and without which nothing is set down.
    """
    if cancel:
        return [] if not stops and not set_down else ['a cancel has no stops and sets nothing '
                                                      'down']
    out = []
    if not stops:
        out.append('no goal')
    if len(stops) > MAX_STOPS:
        out.append(f'{len(stops)} stops: at most {MAX_STOPS} (8 waypoints and the goal)')
    lo, hi = bounds
    for i, (q, az, el) in enumerate(stops):
        what = 'the goal' if i == len(stops) - 1 else f'waypoint {i + 1}'
        values = [*q, az, el]
        if len(q) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                  for v in values):
            out.append(f'{what}: {values} is not all finite numbers')
            continue
        if not all(a <= c <= b for a, c, b in zip(lo, q, hi, strict=True)):
            out.append(f"{what}: {list(q)} is out of the world's bounds {list(lo)} .. "
                       f'{list(hi)} (world.bounds)')
        if not 0.0 < el <= math.pi / 2 + 1e-12:
            out.append(f'{what}: elevation {math.degrees(el):g} deg is not in (0, 90]')
        if math.isfinite(rest_height) and q[2] < rest_height:
            out.append(f'{what}: z {q[2]:g} m is below where the payload rests on the ground '
                       f'({rest_height:g} m)')
    if set_down and not math.isfinite(rest_height):
        out.append('set_down: this world has no ground (world.ground) to set it down on')
    return out


def of_scenario(entries, period: float) -> tuple[Goal, ...]:
    """Return the goals of a scenario's validated ``goals:`` list, in order, numbered from 1.

    Each entry: ``at`` (s), then ``waypoints``, ``goal``, ``azimuth_deg``, ``elevation_deg``
    and ``set_down`` as the mission has them, or ``cancel: true``.
    """
    out = []
    for i, g in enumerate(sorted(entries or [], key=lambda e: float(e['at']))):
        tick = int(round(float(g['at']) / period))
        if g.get('cancel'):
            out.append(Goal(i + 1, tick, (), False, True))
            continue
        stops = [(tuple(float(c) for c in w['goal']), math.radians(w.get('azimuth_deg', 0.0)),
                  math.radians(w.get('elevation_deg', 90.0))) for w in g.get('waypoints') or []]
        stops.append((tuple(float(c) for c in g['goal']),
                      math.radians(g.get('azimuth_deg', 0.0)),
                      math.radians(g.get('elevation_deg', 90.0))))
        out.append(Goal(i + 1, tick, tuple(stops), bool(g.get('set_down', False))))
    return tuple(out)


def in_force(goals, tick: int) -> int:
    """Return how many of the run's goals (in order) are in force at ``tick``."""
    return sum(1 for g in goals if g.tick <= tick)
