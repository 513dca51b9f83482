"""Keep a lock-step sim at most ``lead`` sim s ahead of the slowest recorder.

Recorders report how far their bags reach (swarmlift_ros.diagnostics). A slow recorder
slows the run instead of building a backlog that a SIGKILL would lose, and one that stalls
(stopped, starved) takes what it missed when it comes back: the writers keep more than
``lead`` of every topic.

A silent recorder whose process this machine sees alive (its pid is in its status name) is
waited for up to ``wait`` wall seconds; one whose process ended, or that this machine cannot
see, ``timeout``. One whose bag stands still for ``stall`` wall seconds of waiting (it reports,
but takes nothing) is no longer waited for either: no recorder holds the sim for ever, and
what the bag then misses its metadata says (swarmlift_bags.coverage). Pure (no rclpy).
"""

from __future__ import annotations

from collections.abc import Callable

from swarmlift_ros.diagnostics import recorder_pid
from swarmlift_sandbox.children import running

# the name under which a recorder the sim matched before tick 0 is waited for until it reports
EXPECTED = 'the recorder matched at the start'


def effective_lead(lead: float, pacing_periods: list[float]) -> float:
    """Return the lead actually used: never more than two periods of the paced topics.

    The lead actually used: a recorder's bag can only reach the newest message of each topic
    it paces on (/clock, /payload/state), so never wait for more than two periods of the
    slowest of them, else it never can. 0 stays 0 (never wait).
    """
    return 0.0 if lead <= 0 else max(lead, 2 * max(pacing_periods, default=0.0))


# wall s at most that one look counts toward a recorder's stall: a sim that did not run
# between two looks (stopped, starved) did not wait on it meanwhile
STALL_STEP = 0.2


class RecorderPacing:
    """What the sim knows of each recorder's progress, and whether it must wait."""

    def __init__(self, lead: float, timeout: float, say: Callable[[str], None],
                 warn: Callable[[str], None], stall: float = 10.0, wait: float = 20.0,
                 alive: Callable[[int], bool] = running) -> None:
        self.lead = lead
        self.timeout = timeout
        self.wait = max(wait, timeout)
        self.stall = stall
        self._alive = alive
        self._say, self._warn = say, warn
        self.recorders: dict[str, tuple[float, float]] = {}  # name: (reaches, wall heard)
        # a recorder the sim waits on: (its reach then, wall s of waiting, wall of last look)
        self._stalled: dict[str, tuple[float, float, float]] = {}

    def expect(self, now: float) -> None:
        """Wait for a recorder matched before tick 0 from tick 0 on, until it reports.

        A recorder stopped between its match and its first report would otherwise not be
        waited for, and miss the start of the run.
        """
        if self.lead > 0:
            self.recorders[EXPECTED] = (0.0, now)

    def heard(self, progress: dict[str, float], now: float) -> None:
        """Take a /diagnostics message's recorder progress ({name: sim s its bag reaches})."""
        for name, reaches in progress.items():
            if reaches < 0:   # nothing in its bag yet: alive, though
                if EXPECTED in self.recorders:
                    self.recorders[EXPECTED] = (self.recorders[EXPECTED][0], now)
                continue
            if EXPECTED in self.recorders:
                self._drop(EXPECTED)
            if name not in self.recorders:
                self._say(f'{name}: its bag is waited for (lead {self.lead} s)')
            self.recorders[name] = (reaches, now)

    def _patience(self, name: str) -> float:
        """Return the wall s of silence after which recorder ``name`` is no longer waited for."""
        if name == EXPECTED:
            return self.wait
        pid = recorder_pid(name)
        return self.wait if pid is not None and self._alive(pid) else self.timeout

    def behind(self, t: float, now: float) -> bool:
        """Return whether a live recorder's bag is more than the lead behind sim time t.

        One that stopped reporting for ``timeout`` wall s, or whose bag stood still for ``stall``
        wall s of the sim's waiting on it (it reports, but nothing it takes moves it: a transport
        that no longer delivers), is no longer waited for: a recorder never holds the sim for ever.
        """
        for name, (reaches, heard) in list(self.recorders.items()):
            if now - heard > self.timeout and now - heard > (patience := self._patience(name)):
                self._drop(name)
                why = 'its process lives' if patience == self.wait else \
                    'its process ended or is not on this machine'
                self._warn(f'{name}: silent for {patience:g} s ({why}), no longer waited for '
                           f'(at t = {t:.2f} s): its bag misses what the sim sends on')
            elif t - reaches > self.lead:
                at, waited, looked = self._stalled.get(name, (reaches, 0.0, now))
                if at != reaches:   # it moved: the count starts again
                    at, waited = reaches, 0.0
                waited += min(max(now - looked, 0.0), STALL_STEP)
                if waited > self.stall:
                    self._drop(name)
                    self._warn(f'{name}: its bag stood at t = {reaches:.2f} s for {self.stall} '
                               f's of waiting, no longer waited for (at t = {t:.2f} s)')
                    continue
                self._stalled[name] = (at, waited, now)
                return True
            else:
                self._stalled.pop(name, None)
        return False

    def _drop(self, name: str) -> None:
        del self.recorders[name]
        self._stalled.pop(name, None)
