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

import functools
import math
import time
from typing import NoReturn

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message

from payload_msgs.msg import AgentCommand, SimEvent
from payload_msgs.msg import Mission as MissionMsg
from sim_node.backpressure import RecorderPacing, effective_lead
from sim_node.commands import CommandGuard
from sim_node.exchange import RESEND, Exchange
from sim_node.goalboard import GoalBoard
from sim_node.observers import Observers
from sim_node.parameters import PARAMETERS
from sim_node.settings import SettingsError, SimSettings
from sim_node.startup import Startup
from swarmlift import metrics
from swarmlift.exitcodes import ExitCode
from swarmlift.scenario import ScenarioError
from swarmlift.trajectory import TrajectoryLog, first_live
from swarmlift.world import World
from swarmlift_ros import convert, diagnostics, qos, wire
from swarmlift_ros.process import leave, run_node, set_scheduling
from swarmlift_ros.scenarios import load_scenario
from swarmlift_ros.scene import Scene
from swarmlift_ros.tickprofile import stage_clock
from swarmlift_ros.waitset import TickWait
from swarmlift_sandbox import auth

# wall s at most the sim waits at the end for its readers to acknowledge everything
ACK_WAIT = 3.0


class SimNode(Node):
    """The central physics node: steps the world and plays every agent's sensors.

    It holds its parts, each with the state it owns: the observers (the observer topics and
    the run's files), the command guard, the exchange with the agents (states out, answers
    in), the recorders' back-pressure, and the start-up's matching.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        self._read_settings()
        # every thread of the process, the middleware's too (those it starts later inherit it)
        set_scheduling(self.cfg.scheduling)
        sc, cfg = self.sc, self.cfg
        self.world = World(sc)
        self.stages = stage_clock()   # SWARMLIFT_TICK_PROFILE: CPU per stage of the tick
        scene = Scene(sc, self.world.engine.tensions(self.world.x), trail=cfg.trail)
        self.observers = Observers(self, sc, cfg, self.world, scene)
        self.pub_mission = self.create_publisher(MissionMsg, '/mission', qos.MISSION)
        self.run_id = auth.new_run_id()   # in every state and the mission: a replay guard
        self.codec = wire.CODECS[cfg.tick_path](self.world.n, sc.obstacles, self.run_id)
        # The command subscriptions live on a lean inner node of their own: the tick loop
        # spins only it, so each wait does not walk the sim node's publishers, their QoS event
        # handlers and its parameter services.
        self.cmd_node = qos.LeanNode('sim_commands', context=self.context)
        self.guard = CommandGuard(self.cmd_node, self.get_logger(), self.world.n, self.codec,
                                  self.run_id, self.sealer, cfg.max_force, cfg.lockstep,
                                  self.observers.event)
        self.exchange = Exchange(self, self.world, sc, cfg, self.codec, self.guard,
                                 self.pacing, self.observers.event, self.stages)
        self.goals = GoalBoard(self, self.cmd_node, sc, self.codec, self.run_id, self.sealer,
                               self.observers.event,
                               lambda m: setattr(self.observers, 'mission', m))
        self._make_command_wait()
        self.startup = Startup(self, cfg, self.observers, self.pub_mission, self.exchange,
                               self.cmd_subs, self.command_executor.spin_once,
                               self.service_executor.spin_once, self.pacing)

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
        self.pacing = RecorderPacing(
            effective_lead(cfg.recorder_lead, [sc.every(cfg.clock_rate) * sc.control_period,
                                               sc.every(cfg.payload_rate) * sc.control_period]),
            cfg.recorder_timeout, self.get_logger().info, self.get_logger().warn,
            cfg.recorder_stall, cfg.recorder_wait)

    def _make_command_wait(self) -> None:
        """Subscribe to every agent's commands, and make the wait of the tick path."""
        cfg, n, ex = self.cfg, self.world.n, self.exchange
        waited = []
        for k in range(n):
            handler = functools.partial(ex.on_command, k)
            waited.append((self.cmd_node.create_subscription(
                AgentCommand, f'/agent_{k + 1}/cmd', handler, qos.COMMAND, raw=True), handler))
        self.cmd_subs = [sub for sub, _ in waited]
        waited.append((self.goals.sub, self.goals._on_request))
        if cfg.lockstep and self.pacing.lead > 0:
            def heard(msg, info=None):
                self.pacing.heard(diagnostics.recorder_progress(msg), time.monotonic())
            waited.append((self.cmd_node.create_subscription(
                DiagnosticArray, '/diagnostics', heard, qos.EVENTS), heard))
        if cfg.tick_path == 'fast':   # swarmlift_ros.waitset: no executor
            self.command_executor = TickWait(self.context, waited, self.stages)
            ex.wait_with(self.command_executor.spin_once, self.command_executor.poll)
        else:
            self.command_executor = SingleThreadedExecutor(context=self.context)
            self.command_executor.add_node(self.cmd_node)
            ex.wait_with(self.command_executor.spin_once, None)
        self.service_executor = SingleThreadedExecutor(context=self.context)
        self.service_executor.add_node(self)

    # --- the loop ---------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the mission to its end; return the exit code."""
        w, sc, ex = self.world, self.sc, self.exchange
        ticks = sc.ticks_in(self.duration)
        every = sc.every(sc.output_rate)
        log = TrajectoryLog()
        self._announce(ticks)
        wall0 = self.observers.wall0 = time.monotonic()
        ex.start(wall0)
        ex.publish_states()
        while True:  # ticks 0..ticks: the answers of the last one only give the agents' p there
            if self.cfg.lockstep:
                ex.await_answers(first=(w.tick == 0))
                if self.cfg.max_speed > 0:
                    ex.await_pace(wall0)
            else:
                ex.await_due(wall0)
            self.stages.mark('wait')
            if w.tick % every == 0:  # the world and the agents' p of the same tick
                log.add(w, first_live(w.lost, ex.centres, ex.centres[0]))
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
                               f'{self.cfg.mode.value}, {sc.engine} physics at '
                               f'{sc.physics_dt * 1e3:g} ms; waiting for agents')
        self.startup.wait_for_everyone()
        self.goals.take(0, 0.0)   # the scenario's goals of tick 0, before its states
        self._publish_world()

    def _publish_world(self) -> None:
        self.observers.publish_world(self.exchange.centres, self.guard.rejections.total)

    def _step(self) -> None:
        """Integrate one control period with the commands taken, then send the new tick."""
        w, stages, ex = self.world, self.stages, self.exchange
        stages.mark('observers')
        w.step(*ex.applied())
        ex.stepped()
        stages.mark('physics')
        stages.ticks += 1
        if self.goals.requests or self.goals.due(w.tick):   # before the tick's states
            self.goals.take(w.tick, w.t)
        # the new tick's states go out at once: the agents compute while the sim publishes
        # the observer topics and records (after the last tick: the agents' final positions,
        # for observers and bags)
        ex.publish_states()
        if w.tick % 50 == 0:  # parameter services of the sim node
            self.service_executor.spin_once(timeout_sec=0.0)
        self._publish_world()
        stages.mark('observers')

    def _finish(self, log: TrajectoryLog, wall: float) -> int:
        """Report the mission's end, write its outputs and wait for the readers' acks."""
        w, ex, guard, obs = self.world, self.exchange, self.guard, self.observers
        if self.stages:
            self.get_logger().info(self.stages.line())
        if ex.resent:
            self.get_logger().info(f'{ex.resent} states sent again to agents that had not '
                                   f'answered within {RESEND} s')
        rtf = w.t / wall if wall > 0 else math.nan
        guard.flush()
        obs.event(SimEvent.MISSION_COMPLETE, 0, f'mission complete at t = {w.t:.2f} s, '
                  f'real-time factor {rtf:.2f}, {guard.rejections.total} commands rejected, '
                  f'{guard.late_answers} late answers of the agents dropped', rtf=rtf)
        traj = log.arrays()
        extra = {'rejected_by_reason': guard.rejections.by_reason,
                 'late_answers': guard.late_answers}
        if self.sc.mission.delivery:
            extra['delivery'] = metrics.delivery(self.sc, traj).as_dict()
        obs.write_outputs(traj, metrics.summarize_run(
            self.sc, traj, commands_rejected=guard.rejections.total, real_time_factor=rtf),
            extra)
        self.startup.await_acks(ACK_WAIT)
        return ExitCode.OK if obs.write_fault is None else ExitCode.WRITE_FAILED

    def close_files(self) -> None:
        """Close the events file, flushing what the disk takes."""
        self.observers.close_files()

    def close(self) -> None:
        """Close the files and destroy the nodes and the wait."""
        self.close_files()
        if isinstance(self.command_executor, TickWait):
            self.command_executor.destroy()
        self.cmd_node.destroy_node()
        self.destroy_node()


def run(args=None) -> int:
    """Run the sim until its mission ends (0), or a signal stops it (130).

    Its DDS participant is left as it is (``main`` and swarmlift_bringup.by_hand end the process
    with process.leave); only an error on its way out tears the nodes down, so that its
    traceback is printed.
    """
    return run_node('sim_node', args, SimNode, SimNode.run, on_exit=SimNode.close_files,
                    teardown=SimNode.close)


def main(args=None) -> NoReturn:
    """Run the sim_node executable: ``run``, then end the process with its code (leave)."""
    leave(run(args))

if __name__ == '__main__':
    main()
