"""Take the agents' answers: checks, rejections counted by reason, and the first-publisher lock."""

from __future__ import annotations

import time

from payload_msgs.msg import SimEvent
from sim_node.command_checks import command_problem
from swarmlift_ros import wire


class CommandsMixin:
    """The sim's side of /agent_<k>/cmd: take each answer, or count why it was refused."""

    # --- commands --------------------------------------------------------------------------
    def _reject(self, k: int, reason: str, detail: str) -> None:
        self.get_logger().warn(f'command on /agent_{k + 1}/cmd rejected ({reason}): {detail}',
                               throttle_duration_sec=2.0)
        report = self.rejections.add(k + 1, reason, detail, time.monotonic())
        if report is not None:
            self._event(SimEvent.COMMAND_REJECTED, k + 1, report[1], count=report[0])

    def _cmd_publishers(self, k: int) -> list[bytes]:
        """Return the GIDs of the publishers the graph shows on agent k's command topic."""
        return [bytes(p.endpoint_gid) for p in
                self.cmd_node.get_publishers_info_by_topic(f'/agent_{k + 1}/cmd')]

    def _on_cmd(self, k: int, data: bytes, info: dict) -> None:
        self.taken += 1
        # the seal first: a writer without the key never takes the topic's lock
        if self.sealer is not None and not self.sealer.genuine(f'/agent_{k + 1}/cmd', data):
            self._reject(k, 'unauthenticated', 'a command not sealed with the run key')
            return
        if not self.locks[k].accept(info.get('publication_sequence_number'),
                                    self._cmd_graph[k], sealed=self.sealer is not None):
            self._reject(k, 'foreign publisher', 'not the first publisher of this topic')
            return
        try:
            msg = self.codec.decode_command(data)
        except wire.Malformed as exc:
            self._reject(k, 'malformed', str(exc))
            return
        if msg.run != self.run_id:
            self._reject(k, 'another run', f'run {msg.run:x}, this is {self.run_id:x}')
            return
        w = self.world
        if msg.tick <= self.answered[k]:
            if msg.tick == self.answered[k] and data == self.last_cmd[k]:
                return   # the agent sent its answer again (a state sent again: RESEND)
            self._reject(k, 'replayed', f'tick {msg.tick} after tick {self.answered[k]}')
            return
        problem = command_problem(msg, k + 1, self.cfg.max_force,
                                  w.tick if self.cfg.lockstep else None)
        if problem is not None:
            if problem[0] == 'stale tick' and self.sealer is not None:
                # sealed, this run's, from the locked writer: the agent's own late answer (a
                # restarted one answers the states it finds queued), dropped but no attack
                self.late_answers += 1
                return
            self._reject(k, *problem)
            return
        self.cmd[k] = msg.force
        self.answered[k] = msg.tick
        self.last_cmd[k] = data
        self.fresh += msg.tick == w.tick
        self.centres[k] = msg.centre
        self.last_heard[k] = time.monotonic()
        if self.stages:
            self.stages.mark('check')
        if w.lost[k]:
            w.lost[k] = False
            self._event(SimEvent.AGENT_RECOVERED, k + 1, f'agent {k + 1} answers again')
