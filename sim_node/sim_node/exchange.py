"""The tick's exchange with the agents: states out, answers in, and the waits between.

Lock-step: the sim waits until every live agent answered the current tick, sending a state
again to an agent that has not answered within RESEND, and declares an agent silent for
``loss_timeout`` wall seconds lost. Time in which the sim itself did not run (stopped, or
starved on a busy machine) is nobody's silence. Real time: the sim takes commands until the
wall clock reaches the next tick.

The exchange owns what the sim knows of every agent between two ticks (its last command and
the tick it answered, its p(t), when it was last heard, what it was sent); the command guard
(sim_node.commands) judges each command before the exchange takes it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from payload_msgs.msg import AgentState, SimEvent
from swarmlift_ros import qos

# wall s of one executor wait while the sim waits for answers (the loss timeout's resolution)
WAIT_STEP = 0.02
# wall s between two looks at the answers beyond which the sim itself was not running: the gap
# is not counted towards any agent's loss timeout
NOT_RUNNING = 0.1
AFTER_NOT_RUNNING = 1.0  # wall s at least, after such a gap, before anyone is declared lost
RESEND = 0.2       # wall s without an agent's answer after which its state is sent again


class Exchange:
    """Send the agents their states, take their answers, and wait for them."""

    def __init__(self, node, world, sc, cfg, codec, guard, pacing, report: Callable[..., None],
                 stages) -> None:
        self.world, self.sc, self.cfg = world, sc, cfg
        self._codec, self._guard, self._pacing = codec, guard, pacing
        self._report, self.stages = report, stages
        self._seal = None if node.sealer is None else node.sealer.seal
        n = world.n
        self.writers = [node.create_publisher(AgentState, f'/agent_{k + 1}/state',
                                              qos.STATE_WRITER) for k in range(n)]
        self.topics = [pub.topic_name for pub in self.writers]
        self.cmd = np.zeros((n, 3))                        # each agent's command, held
        self.answered = np.full(n, -1, dtype=np.int64)     # last tick answered per agent
        self.fresh = 0                                     # good answers to the current tick
        self.waived = np.zeros(n, dtype=bool)              # whose state the link lost
        self.delivered: np.ndarray | None = None           # who got this tick's state (links)
        self.taken = 0                                     # commands taken, good or not
        self.sent: list[bytes] = [b''] * n                 # each agent's state, as sent
        self.last_cmd: list[bytes] = [b''] * n             # each agent's answer, as taken
        self.resent = 0                                    # states sent again (RESEND)
        self.last_heard = np.full(n, time.monotonic())     # wall time of the last good command
        self.centres = np.tile(sc.mission.start_centre, (n, 1))   # each agent's p(t)
        self._looked = np.inf   # wall time of the last look at the answers (none yet)
        self._spin: Callable[[float], object] | None = None
        self._poll: Callable[[], int] | None = None

    def wait_with(self, spin: Callable[[float], object], poll: Callable[[], int] | None) -> None:
        """Take the commands with ``spin(timeout)`` (and ``poll()``, without a wait, if any)."""
        self._spin, self._poll = spin, poll

    def start(self, wall0: float) -> None:
        """Count every agent heard at ``wall0``, the mission's start."""
        self.last_heard[:] = wall0

    # --- answers in -----------------------------------------------------------------------
    def on_command(self, k: int, data: bytes, info: dict) -> None:
        """Take agent k's command, if the guard passes it (the subscription's callback)."""
        self.taken += 1
        w = self.world
        msg = self._guard.check(k, data, info, int(self.answered[k]), self.last_cmd[k],
                                w.tick)
        if msg is None:
            return
        self.cmd[k] = msg.force
        self.answered[k] = msg.tick
        self.last_cmd[k] = data
        self.fresh += msg.tick == w.tick
        self.centres[k] = msg.centre
        self.last_heard[k] = time.monotonic()
        self.stages.mark('check')
        if w.lost[k]:
            w.recover(k)
            self._report(SimEvent.AGENT_RECOVERED, k + 1, f'agent {k + 1} answers again')

    def applied(self) -> tuple[np.ndarray, np.ndarray | None]:
        """Return the commands the vehicles take this step, and whose (None: every live one).

        With links, a vehicle takes only an answer to what was sent this tick.
        """
        got, w = self.delivered, self.world
        return self.cmd, None if got is None else got & ~w.lost & (self.answered == w.tick)

    def stepped(self) -> None:
        """Start counting the answers of a new tick."""
        self.fresh = 0

    def _declare_lost(self, k: int) -> None:
        self.world.lose(k)
        self._guard.release(k)
        self.cmd[k] = 0.0
        self._report(SimEvent.AGENT_LOST, k + 1,
                     f'agent {k + 1} lost (silent for {self.cfg.loss_timeout} s)')

    # --- states out -----------------------------------------------------------------------
    def publish_states(self) -> None:
        """Send every agent its state of this tick (those the link does not lose)."""
        w, stages = self.world, self.stages
        out, got = w.outgoing()   # estimates and link drops, as the in-process run has them
        seen = out.seen
        states = self._codec.states(w.tick, out.tick * self.sc.control_period, out.r, out.v,
                                    seen.neighbours, seen.obstacles, got, out.measured)
        # an agent whose state the link lost gets nothing and sends nothing: not waited for
        self.delivered = got
        if got is not None:
            np.logical_not(got, out=self.waived)
        stages.mark('sense')
        seal, sent = self._seal, self.sent
        for k, (pub, topic, data) in enumerate(zip(self.writers, self.topics, states,
                                                   strict=True)):
            if got is not None and not got[k]:
                continue
            stages.mark('encode')
            if seal is not None:
                data = seal(topic, data)
            stages.mark('seal')
            pub.publish(data)
            sent[k] = data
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
            self.writers[k].publish(self.sent[k])
            self.resent += 1

    # --- the waits ------------------------------------------------------------------------
    def await_answers(self, first: bool) -> None:
        """Lock-step: until every live agent answered this tick, or the loss timeout."""
        w = self.world
        timeout = self.cfg.startup_timeout if first else self.cfg.loss_timeout
        last = time.monotonic()
        deadline = last + timeout
        if last - self._looked > NOT_RUNNING:
            # the sim itself did not run since its last look at the answers (stopped, or
            # starved, while it published or stepped: with the fast tick path that is half of
            # its time): nobody's silence
            deadline = _after_a_pause(last, timeout)
        live = w.n - int(w.lost.sum()) if self.delivered is None else \
            int((~w.lost & ~self.waived).sum())
        resend_at = last + RESEND
        while True:
            # counting good answers lets the exact check (an array scan) wait until it can
            # succeed
            if self.fresh >= live and not self._unanswered().any():
                if not self._pacing.recorders or \
                        not self._pacing.behind(w.t, time.monotonic()):
                    break
            else:
                now = time.monotonic()
                if now - last > NOT_RUNNING:
                    # this process did not run meanwhile (stopped, or starved on a busy
                    # machine): that time is nobody's silence, and an answer sent meanwhile
                    # may need the middleware's repair, which takes its heartbeats
                    deadline = max(deadline + now - last - WAIT_STEP,
                                   _after_a_pause(now, timeout))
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
                self._spin(WAIT_STEP)
        if w.lost.any():  # answers of recovering agents that arrived with the others
            self._spin(0.0)
        self._looked = time.monotonic()

    def _drain(self) -> int:
        """Take every command that waits already (no waiting); how many were taken."""
        before = self.taken
        for _ in range(4 * self.world.n + 4):
            seen = self.taken
            self._spin(0.0)
            if self.taken == seen:
                break
        return self.taken - before

    def await_pace(self, wall0: float) -> None:
        """Wait, at a capped speed, until the next tick's sim time is due.

        Lock-step at a capped speed: every answer is in; the next tick goes out no earlier
        than its sim time allows (late commands of recovering agents are taken meanwhile).
        """
        due = wall0 + (self.world.tick + 1) * self.sc.control_period / self.cfg.max_speed
        while (left := due - time.monotonic()) > 0:
            self._spin(min(left, WAIT_STEP))
        self._looked = time.monotonic()  # the pause is the sim's own choice, not a stop

    def await_due(self, wall0: float) -> None:
        """Real time: take commands until the wall clock reaches the next tick."""
        due = wall0 + (self.world.tick + 1) * self.sc.control_period
        while (left := due - time.monotonic()) > 0:
            self._spin(left)
        now = time.monotonic()
        if self._silent(now).any():
            self._drain()   # what waits is taken first (see await_answers)
        for k in np.flatnonzero(self._silent(now)):
            self._declare_lost(int(k))

    def _silent(self, now: float) -> np.ndarray:
        """Return which live agents were not heard for the loss timeout before ``now``."""
        return ~self.world.lost & (now - self.last_heard > self.cfg.loss_timeout)


def _after_a_pause(now: float, timeout: float) -> float:
    """Return the earliest loss deadline after a pause of the sim's own: nobody's silence."""
    return now + max(timeout, AFTER_NOT_RUNNING)
