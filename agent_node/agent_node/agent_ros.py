"""agent_node: one agent of the swarm, one OS process, in namespace agent_<k>.

Subscribes only to its own ``state`` (payload_msgs/AgentState), ``/mission`` (latched) and
``/clock``; publishes only its ``cmd`` (payload_msgs/AgentCommand). The law is the one the
parameter ``law`` names (swarmlift.laws: the paper's by default); this node converts messages,
checks them, and hands the law the same Observation the in-process runner does.

Only the state subscription is waited on, the only per-tick traffic: on the default 'fast'
tick path by swarmlift_ros.waitset (no executor) with the state's bytes decoded and the command
encoded by swarmlift_ros.wire; on the 'typed' path (parameter ``tick_path``) by rclpy's
executor and serialization. ``/mission`` (once per run) and ``/clock`` (rclpy's TimeSource under
use_sim_time, 10 Hz sim time by default) are taken between ticks: every POLL_EVERY ticks, and
every POLL_WAIT until the mission is in.

    ros2 run agent_node agent_node --ros-args -r __ns:=/agent_1 --params-file agent_1.yaml
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import NoReturn

from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message

from agent_node.parameters import declare_parameters, read_settings
from agent_node.polled import PolledGroup
from agent_node.receipt import Receipt
from payload_msgs.msg import AgentCommand, AgentState, MissionGoal
from payload_msgs.msg import Mission as MissionMsg
from swarmlift import goals as goals_mod
from swarmlift import laws
from swarmlift.controller import ControlError
from swarmlift_ros import convert, qos, wire
from swarmlift_ros.process import leave, quiet_logger, run_node, set_scheduling
from swarmlift_ros.tickprofile import stage_clock
from swarmlift_ros.waitset import TickWait

POLL_EVERY = 50   # states between two takes of the polled subscriptions
POLL_WAIT = 0.05  # wall s between two takes while the agent has no mission
# wall s: an agent without a mission that has dropped missions not of this run makes its
# /mission reader anew at most this often (the sim's may have been pushed out by them)
MISSION_RETAKE = 1.0
ACK_WAIT = 2.0    # wall s at most, at the end, for the readers to acknowledge every command
STATE_SILENCE = 2.0  # wall s without a state after which the agent logs that it hears nothing
REPEAT = object()   # what _accept returns for the state last taken, sent again by the sim
GOALS_WAIT = 1.0    # wall s at most a state waits for the goals it says are in force


class AgentNode(qos.LeanNode):
    """One agent: answers each state with the law's command, from local topics only."""

    def __init__(self, **kwargs) -> None:
        # every subscription made without a group, TimeSource's /clock among them (made in
        # Node.__init__), is polled; the state subscription alone is waited on
        self.polled = PolledGroup()
        super().__init__('agent', **kwargs)
        declare_parameters(self)
        settings = read_settings(self)   # checked together; SystemExit naming a bad one
        for f in dataclasses.fields(settings):
            setattr(self, f.name, getattr(settings, f.name))
        self.codec = wire.CODECS[self.tick_path]()
        self.receipt = Receipt(self.control_period)
        self.controller: laws.Law | None = None
        self.law_failures = 0
        self.rejected = 0
        self.rejected_by_reason: dict[str, int] = {}
        self.run = 0                         # the id of the run whose mission this agent flies
        self.answered = 0
        self.superseded = 0   # valid states not answered: a newer one had come with them
        self.held: tuple[int, bytes] | None = None  # the newest state before the mission
        self.stages = stage_clock()   # SWARMLIFT_TICK_PROFILE: CPU per stage of the tick
        self.last_state = time.monotonic()   # wall time of the last state taken
        self.last_tick = -1
        self.last_data = b''   # the bytes of the last state accepted
        self.answered_tick, self.last_cmd = -1, b''   # the last answer, as sent
        self.silent = False
        self._pub = self.create_publisher(AgentCommand, 'cmd', qos.COMMAND_WRITER)
        # raw: a sealed message is checked on the bytes that came, then deserialized
        self.missions_dropped = 0   # missions not of this run since the reader was made
        self._make_mission_reader()
        # goals by (run, seq) as they came: before the mission, the run is not known yet
        self.goals: dict[tuple[int, int], goals_mod.Goal] = {}
        self.given = 0   # the goals handed to the law, in order (1..given)
        self.goals_sub = self.create_subscription(MissionGoal, '/mission/goals',
                                                  self._on_goal, qos.GOALS, raw=True)
        self.state_sub = self.create_subscription(
            AgentState, 'state', self._on_state, qos.STATE,
            callback_group=self.default_callback_group, raw=True)
        self.state_topic, self.cmd_topic = self.state_sub.topic_name, self._pub.topic_name
        self.wait: TickWait | SingleThreadedExecutor | None = None   # made by fly
        self.get_logger().info(f'agent {self.agent_id} up in {self.get_namespace()}')

    # --- start to end -----------------------------------------------------------------------
    def fly(self) -> int:
        """Answer states until the context ends; return 0 (a signal ends it in run_node)."""
        if self.tick_path == 'fast':   # only the state is waited on (see the module's doc)
            self.wait = TickWait(self.context, [(self.state_sub, self._on_states)],
                                 self.stages, batch=True)
        else:
            self.wait = SingleThreadedExecutor(context=self.context)
            self.wait.add_node(self)
        # every thread of the process, the middleware's too (those it starts later inherit it)
        set_scheduling(self.scheduling)
        while self.context.ok():
            if self.controller is None:  # until the mission is in: wake up to take it
                self.wait.spin_once(timeout_sec=POLL_WAIT)
                self.poll()
                self.answer_held()
                self.retake_mission()
            else:  # then only a state wakes the agent (which polls every POLL_EVERY ticks),
                # or a silence of STATE_SILENCE, which it says in its log once
                self.wait.spin_once(timeout_sec=STATE_SILENCE)
                self.check_silence()
        return 0

    def finish(self) -> None:
        """Say what it dropped and took, and wait for its last commands' acknowledgements.

        What a slow reader (a recorder on a busy machine) has not acknowledged yet goes away
        with the writer (the sim waits for its own readers' acks before it ends, so this is a
        second line; after a signal the context may be gone already).
        """
        self.report()
        try:
            self._pub.wait_for_all_acked(Duration(seconds=ACK_WAIT))
        except Exception:  # noqa: BLE001 - an invalid context: nothing left to wait for
            pass

    def close(self) -> None:
        """Destroy the wait and the node (an error on the way out)."""
        if isinstance(self.wait, TickWait):
            self.wait.destroy()
        self.destroy_node()

    def create_subscription(self, *args, **kwargs):
        """Create a subscription, polled between ticks unless given a callback group."""
        if kwargs.get('callback_group') is None:
            kwargs['callback_group'] = self.polled
        return super().create_subscription(*args, **kwargs)

    def poll(self) -> int:
        """Take what waits on /mission and /clock."""
        return self.polled.poll(self.subscriptions)

    def _make_mission_reader(self) -> None:
        self.mission_sub = self.create_subscription(MissionMsg, '/mission', self._on_mission,
                                                    qos.MISSION_READER, raw=True)
        self.mission_reader_made, self.missions_dropped = time.monotonic(), 0

    def retake_mission(self) -> bool:
        """Make the /mission reader anew once foreign missions may have pushed the sim's out.

        Before the mission is in: once missions not of this run have come (an intruder's, a
        replayed bag's) and MISSION_RETAKE has passed, make the /mission reader anew. More of
        them than the reader keeps, between two takes, push the sim's out for good; a new
        reader gets every writer's latched mission again, the sim's among them.
        """
        if (self.controller is not None or not self.missions_dropped
                or time.monotonic() - self.mission_reader_made < MISSION_RETAKE):
            return False
        self.get_logger().warn(f'no mission yet and {self.missions_dropped} not of this run '
                               'dropped: taking the latched missions again')
        self.destroy_subscription(self.mission_sub)
        self._make_mission_reader()
        return True

    def _on_mission(self, data: bytes) -> None:
        if self.sealer is not None and not self.sealer.genuine('/mission', data):
            self.missions_dropped += 1
            self._reject('unauthenticated', 'a mission not sealed with the run key')
            return
        msg = deserialize_message(data, MissionMsg)
        if self.controller is not None and msg.seal.run == self.run:
            return  # the same mission again (a writer that matched anew)
        if self.controller is not None and not self.silent:
            # the sim of this run still sends: a mission of another run is a replay
            self._reject('another run', f'a mission of run {msg.seal.run:x} while run '
                         f'{self.run:x} is live')
            return
        try:
            mission = convert.mission_from_msg(msg)
        except ControlError as exc:
            self.missions_dropped += 1
            self.get_logger().error(f'mission rejected: {exc}')
            return
        self.run, self.last_tick = msg.seal.run, -1
        # A restarted agent rebuilds p(t) from the mission start on its first state (Eq. 65).
        try:
            self.controller = laws.make(self.law, laws.LawSetup(
                self.agent_id, self.params, mission, self.control_period, self.anchor,
                self.law_params, self.formation))
        except (laws.LawError, ControlError) as exc:
            self.missions_dropped += 1
            self.get_logger().error(f'law not made: {exc}')
            return
        self.get_logger().info(f'mission: goal {mission.goal.tolist()}, azimuth '
                               f'{math.degrees(mission.azimuth):.1f} deg, elevation '
                               f'{math.degrees(mission.elevation):.1f} deg, n {mission.n}')
        self.given = 0
        self._give_goals()   # those that came before the mission

    def _on_goal(self, data: bytes) -> None:
        """Keep a goal of this run; hand the law every goal it has, in order."""
        if self.sealer is not None and not self.sealer.genuine('/mission/goals', data):
            self._reject('unauthenticated', 'a goal not sealed with the run key')
            return
        msg = deserialize_message(data, MissionGoal)
        if self.run and msg.seal.run != self.run:
            self._reject('another run', f'a goal of run {msg.seal.run:x}')
            return
        if len(self.goals) >= qos.MAX_GOALS:
            self._reject('too many goals', f'{len(self.goals)} kept already')
            return
        self.goals[msg.seal.run, msg.seq] = goals_mod.Goal.of_flat(
            msg.seq, msg.tick, msg.stops, msg.stop_count, msg.set_down, msg.cancel)
        self._give_goals()

    def _give_goals(self) -> None:
        """Hand the law the goals that follow the last given, while there is no gap."""
        if self.controller is None:
            return
        while (self.run, self.given + 1) in self.goals:
            g = self.goals[self.run, self.given + 1]
            try:
                self.controller.goal(g)
            except laws.LawError as exc:
                self.get_logger().error(f'goal {g.seq} not taken: {exc}')
            self.given += 1
            self.get_logger().info(f'goal {g.seq} from tick {g.tick}: ' + (
                'hold' if g.cancel else f'to {list(g.stops[-1][0])}'))

    def _await_goals(self, wanted: int) -> bool:
        """Wait, polling, until the law has ``wanted`` goals; False if they do not come."""
        deadline = time.monotonic() + GOALS_WAIT
        while self.given < wanted and self.context.ok():
            self.poll()
            if self.given >= wanted or time.monotonic() > deadline:
                break
            time.sleep(0.002)
        return self.given >= wanted

    def _await_match(self) -> None:
        """Wait, before the first command, until the cmd publisher matched its readers.

        It waits for cmd_subscribers readers (a restarted agent does the same; the sim waits for
        its first answer).
        """
        start = time.monotonic()
        while self._pub.get_subscription_count() < self.cmd_subscribers:
            if time.monotonic() - start >= self.match_timeout:
                self.get_logger().warn(
                    f'cmd matched {self._pub.get_subscription_count()} of '
                    f'{self.cmd_subscribers} readers after {self.match_timeout} s; answering')
                return
            time.sleep(0.005)
        waited = time.monotonic() - start
        if waited > 0.05:
            self.get_logger().info(f'first command held {waited:.2f} s until cmd matched '
                                   f'{self.cmd_subscribers} readers')

    def check_silence(self) -> None:
        """Log once when no state came for STATE_SILENCE, and again when states come back.

        Log once when no state came for STATE_SILENCE (a sim that ended or is gone, or a
        link that broke), and again when states come back.
        """
        quiet = time.monotonic() - self.last_state
        if quiet >= STATE_SILENCE and not self.silent:
            self.silent = True
            self.get_logger().warn(f'no state for {quiet:.1f} s (last tick {self.last_tick})')

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected += 1
        self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1
        self.get_logger().warn(f'dropped ({self.rejected} so far: {self.rejected_by_reason}): '
                               f'{reason}: {detail}', throttle_duration_sec=2.0)

    def _on_state(self, data: bytes) -> None:
        """One state (the typed tick path's callback): checked, then answered."""
        msg = self._accept(data)
        if msg is REPEAT:
            self._answer_again()
        elif msg is not None:
            self._answer(msg)

    def _on_states(self, batch) -> None:
        """Check the states that waited, and answer the newest valid one.

        The states that waited (the fast tick path): each checked (what fails is counted as
        dropped), the newest valid one answered. A lost agent's states queue up while the sim
        no longer waits for it: answering them oldest first, it would answer stale ticks for
        ever; an intruder's message after the sim's must not stand in for it either.
        """
        newest, again = None, False
        for data, _ in batch:
            msg = self._accept(data)
            if msg is REPEAT:
                again = True
            elif msg is not None:
                self.superseded += newest is not None
                newest = msg
        if newest is not None:
            self._answer(newest)
        elif again:
            self._answer_again()

    def _accept(self, data: bytes):
        """Return the state if it is to be answered, REPEAT if it came again, else None.

        REPEAT: the state last taken, sent again; None: a state not to be answered, counted as
        dropped.
        """
        if self.sealer is not None and not self.sealer.genuine(self.state_topic, data):
            self._reject('unauthenticated', 'a state not sealed with the run key')
            return None
        try:
            msg = self.codec.decode_state(data)
        except wire.Malformed as exc:
            self._reject('malformed', str(exc))
            return None
        stages = self.stages
        stages.mark('check')
        if self.controller is None or msg.tick % POLL_EVERY == 0:
            self.poll()
            stages.mark('poll')
        if msg.agent_id != self.agent_id:
            self._reject('wrong agent id', f'agent_id {msg.agent_id}, expected '
                         f'{self.agent_id}')
            return None
        if self.controller is None:
            # a state before the mission (over a network the two topics need not arrive in
            # order): the newest one is held, and answered once the mission is in
            if self.held is not None and self.held[0] != msg.tick:   # (not a resend of it)
                self._reject('no mission', 'no mission received yet')
            self.held = (msg.tick, data)
            return None
        if msg.run != self.run:
            self._reject('another run', f'a state of run {msg.run:x}, flying run '
                         f'{self.run:x}')
            return None
        if msg.goals > self.given and not self._await_goals(msg.goals):
            # not answered: the sim sends it again (RESEND), by when the goals may be in
            self._reject('goals missing', f'tick {msg.tick} has {msg.goals} goals in force, '
                         f'{self.given} came')
            return None
        if msg.tick <= self.last_tick:
            if msg.tick == self.last_tick and data == self.last_data:
                return REPEAT
            self._reject('replayed', f'tick {msg.tick} after tick {self.last_tick}')
            return None
        self.last_state = time.monotonic()
        if self.silent:
            self.silent = False
            self.get_logger().info(f'states again (tick {msg.tick}, last {self.last_tick})')
        self.last_tick, self.last_data = msg.tick, data
        self.receipt.took(msg.tick, msg.t)
        return msg

    def answer_held(self) -> None:
        """Answer the state that came before the mission, once the mission is in."""
        if self.held is not None and self.controller is not None:
            (_, data), self.held = self.held, None
            self._on_states([(data, None)])

    def _answer_again(self) -> None:
        """Send the last answer again, if there was one: the sim sent its state again.

        The sim sends a state again (sim_node.exchange.RESEND) when the answer may have been
        lost (a flooded reader keeps the last 10): the same bytes go again.
        """
        if self.answered_tick == self.last_tick:
            self._pub.publish(self.last_cmd)

    def report(self) -> None:
        """Log, on the way out, what was dropped, what the link delivered, the CPU by stage."""
        log = quiet_logger(self)   # after a signal the context is gone, and /rosout with it
        if self.rejected:
            log.warn(f'{self.rejected} messages dropped in all: {self.rejected_by_reason}')
        if self.stages:
            log.info(self.stages.line())
        log.info(self.receipt.line())
        if self.superseded:
            log.info(f'{self.superseded} states superseded by a newer one before they were '
                     'answered')

    def _answer(self, msg: wire.State) -> None:
        stages = self.stages
        try:   # the paper's law checks that every input is finite
            u, failed = laws.command(self.controller, laws.Observation(
                msg.t, msg.position, msg.velocity, msg.neighbours, msg.obstacles,
                msg.tick * self.control_period))
        except ControlError as exc:
            self._reject('bad state', str(exc))
            return
        if failed is not None:   # no command: the sim declares this agent lost
            self.law_failures += 1
            self.get_logger().error(f'law {self.law} {failed} at tick {msg.tick} (t = '
                                    f'{msg.t:.2f} s); no command sent ({self.law_failures} '
                                    'so far)', throttle_duration_sec=2.0)
            return
        stages.mark('law')
        cmd = self.codec.command(self.agent_id, msg.tick, msg.sec, msg.nanosec, u,
                                 self.controller.centre, self.run)
        if not self.answered:
            self._await_match()
        if self.sealer is not None:
            cmd = self.sealer.seal(self.cmd_topic, cmd)
        stages.mark('encode+seal')
        self._pub.publish(cmd)
        self.answered_tick, self.last_cmd = msg.tick, cmd
        self.answered += 1
        stages.mark('publish')
        stages.ticks += 1


def run(args=None) -> int:
    """Run the agent until a signal stops it (130), or its context ends (0).

    Its DDS participant is left as it is (``main`` and swarmlift_bringup.by_hand end the process
    with process.leave); only an error on its way out tears the node down, so that its traceback
    is printed.
    """
    return run_node('agent_node', args, AgentNode, AgentNode.fly, on_exit=AgentNode.finish,
                    teardown=AgentNode.close)


def main(args=None) -> NoReturn:
    """Run the agent_node executable: ``run``, then end the process (process.leave)."""
    leave(run(args))


if __name__ == '__main__':
    main()
