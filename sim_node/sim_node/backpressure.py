"""Recorder back-pressure: a lock-step sim does not run more than ``lead`` sim seconds ahead of
the slowest recorder that reports how far its bag reaches (swarmlift_ros.diagnostics), so a slow
recorder slows the run instead of building a backlog that a SIGKILL would lose. A recorder
silent for ``timeout`` wall seconds is no longer waited for. Pure (no rclpy).
"""

from __future__ import annotations

from collections.abc import Callable


def effective_lead(lead: float, pacing_periods: list[float]) -> float:
    """The lead actually used: a recorder's bag can only reach the newest message of each topic
    it paces on (/clock, /payload/state), so never wait for more than two periods of the
    slowest of them, else it never can. 0 stays 0 (never wait)."""
    return 0.0 if lead <= 0 else max(lead, 2 * max(pacing_periods, default=0.0))


class RecorderPacing:
    def __init__(self, lead: float, timeout: float, say: Callable[[str], None],
                 warn: Callable[[str], None]) -> None:
        self.lead = lead
        self.timeout = timeout
        self._say, self._warn = say, warn
        self.recorders: dict[str, tuple[float, float]] = {}  # name: (reaches, wall heard)

    def heard(self, progress: dict[str, float], now: float) -> None:
        """A /diagnostics message's recorder progress ({name: sim s its bag reaches})."""
        for name, reaches in progress.items():
            if reaches < 0:
                continue  # nothing in its bag yet
            if name not in self.recorders:
                self._say(f'{name}: its bag is waited for (lead {self.lead} s)')
            self.recorders[name] = (reaches, now)

    def behind(self, t: float, now: float) -> bool:
        """Whether a live recorder's bag is more than the lead behind sim time t."""
        for name, (reaches, heard) in list(self.recorders.items()):
            if now - heard > self.timeout:
                del self.recorders[name]
                self._warn(f'{name}: silent for {self.timeout} s, no longer waited for (at '
                           f't = {t:.2f} s)')
            elif t - reaches > self.lead:
                return True
        return False
