"""Check the agents' commands: which are sane, whose they are, and count what is rejected.

Pure (no rclpy): a command is a swarmlift_ros.wire.Command (or anything with its fields);
the graph is a callable that returns the publishers' GIDs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

# wall s between two rejection reports of one agent (each carries the count it stands for)
REPORT_EVERY = 1.0
# the GIDs of the publishers the graph shows on a command topic, asked when needed
Publishers = Callable[[], Iterable[bytes]]


def command_problem(msg, agent_id: int, max_force: float,
                    tick: int | None) -> tuple[str, str] | None:
    """Why a command must be dropped (reason, detail), or None when it is sane."""
    if msg.agent_id != agent_id:
        return 'wrong agent id', f'agent_id {msg.agent_id}, expected {agent_id}'
    fx, fy, fz = msg.force
    if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
        return 'not finite', f'force {[fx, fy, fz]}'
    size = math.sqrt(fx * fx + fy * fy + fz * fz)
    if size > max_force:
        return 'too large', f'|force| {size:.1f} N > {max_force} N'
    if tick is not None and msg.tick != tick:
        return 'stale tick', f'tick {msg.tick}, current {tick}'
    return None


class SenderLock:
    """Locks a command topic to its first publisher.

    rclpy's message info carries no publisher GID here, but it carries the writer's own
    sequence number, which grows by one with every message of that writer. The first command
    locks the topic to its writer's sequence, and to the GID of the only publisher the graph
    shows (the graph can lag behind the first message: then the GID is taken at a later look).
    Afterwards a message must continue the locked sequence (a gap of up to MAX_GAP: a reader
    that fell behind may have lost some), and the locked GID must still be on the graph.
    ``release`` when the agent is lost: the publishers seen then are remembered as stale (a
    killed writer stays on the graph until its lease ends), and the next writer takes the lock.
    """

    MAX_GAP = 1000  # a lagging reader may miss messages of the locked writer (real-time mode)

    def __init__(self) -> None:
        self.locked = False
        self.gid: bytes | None = None
        self.seq: int | None = None
        self._stale: frozenset[bytes] = frozenset()

    def release(self, publishers: Publishers) -> None:
        """Release the lock (the agent was declared lost): the next writer takes it."""
        self._stale = frozenset(publishers())
        self.locked = False
        self.gid = self.seq = None

    def _look(self, publishers: Publishers) -> bool:
        pubs = frozenset(publishers())
        fresh = pubs - self._stale
        if self.gid is None and len(fresh) == 1:
            self.gid = next(iter(fresh))
        return self.gid is None or self.gid in pubs

    def accept(self, seq: int | None, publishers: Publishers, sealed: bool = False) -> bool:
        """Return whether a command (its writer's sequence number) passes the lock.

        ``sealed``: its seal was checked (swarmlift_sandbox.auth), so it is agent K's whoever else
        publishes: the first sealed writer locks the topic even while other (unsealed) writers are
        on it.
        """
        if seq is None:
            return True  # an rmw without sequence numbers: no lock possible
        if not self.locked:
            if not sealed and len(frozenset(publishers()) - self._stale) > 1:
                return False  # who was first is unknown while several new writers publish
            self.locked, self.seq = True, seq
            self._look(publishers)
            return True
        if not 0 < seq - self.seq <= self.MAX_GAP:
            return False
        if not sealed and (self.gid is None or seq % 50 == 0) and not self._look(publishers):
            return False  # the locked writer is gone from the graph (sealed: the sequence
            # and the seal suffice; the graph, asked at every command while an intruder's
            # writer keeps the GID unknown, cost the tick path dearly)
        self.seq = seq
        return True


class Rejections:
    """Count every rejected command by reason, and report each agent's at most so often.

    Every rejected command counted, by reason; reported at most once per agent and
    REPORT_EVERY wall seconds (with the count the report stands for), so that a sender's
    rate never becomes event and bag traffic on the tick path.

    ``add`` returns the report due now (count, detail) or None; ``flush`` the ones left.
    """

    def __init__(self, report_every: float = REPORT_EVERY) -> None:
        self.report_every = report_every
        self.total = 0
        self.by_reason: dict[str, int] = {}
        self._pending: dict[int, tuple[int, str]] = {}   # agent: (count, last detail)
        self._reported_at: dict[int, float] = {}

    def add(self, agent: int, reason: str, detail: str, now: float) -> tuple[int, str] | None:
        """Count one rejection; return what to report now (count and detail), or None."""
        self.total += 1
        self.by_reason[reason] = self.by_reason.get(reason, 0) + 1
        count = self._pending.get(agent, (0, ''))[0] + 1
        self._pending[agent] = (count, f'{reason}: {detail}')
        if now - self._reported_at.get(agent, -math.inf) >= self.report_every:
            self._reported_at[agent] = now
            return self._pending.pop(agent)
        return None

    def flush(self) -> Iterable[tuple[int, int, str]]:
        """(agent, count, detail) of every report not yet made."""
        pending, self._pending = self._pending, {}
        for agent, (count, detail) in sorted(pending.items()):
            yield agent, count, detail

