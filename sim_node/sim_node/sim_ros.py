"""sim_node: the central physics node, the only node that knows the whole world.

Steps swarmlift.world (the same object the in-process runner steps) and plays each agent's
sensors: at every control tick it publishes ``/agent_<k>/state`` (own state, neighbours inside
the sensing radius, obstacle points inside the detection radius) and takes the answers on
``/agent_<k>/cmd``. It also publishes ``/clock``, ``/mission`` (transient local),
``/payload/state``, ``/swarm/markers`` with ``/payload/transform`` (the payload's frame, for a
3D view to follow), ``/sim/events`` and, once per sim second, a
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
from geometry_msgs.msg import TransformStamped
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
from sim_node.exchange import RESEND, ExchangeMixin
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

# wall s at most the sim waits at the end for its readers to acknowledge everything
ACK_WAIT = 3.0

class SimNode(CommandsMixin, ExchangeMixin, ObserversMixin, StartupMixin, Node):
    """The central physics node: steps the world and plays every agent's sensors."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        self._read_settings()
        # every thread of the process, the middleware's too (those it starts later inherit it)
        set_scheduling(self.cfg.scheduling)
        self._make_tick_state()
        self._open_events()
        self._make_topics()
        self._make_command_wait()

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
        self._listeners: tuple[int, int, int] | None = None  # payload, markers, transform
        self.pacing = RecorderPacing(
            effective_lead(cfg.recorder_lead, [self.clock_every * sc.control_period,
                                               self.payload_every * sc.control_period]),
            cfg.recorder_timeout, self.get_logger().info, self.get_logger().warn,
            cfg.recorder_stall, cfg.recorder_wait)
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
        self.waived = np.zeros(n, dtype=bool)              # whose state the link lost
        self.delivered: np.ndarray | None = None           # who got this tick's state (links)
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
        self.pub_transform = self.create_publisher(TransformStamped, '/payload/transform',
                                                   qos.OBSERVER)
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

    # --- the loop ---------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the mission to its end; return the exit code."""
        w, sc = self.world, self.sc
        ticks = sc.ticks_in(self.duration)
        every = sc.every(sc.output_rate)
        log = TrajectoryLog()
        self._announce(ticks)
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
            self._step()
        return self._finish(log, time.monotonic() - wall0)

    def _announce(self, ticks: int) -> None:
        """Publish the mission, wait for every agent, and publish the world at tick 0."""
        sc = self.sc
        mission = convert.mission_msg(sc.mission)
        mission.seal.run = self.run_id
        self.pub_mission.publish(mission if self.sealer is None else
                                 self.sealer.seal('/mission', serialize_message(mission)))
        self.get_logger().info(f'scenario {sc.name}: n = {self.world.n}, {ticks} ticks, '
                               f'{self.cfg.mode.value}; waiting for agents')
        self._wait_for_agents()
        self._publish_world()

    def _step(self) -> None:
        """Integrate one control period with the commands taken, then send the new tick."""
        w, stages = self.world, self.stages
        if stages:
            stages.mark('observers')
        got = self.delivered   # with links, the vehicles take only what was sent this tick
        w.step(self.cmd, None if got is None else got & ~w.lost & (self.answered == w.tick))
        self.fresh = 0
        if stages:
            stages.mark('physics')
            stages.ticks += 1
        # the new tick's states go out at once: the agents compute while the sim publishes
        # the observer topics and records (after the last tick: the agents' final positions,
        # for observers and bags)
        self._publish_states()
        if w.tick % 50 == 0:  # parameter services of the sim node
            self.service_executor.spin_once(timeout_sec=0.0)
        self._publish_world()
        if stages:
            stages.mark('observers')

    def _finish(self, log: TrajectoryLog, wall: float) -> int:
        """Report the mission's end, write its outputs and wait for the readers' acks."""
        w = self.world
        if self.stages:
            self.get_logger().info(self.stages.line())
        if self.resent:
            self.get_logger().info(f'{self.resent} states sent again to agents that had not '
                                   f'answered within {RESEND} s')
        rtf = w.t / wall if wall > 0 else math.nan
        for agent, count, detail in self.rejections.flush():
            self._event(SimEvent.COMMAND_REJECTED, agent, detail, count=count)
        self._event(SimEvent.MISSION_COMPLETE, 0, f'mission complete at t = {w.t:.2f} s, '
                    f'real-time factor {rtf:.2f}, {self.rejections.total} commands rejected, '
                    f'{self.late_answers} late answers of the agents dropped',
                    rtf=rtf)
        traj = log.arrays()
        self._write_outputs(traj, metrics.summarize_run(
            self.sc, traj, commands_rejected=self.rejections.total, real_time_factor=rtf))
        self.await_acks(ACK_WAIT)
        return 0 if self.write_fault is None else ExitCode.WRITE_FAILED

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

    Its DDS participant is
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
    """Run the sim_node executable: ``run``, then end the process with its code (leave)."""
    leave(run(args))

if __name__ == '__main__':
    main()
