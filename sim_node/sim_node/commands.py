"""Guard the agents' commands: the seal, the first-publisher lock, the checks, the rejections.

The guard owns what it needs to judge a command and what it counts of those it refuses; the
exchange (sim_node.exchange) hands it each command that comes with the little it knows of
that agent (the tick it answered last, and those bytes), and takes only what it passes.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from payload_msgs.msg import SimEvent
from sim_node.command_checks import Rejections, SenderLock, command_problem
from swarmlift_ros import wire

# what the guard tells the sim to say on /sim/events: (kind, agent, detail, count)
Report = Callable[..., None]


class CommandGuard:
    """Decide which command of agent k is taken; count and report the rest by reason."""

    def __init__(self, graph_node, logger, n: int, codec, run_id: int, sealer,
                 max_force: float, lockstep: bool, report: Report) -> None:
        self._graph_node = graph_node   # the node whose graph the locks ask
        self._log = logger
        self._codec, self._run_id, self._sealer = codec, run_id, sealer
        self._max_force, self._lockstep = max_force, lockstep
        self._report = report
        self.locks = [SenderLock() for _ in range(n)]
        self._graph = [lambda k=k: self._publishers(k) for k in range(n)]
        self.rejections = Rejections()
        self.late_answers = 0   # genuine answers to a tick already past (not rejections)

    def check(self, k: int, data: bytes, info: dict, answered: int, last: bytes,
              tick: int) -> wire.Command | None:
        """Return agent k's command to take, or None (refused and counted, or a repeat).

        ``answered`` and ``last``: the tick agent k answered last and those bytes; ``tick``:
        the sim's current tick.
        """
        topic = f'/agent_{k + 1}/cmd'
        # the seal first: a writer without the key never takes the topic's lock
        if self._sealer is not None and not self._sealer.genuine(topic, data):
            return self._reject(k, 'unauthenticated', 'a command not sealed with the run key')
        if not self.locks[k].accept(info.get('publication_sequence_number'), self._graph[k],
                                    sealed=self._sealer is not None):
            return self._reject(k, 'foreign publisher', 'not the first publisher of this topic')
        try:
            msg = self._codec.decode_command(data)
        except wire.Malformed as exc:
            return self._reject(k, 'malformed', str(exc))
        if msg.run != self._run_id:
            return self._reject(k, 'another run', f'run {msg.run:x}, this is {self._run_id:x}')
        if msg.tick <= answered:
            if msg.tick == answered and data == last:
                return None   # the agent sent its answer again (a state sent again: RESEND)
            return self._reject(k, 'replayed', f'tick {msg.tick} after tick {answered}')
        problem = command_problem(msg, k + 1, self._max_force,
                                  tick if self._lockstep else None)
        if problem is not None:
            if problem[0] == 'stale tick' and self._sealer is not None:
                # sealed, this run's, from the locked writer: the agent's own late answer (a
                # restarted one answers the states it finds queued), dropped but no attack
                self.late_answers += 1
                return None
            return self._reject(k, *problem)
        return msg

    def release(self, k: int) -> None:
        """Free agent k's topic for the next writer: it was declared lost."""
        self.locks[k].release(self._graph[k])

    def flush(self) -> None:
        """Report every rejection not reported yet (the mission's end)."""
        for agent, count, detail in self.rejections.flush():
            self._report(SimEvent.COMMAND_REJECTED, agent, detail, count=count)

    def _publishers(self, k: int) -> list[bytes]:
        """Return the GIDs of the publishers the graph shows on agent k's command topic."""
        return [bytes(p.endpoint_gid) for p in
                self._graph_node.get_publishers_info_by_topic(f'/agent_{k + 1}/cmd')]

    def _reject(self, k: int, reason: str, detail: str) -> None:
        self._log.warn(f'command on /agent_{k + 1}/cmd rejected ({reason}): {detail}',
                       throttle_duration_sec=2.0)
        report = self.rejections.add(k + 1, reason, detail, time.monotonic())
        if report is not None:
            self._report(SimEvent.COMMAND_REJECTED, k + 1, report[1], count=report[0])
