"""Where a lock-step tick's CPU goes, stage by stage, in the sim and in every agent.

With ``SWARMLIFT_TICK_PROFILE=1`` in the environment (``scripts/bench_lockstep --stages`` sets
it), the sim and each agent count the CPU time of their own thread (``time.thread_time``: time
the process was descheduled does not count) spent in each stage of the tick path, and log one
line at the end::

    tick profile: {"ticks": 1001, "us_per_tick": {"wait": 41.0, "take": 20.2, ...},
                   "switches_per_tick": {"voluntary": 1.1, "involuntary": 0.4}}

``switches_per_tick``: the context switches of that thread from its first stage on, from
/proc/thread-self/status: voluntary (it waited) and involuntary (it was preempted).

Without it, ``stage_clock()`` is a NoStages, whose ``mark`` does nothing and which is false:
the tick path calls ``mark`` unguarded (a call that returns at once, some 50 ns a stage) and
tests it only for what it does at the end.
On the typed tick path the executor waits and takes inside its own spin, so its wait and take
are booked to the first stage after them (the sim's and the agents' ``check``).
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter

from swarmlift.files import json_text

ENV = 'SWARMLIFT_TICK_PROFILE'
PREFIX = 'tick profile: '


class StageClock:
    """Book the CPU seconds of this thread per stage of a tick.

    ``mark(stage)`` books the time since the last mark (or ``restart``) to ``stage``.
    """

    def __init__(self) -> None:
        self.totals: Counter[str] = Counter()
        self.ticks = 0
        self._t = time.thread_time()
        self._switches: tuple[int, int] | None = None   # at the first mark

    @staticmethod
    def switches() -> tuple[int, int]:
        """(voluntary, involuntary) context switches of this thread so far."""
        with open('/proc/thread-self/status') as f:
            counts = dict(line.split(':') for line in f if 'ctxt_switches' in line)
        return (int(counts['voluntary_ctxt_switches']),
                int(counts['nonvoluntary_ctxt_switches']))

    def restart(self) -> None:
        """Start booking from now, without booking the time since the last mark."""
        self._t = time.thread_time()

    def mark(self, stage: str) -> None:
        """Book the time since the last mark to ``stage``."""
        now = time.thread_time()
        self.totals[stage] += now - self._t
        self._t = now
        if self._switches is None:
            self._switches = self.switches()

    def line(self) -> str:
        """Return the profile line a node logs: CPU per stage and context switches per tick."""
        ticks = max(self.ticks, 1)
        per = {k: round(1e6 * v / ticks, 1) for k, v in self.totals.items()}
        first = self._switches or self.switches()
        now = self.switches()
        switches = {'voluntary': round((now[0] - first[0]) / ticks, 2),
                    'involuntary': round((now[1] - first[1]) / ticks, 2)}
        return PREFIX + json_text({'ticks': self.ticks, 'us_per_tick': per,
                                    'switches_per_tick': switches})


class NoStages:
    """The stage clock when nothing is profiled: marks nothing, and is false."""

    ticks = 0

    def __bool__(self) -> bool:
        return False

    def mark(self, stage: str) -> None:
        """Book nothing."""

    def restart(self) -> None:
        """Do nothing."""


def stage_clock() -> StageClock | NoStages:
    """Return a StageClock when SWARMLIFT_TICK_PROFILE is set, else a NoStages."""
    return StageClock() if os.environ.get(ENV, '') not in ('', '0') else NoStages()


def parse(log_text: str) -> dict | None:
    """Return the last tick profile logged in a node's log, or None."""
    found = None
    for line in log_text.splitlines():
        at = line.find(PREFIX)
        if at >= 0:
            found = json.loads(line[at + len(PREFIX):])
    return found
