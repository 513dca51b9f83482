"""sim_node: the central physics node, the only node that knows the whole world.

Steps swarmlift.world (the same object the in-process runner steps) and plays each agent's
sensors: at every control tick it publishes ``/agent_<k>/state`` (own state, neighbours inside
the sensing radius, obstacle points inside the detection radius) and takes the answers on
``/agent_<k>/cmd``. It also publishes ``/clock``, ``/mission`` (transient local),
``/payload/state``, ``/swarm/markers``, ``/sim/events`` and, once per sim second, a
``/diagnostics`` status (sim time, real-time factor, payload error, agents live, commands
rejected) for the launcher's progress line and rqt_robot_monitor.

Lock-step (default): tick j's states go out, the sim waits until every live agent answered tick
j, then integrates one control period. An agent silent for ``loss_timeout`` wall seconds is
declared lost: from then on its input is zero (loss of complete control). A lost agent that
answers again (a restarted process) is taken live again. Real time (``mode: realtime``): the
sim integrates at the wall clock's pace with each agent's latest command.

The per-tick topics go as bytes: on the default 'fast' tick path encoded and decoded by
swarmlift_ros.wire, the commands waited for by swarmlift_ros.waitset (no executor); on the
'typed' path (parameter ``tick_path``) through rclpy's serialization and executor.

    ros2 run sim_node sim_node --ros-args --params-file sim.yaml
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
import time
from typing import NoReturn

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from payload_msgs.msg import AgentCommand, AgentState, PayloadState, SimEvent
from payload_msgs.msg import Mission as MissionMsg
from sim_node.backpressure import RecorderPacing, effective_lead
from sim_node.command_checks import Rejections, SenderLock
from sim_node.commands import CommandsMixin
from sim_node.observers import ObserversMixin
from sim_node.parameters import PARAMETERS
from sim_node.settings import SettingsError, SimSettings
from sim_node.startup import StartupMixin
from swarmlift import files, metrics
from swarmlift.exitcodes import ExitCode
from swarmlift.scenario import ScenarioError
from swarmlift.trajectory import TrajectoryLog, first_live
from swarmlift.world import World
from swarmlift_ros import convert, qos, wire
from swarmlift_ros.process import (
    arm_exit_deadline,
    dump_stacks_on_signal,
    leave,
    overtaken_by_shutdown,
    prepare_node,
    set_scheduling,
    settle_after_signal,
)
from swarmlift_ros.scenarios import load_scenario
from swarmlift_ros.scene import Scene
from swarmlift_ros.tickprofile import stage_clock
from swarmlift_ros.waitset import TickWait
from swarmlift_sandbox import auth
from swarmlift_sandbox.isolation import require_isolated

# wall s of one executor wait while the sim waits for answers (the loss timeout's resolution)
WAIT_STEP = 0.02
# wall s between two looks at the answers beyond which the sim itself was not running: the gap
# is not counted towards any agent's loss timeout
NOT_RUNNING = 0.1
AFTER_NOT_RUNNING = 1.0  # wall s at least, after such a gap, before anyone is declared lost
# wall s at most the sim waits at the end for its readers to acknowledge everything
ACK_WAIT = 3.0
RESEND = 0.2       # wall s without an agent's answer after which its state is sent again


class SimNode(CommandsMixin, ObserversMixin, StartupMixin, Node):
    """The central physics node: steps the world and plays every agent's sensors."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        self._read_settings()
        self._make_tick_state()
        self._open_events()
        self._make_topics()
        self._make_command_wait()
        # every thread of the process, the middleware's too (those it starts later inherit it)
        set_scheduling(self.cfg.scheduling)

    def _read_settings(self) -> None:
        """Declare the parameters, check them together and load the scenario, or exit."""
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        try:
            cfg = self.cfg = SimSettings.from_values(
                {name: self.get_parameter(name).value for name in PARAMETERS})
            self.sc = load_scenario(cfg.scenario)
            self.sealer = auth.sealer_from(cfg.auth_key_file)
        except (SettingsError, ScenarioError, auth.AuthError) as exc:
            raise SystemExit(f'sim_node: {exc}') from None
        sc = self.sc
        self.duration = cfg.duration if cfg.duration > 0 else sc.duration
        self.marker_every = 0 if cfg.marker_rate <= 0 else sc.every(cfg.marker_rate)
        self.clock_every = sc.every(cfg.clock_rate)
        self.payload_every = sc.every(cfg.payload_rate)
        self.diag_every = sc.every(cfg.diagnostics_rate)
        self.listeners_every = sc.every(1.0)            # ticks between two looks
        self._listeners: tuple[int, int] | None = None  # of /payload/state, /swarm/markers
        self.pacing = RecorderPacing(
            effective_lead(cfg.recorder_lead, [self.clock_every * sc.control_period,
                                               self.payload_every * sc.control_period]),
            cfg.recorder_timeout, self.get_logger().info, self.get_logger().warn,
            cfg.recorder_stall)
        self.wall0 = time.monotonic()
        self._looked = math.inf   # wall time of the last look at the answers (none yet)

    def _make_tick_state(self) -> None:
        """Make the world and what the lock step keeps of every agent between ticks."""
        sc, cfg = self.sc, self.cfg
        self.world = World(sc)
        n = self.world.n
        self.scene = Scene(sc, self.world.model.tensions(self.world.x), trail=cfg.trail)
        self.cmd = np.zeros((n, 3))
        self.answered = np.full(n, -1, dtype=np.int64)     # last tick answered per agent
        self.fresh = 0                                     # good answers to the current tick
        self.taken = 0                                     # commands taken, good or not
        self.sent: list[bytes] = [b''] * n                 # each agent's state, as sent
        self.last_cmd: list[bytes] = [b''] * n             # each agent's answer, as taken
        self.resent = 0                                    # states sent again (RESEND)
        self.last_heard = np.full(n, time.monotonic())     # wall time of the last good command
        self.centres = np.tile(sc.mission.start_centre, (n, 1))
        self.locks = [SenderLock() for _ in range(n)]
        self._cmd_graph = [lambda k=k: self._cmd_publishers(k) for k in range(n)]
        self.rejections = Rejections()
        self.late_answers = 0   # genuine answers to a tick already past (not rejections)

    def _open_events(self) -> None:
        """Open the run folder's events.jsonl; a disk that refuses it is said once."""
        cfg = self.cfg
        self.events: list[dict] = []
        self.events_file = None
        self.write_fault: str | None = None   # the first output the disk refused
        if cfg.run_dir is not None:
            try:
                cfg.run_dir.mkdir(parents=True, exist_ok=True)
                self.events_file = open(cfg.run_dir / 'events.jsonl', 'w', buffering=1)
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                self._refused(cfg.run_dir / 'events.jsonl', exc)

    def _make_topics(self) -> None:
        """Create the publishers, the run id and the codec of the tick path."""
        sc, cfg, n = self.sc, self.cfg, self.world.n
        self.pub_clock = self.create_publisher(Clock, '/clock', qos.CLOCK)
        self.pub_mission = self.create_publisher(MissionMsg, '/mission', qos.MISSION)
        self.pub_payload = self.create_publisher(PayloadState, '/payload/state', qos.OBSERVER)
        self.pub_markers = self.create_publisher(MarkerArray, '/swarm/markers', qos.OBSERVER)
        self.pub_events = self.create_publisher(SimEvent, '/sim/events', qos.EVENTS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos.EVENTS)
        self.pub_state = [self.create_publisher(AgentState, f'/agent_{k + 1}/state',
                                                qos.STATE_WRITER)
                          for k in range(n)]
        self.run_id = auth.new_run_id()   # in every state and the mission: a replay guard
        self.codec = wire.CODECS[cfg.tick_path](n, sc.obstacles, self.run_id)
        self.state_topics = [pub.topic_name for pub in self.pub_state]

    def _make_command_wait(self) -> None:
        """Subscribe to every agent's commands, and make the wait of the tick path."""
        cfg, n = self.cfg, self.world.n
        # The command subscriptions live on a lean inner node of their own: the tick loop
        # spins only it, so each wait does not walk the sim node's publishers, their QoS event
        # handlers and its parameter services.
        # (the 'fast' tick path waits on them without an executor: swarmlift_ros.waitset)
        self.cmd_node = qos.LeanNode('sim_commands', context=self.context)
        waited = []
        for k in range(n):
            handler = functools.partial(self._on_cmd, k)
            waited.append((self.cmd_node.create_subscription(
                AgentCommand, f'/agent_{k + 1}/cmd', handler, qos.COMMAND, raw=True), handler))
        self.cmd_subs = [sub for sub, _ in waited]
        if cfg.lockstep and self.pacing.lead > 0:
            waited.append((self.cmd_node.create_subscription(
                DiagnosticArray, '/diagnostics', self._on_diagnostics, qos.EVENTS),
                lambda msg, info: self._on_diagnostics(msg)))
        self.stages = stage_clock()   # SWARMLIFT_TICK_PROFILE: CPU per stage of the tick
        self._poll = None
        if cfg.tick_path == 'fast':
            self.command_executor = TickWait(self.context, waited, self.stages)
            self._poll = self.command_executor.poll
        else:
            self.command_executor = SingleThreadedExecutor(context=self.context)
            self.command_executor.add_node(self.cmd_node)
        self.service_executor = SingleThreadedExecutor(context=self.context)
        self.service_executor.add_node(self)


    def _declare_lost(self, k: int) -> None:
        self.world.lost[k] = True
        self.locks[k].release(self._cmd_graph[k])
        self.cmd[k] = 0.0
        self._event(SimEvent.AGENT_LOST, k + 1,
                    f'agent {k + 1} lost (silent for {self.cfg.loss_timeout} s)')

    def _publish_states(self) -> None:
        w = self.world
        seen = w.sense()
        st = w.view
        states = self.codec.states(w.tick, w.t, st.r_a, st.v_a, seen.neighbours,
                                   seen.obstacles)
        stages = self.stages
        if stages:
            stages.mark('sense')
        seal = None if self.sealer is None else self.sealer.seal
        sent = self.sent
        for k, (pub, topic, data) in enumerate(zip(self.pub_state, self.state_topics, states,
                                                   strict=True)):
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

    def _resend(self) -> None:
        """Send the current tick's state again to every live agent that has not answered it.

        A reader keeps the last 10 states and anyone on the network can flood it, pushing the
        state the sim waits for out of its queue (a flood of commands can push out the answer
        the same way). An agent that answered the state already sends its answer again; the
        sim ignores an answer it has taken.
        """
        w = self.world
        for k in np.flatnonzero(~w.lost & (self.answered != w.tick)):
            self.pub_state[k].publish(self.sent[k])
            self.resent += 1


    # --- the loop ---------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the mission to its end; return the exit code."""
        w, sc = self.world, self.sc
        ticks = sc.ticks_in(self.duration)
        every = sc.every(sc.output_rate)
        log = TrajectoryLog()
        mission = convert.mission_msg(sc.mission)
        mission.seal.run = self.run_id
        self.pub_mission.publish(mission if self.sealer is None else
                                 self.sealer.seal('/mission', serialize_message(mission)))
        self.get_logger().info(f'scenario {sc.name}: n = {w.n}, {ticks} ticks, '
                               f'{self.cfg.mode.value}; waiting for agents')
        self._wait_for_agents()
        self._publish_world()
        wall0 = self.wall0 = time.monotonic()
        self.last_heard[:] = wall0
        self._publish_states()
        while True:  # ticks 0..ticks: the answers of the last one only give the agents' p there
            if self.cfg.lockstep:
                self._await_answers(first=(w.tick == 0))
                if self.cfg.max_speed > 0:
                    self._await_pace(wall0)
            else:
                self._await_due(wall0)
            stages = self.stages
            if stages:
                stages.mark('wait')
            if w.tick % every == 0:  # the world and the agents' p of the same tick
                log.add(w, first_live(w.lost, self.centres, self.centres[0]))
            if w.tick == ticks:
                break
            if stages:
                stages.mark('observers')
            w.step(self.cmd)
            self.fresh = 0
            if stages:
                stages.mark('physics')
                stages.ticks += 1
            # the new tick's states go out at once: the agents compute while the sim
            # publishes the observer topics and records (after the last tick: the agents'
            # final positions, for observers and bags)
            self._publish_states()
            if w.tick % 50 == 0:  # parameter services of the sim node
                self.service_executor.spin_once(timeout_sec=0.0)
            self._publish_world()
            if stages:
                stages.mark('observers')
        if self.stages:
            self.get_logger().info(self.stages.line())
        if self.resent:
            self.get_logger().info(f'{self.resent} states sent again to agents that had not '
                                   f'answered within {RESEND} s')
        wall = time.monotonic() - wall0
        rtf = w.t / wall if wall > 0 else math.nan
        for agent, count, detail in self.rejections.flush():
            self._event(SimEvent.COMMAND_REJECTED, agent, detail, count=count)
        self._event(SimEvent.MISSION_COMPLETE, 0, f'mission complete at t = {w.t:.2f} s, '
                    f'real-time factor {rtf:.2f}, {self.rejections.total} commands rejected, '
                    f'{self.late_answers} late answers of the agents dropped',
                    rtf=rtf)
        traj = log.arrays()
        self._write_outputs(traj, metrics.summarize_run(
            sc, traj, commands_rejected=self.rejections.total, real_time_factor=rtf))
        self.await_acks(ACK_WAIT)
        return 0 if self.write_fault is None else files.WRITE_FAILED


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
        live = w.n - int(w.lost.sum())
        resend_at = last + RESEND
        while True:
            # counting good answers lets the exact check (an array scan) wait until it can
            # succeed
            if self.fresh >= live and not (~w.lost & (self.answered != w.tick)).any():
                if not self.pacing.recorders or \
                        not self.pacing.behind(w.t, time.monotonic()):
                    break
            else:
                now = time.monotonic()
                if now - last > NOT_RUNNING:
                    # this process did not run meanwhile (stopped, or starved on a busy
                    # machine): that time is nobody's silence, and an answer sent meanwhile
                    # may need the middleware's repair (seen: 0.5 s after a 1.5 s stop)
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
                    for k in np.flatnonzero(~w.lost & (self.answered != w.tick)):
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

    def close_files(self) -> None:
        """Close the events file, flushing what the disk takes."""
        if self.events_file is not None:
            events, self.events_file = self.events_file, None
            with contextlib.suppress(OSError):   # a line the disk refused: said already
                events.close()

    def close(self) -> None:
        """Close the files and destroy the nodes and the wait."""
        self.close_files()
        if isinstance(self.command_executor, TickWait):
            self.command_executor.destroy()
        self.cmd_node.destroy_node()
        self.destroy_node()


def run(args=None) -> int:
    """Run the sim until its mission ends (0) or a signal stops it (130).

    The sim until its mission ends (0) or a signal stops it (130). Its DDS participant is
    left as it is (``main`` and swarmlift_bringup.by_hand end the process with process.leave);
    only an error on its way out tears the nodes down, so that its traceback is printed.
    """
    require_isolated('sim_node')
    prepare_node('sim_node', args)
    dump_stacks_on_signal()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = SimNode()
        code = node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        settle_after_signal(None if node is None else node.context)
        code = ExitCode.INTERRUPTED
    except Exception:
        if node is None or not overtaken_by_shutdown(node.context):
            raise
        node.get_logger().info('stopped by a signal during a publish')
        code = ExitCode.INTERRUPTED
    finally:
        arm_exit_deadline()
        if node is not None:
            node.close_files()
        if sys.exc_info()[0] is not None:   # an error on its way out
            if node is not None:
                node.close()
            rclpy.try_shutdown()
    return code


def main(args=None) -> NoReturn:
    """Run the sim_node executable: ``run``, then end the process with its code.

    The sim_node executable: ``run``, then the process ends with its code
    (process.leave).
    """
    leave(run(args))


if __name__ == '__main__':
    main()
