"""Keep a lock-step sim at most ``lead`` sim s ahead of the slowest recorder.

Recorder back-pressure: a lock-step sim does not run more than ``lead`` sim seconds ahead of
the slowest recorder that reports how far its bag reaches (swarmlift_ros.diagnostics), so a slow
recorder slows the run instead of building a backlog that a SIGKILL would lose. A recorder
silent for ``timeout`` wall seconds, or whose bag stands still for ``stall`` wall seconds of
waiting, is no longer waited for. Pure (no rclpy).
"""

from __future__ import annotations

from collections.abc import Callable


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
                 warn: Callable[[str], None], stall: float = 10.0) -> None:
        self.lead = lead
        self.timeout = timeout
        self.stall = stall
        self._say, self._warn = say, warn
        self.recorders: dict[str, tuple[float, float]] = {}  # name: (reaches, wall heard)
        # a recorder the sim waits on: (its reach then, wall s of waiting, wall of last look)
        self._stalled: dict[str, tuple[float, float, float]] = {}

    def heard(self, progress: dict[str, float], now: float) -> None:
        """Take a /diagnostics message's recorder progress ({name: sim s its bag reaches})."""
        for name, reaches in progress.items():
            if reaches < 0:
                continue  # nothing in its bag yet
            if name not in self.recorders:
                self._say(f'{name}: its bag is waited for (lead {self.lead} s)')
            self.recorders[name] = (reaches, now)

    def behind(self, t: float, now: float) -> bool:
        """Return whether a live recorder's bag is more than the lead behind sim time t.

        One that stopped reporting for ``timeout`` wall s, or whose bag stood still for ``stall``
        wall s of the sim's waiting on it (it reports, but nothing it takes moves it: a transport
        that no longer delivers), is no longer waited for: a recorder never holds the sim for ever.
        """
        for name, (reaches, heard) in list(self.recorders.items()):
            if now - heard > self.timeout:
                self._drop(name)
                self._warn(f'{name}: silent for {self.timeout} s, no longer waited for (at '
                           f't = {t:.2f} s)')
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
