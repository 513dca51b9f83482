"""The failure schedule of a run: which agent is lost, and comes back, at which sim time.

One schedule, read alike by the in-process runner and the launcher, so that both runs lose
and restart the same agents at the same ticks. Never imports rclpy.
"""

from __future__ import annotations

import collections
import enum
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Failure:
    """One agent lost at a sim time, and brought back at another, or never."""

    agent: int        # 1-based
    at: float         # s, sim time
    restart_at: float | None = None


class FailureKind(enum.Enum):
    """What happens to an agent at a failure event."""

    LOSE = 'lose'        # the agent loses all control (its process is SIGKILLed)
    RESTART = 'restart'  # it comes back with a fresh controller (a new process)


@dataclass(frozen=True, order=True)
class FailureEvent:
    """One loss or restart, ordered by sim time."""

    t: float          # s, sim time
    agent: int        # 1-based
    kind: FailureKind = field(compare=False)


class FailureSchedule:
    """Hold a run's failures as one time-ordered list of events.

    The in-process runner and the launcher read it alike: ``due(t)`` pops every event at or
    before sim time t.

    ``failures`` are the scenario's (validated: one agent's intervals never overlap); ``extra``
    adds events of the launcher's command line.
    """

    TOLERANCE = 1e-9  # s: an event at t is due at the tick of time t despite rounding

    def __init__(self, failures=(), extra=()) -> None:
        events = list(extra)
        for f in failures:
            events.append(FailureEvent(f.at, f.agent, FailureKind.LOSE))
            if f.restart_at is not None:
                events.append(FailureEvent(f.restart_at, f.agent, FailureKind.RESTART))
        self._events = collections.deque(sorted(events))

    def __bool__(self) -> bool:
        return bool(self._events)

    def __len__(self) -> int:
        return len(self._events)

    def due(self, t: float) -> list[FailureEvent]:
        """Pop and return every event at or before sim time t."""
        out = []
        while self._events and self._events[0].t <= t + self.TOLERANCE:
            out.append(self._events.popleft())
        return out
