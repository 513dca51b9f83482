"""The tick's exchange with the agents: states out, answers in, and the waits between.

Lock-step: the sim waits until every live agent answered the current tick, sending a state
again to an agent that has not answered within RESEND, and declares an agent silent for
``loss_timeout`` wall seconds lost. Time in which the sim itself did not run (stopped, or
starved on a busy machine) is nobody's silence. Real time: the sim takes commands until the
wall clock reaches the next tick.
"""

from __future__ import annotations

import time

import numpy as np

from payload_msgs.msg import SimEvent

# wall s of one executor wait while the sim waits for answers (the loss timeout's resolution)
WAIT_STEP = 0.02
# wall s between two looks at the answers beyond which the sim itself was not running: the gap
# is not counted towards any agent's loss timeout
NOT_RUNNING = 0.1
AFTER_NOT_RUNNING = 1.0  # wall s at least, after such a gap, before anyone is declared lost
RESEND = 0.2       # wall s without an agent's answer after which its state is sent again

class ExchangeMixin:
    """Send the agents their states and wait for their answers (a mixin of SimNode)."""

    def _declare_lost(self, k: int) -> None:
        self.world.lost[k] = True
        self.locks[k].release(self._cmd_graph[k])
        self.cmd[k] = 0.0
        self._event(SimEvent.AGENT_LOST, k + 1,
                    f'agent {k + 1} lost (silent for {self.cfg.loss_timeout} s)')

    def _publish_states(self) -> None:
        w = self.world
        out, got = w.outgoing()   # estimates and link drops, as the in-process run has them
        seen = out.seen
        states = self.codec.states(w.tick, out.tick * self.sc.control_period, out.r, out.v,
                                   seen.neighbours, seen.obstacles, got)
        # an agent whose state the link lost gets nothing and sends nothing: not waited for
        self.delivered = got
        if got is not None:
            np.logical_not(got, out=self.waived)
        stages = self.stages
        if stages:
            stages.mark('sense')
        seal = None if self.sealer is None else self.sealer.seal
        sent = self.sent
        for k, (pub, topic, data) in enumerate(zip(self.pub_state, self.state_topics, states,
                                                   strict=True)):
            if got is not None and not got[k]:
                continue
            if stages:
                stages.mark('encode')
            if seal is not None:
                data = seal(topic, data)
            if stages:
                stages.mark('seal')
            pub.publish(data)
            sent[k] = data
            if stages:
                stages.mark('publish')

    def _unanswered(self) -> np.ndarray:
        """Return which agents the sim still waits for at this tick: live, sent, silent."""
        w = self.world
        waiting = ~w.lost & (self.answered != w.tick)
        if self.delivered is not None:
            waiting &= ~self.waived
        return waiting

    def _resend(self) -> None:
        """Send the current tick's state again to every live agent that has not answered it.

        A reader keeps the last 10 states and anyone on the network can flood it, pushing the
        state the sim waits for out of its queue (a flood of commands can push out the answer
        the same way). An agent that answered the state already sends its answer again; the
        sim ignores an answer it has taken.
        """
        for k in np.flatnonzero(self._unanswered()):
            self.pub_state[k].publish(self.sent[k])
            self.resent += 1

    def _await_answers(self, first: bool) -> None:
        """Lock-step: until every live agent answered this tick, or the loss timeout."""
        w = self.world
        timeout = self.cfg.startup_timeout if first else self.cfg.loss_timeout
        last = time.monotonic()
        deadline = last + timeout
        if last - self._looked > NOT_RUNNING:
            # the sim itself did not run since its last look at the answers (stopped, or
            # starved, while it published or stepped: with the fast tick path that is half of
            # its time): as below, nobody's silence
            deadline = last + max(timeout, AFTER_NOT_RUNNING)
        live = w.n - int(w.lost.sum()) if self.delivered is None else \
            int((~w.lost & ~self.waived).sum())
        resend_at = last + RESEND
        while True:
            # counting good answers lets the exact check (an array scan) wait until it can
            # succeed
            if self.fresh >= live and not self._unanswered().any():
                if not self.pacing.recorders or \
                        not self.pacing.behind(w.t, time.monotonic()):
                    break
            else:
                now = time.monotonic()
                if now - last > NOT_RUNNING:
                    # this process did not run meanwhile (stopped, or starved on a busy
                    # machine): that time is nobody's silence, and an answer sent meanwhile
                    # may need the middleware's repair, which takes its heartbeats
                    deadline = max(deadline + now - last - WAIT_STEP,
                                   now + max(timeout, AFTER_NOT_RUNNING))
                last = now
                if now >= resend_at:
                    self._resend()
                    resend_at = now + RESEND
                if now >= deadline:
                    # answers that came while this process was not running are taken before
                    # anyone is declared silent
                    if self._drain():
                        continue
                    for k in np.flatnonzero(self._unanswered()):
                        self._declare_lost(int(k))
                    break
            # what came while the sim worked is taken without a wait (fast tick path); one
            # timeout for every wait: the typed path's executor then keeps its generator of
            # ready work from one call to the next instead of building a new wait set
            if self._poll is None or not self._poll():
                self.command_executor.spin_once(timeout_sec=WAIT_STEP)
        if w.lost.any():  # answers of recovering agents that arrived with the others
            self.command_executor.spin_once(timeout_sec=0.0)
        self._looked = time.monotonic()

    def _drain(self) -> int:
        """Take every command that waits already (no waiting); how many were taken."""
        before = self.taken
        for _ in range(4 * self.world.n + 4):
            seen = self.taken
            self.command_executor.spin_once(timeout_sec=0.0)
            if self.taken == seen:
                break
        return self.taken - before

    def _await_pace(self, wall0: float) -> None:
        """Wait, at a capped speed, until the next tick's sim time is due.

        Lock-step at a capped speed: every answer is in; the next tick goes out no earlier
        than its sim time allows (late commands of recovering agents are taken meanwhile).
        """
        due = wall0 + (self.world.tick + 1) * self.sc.control_period / self.cfg.max_speed
        while (left := due - time.monotonic()) > 0:
            self.command_executor.spin_once(timeout_sec=min(left, WAIT_STEP))
        self._looked = time.monotonic()  # the pause is the sim's own choice, not a stop

    def _await_due(self, wall0: float) -> None:
        """Real time: take commands until the wall clock reaches the next tick."""
        w = self.world
        due = wall0 + (w.tick + 1) * self.sc.control_period
        while True:
            left = due - time.monotonic()
            if left <= 0:
                break
            self.command_executor.spin_once(timeout_sec=left)
        now = time.monotonic()
        if (~w.lost & (now - self.last_heard > self.cfg.loss_timeout)).any():
            self._drain()   # what waits is taken first (see _await_answers)
        for k in np.flatnonzero(~w.lost & (now - self.last_heard > self.cfg.loss_timeout)):
            self._declare_lost(int(k))
