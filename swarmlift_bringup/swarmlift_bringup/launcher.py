"""Launch a mission: the sim node, one agent process per agent (and the recorder), all inside
one loopback-only network namespace; print progress and the run summary.

    scripts/run_mission [SCENARIO] [--kill-agent K T] [--restart-agent K T] ...

Every process is started by swarmlift_sandbox.children in its own process group and stopped by
its PGID on exit, Ctrl-C or a crash. The run folder (swarmlift_sandbox.runfolder) holds the
parameter files, logs, ``pids.json`` (for scripts/kill_agent), the sim's events,
``trajectory.npz`` and ``summary.json``, and the bag.

Exit codes (ExitCode): 0 the mission completed and every bag is finished; 1 a process failed
on its own (an agent crashed, or a process could not be started); 2 bad input; 3 the mission
completed but a bag was never finished (its recorder was killed): a recovered copy was made
beside it; 4 the sim died (killed or failed): no summary, the bags are kept; 5 a file of the
run could not be written (the disk is full or read-only): stopped as on Ctrl-C, every bag
finished or recovered as far as the disk allows; 130 interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import yaml

from sim_node.settings import Mode
from swarmlift import files
from swarmlift.exitcodes import ExitCode
from swarmlift.failures import FailureEvent, FailureKind, FailureSchedule
from swarmlift.scenario import Scenario, ScenarioError, check_duration
from swarmlift_bringup.node_params import agent_params, rate_problems, sim_params, speed_problem
from swarmlift_ros import convert, diagnostics
from swarmlift_ros.process import STACKS, arm_exit_deadline, interruptible, stop_on_signals
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import auth, hosts, isolation, rosnet
from swarmlift_sandbox.children import DEADLINE, ChildProcesses
from swarmlift_sandbox.runfolder import (
    MIN_FREE,
    MIN_FREE_RECORDED,
    RunFolder,
    new_folder_problem,
    runs_root,
)
from swarmlift_viewer import viewer

RECORDER = 'recorder'
VIEWER = 'viewer'   # the relay to --foxglove's server (swarmlift_viewer.viewer)
DISCOVERY_SERVER = 'discovery_server'
# wall s the recorder has from SIGINT to its end before SIGTERM (its drain takes up to 10 s),
# and its guard's deadline
RECORDER_STOP = 14.0
RECORDER_DEADLINE = 20.0
# wall s a Ctrl-C waits at most for a recorder that has not reached the sim yet (one restarted
# moments before: under two CPU hogs its imports and discovery took up to 4 s), so that its bag
# holds some of the sim and can be summarized
RECORDER_CATCHUP = 10.0
# wall s the launcher itself has to end once it began stopping (its children take <= 9 s each)
LAUNCHER_EXIT_DEADLINE = 60.0
# wall s without a move of sim time, once flying, after which the launcher has every node write
# its threads' stacks to its log (process.STACKS): no wait of the sim lasts this long
STALL_DUMP = 30.0
# messages the monitor handles at most per loop beyond the first (Monitor.spin)
MONITOR_DRAIN = 200
# set for the launcher's own re-exec into a fresh namespace (--hosts): the switch and the hosts
# are made there, never in a namespace others share (the test suite's, scripts/rosnet's)
OWN_NAMESPACE = 'SWARMLIFT_LAUNCHER_OWN_NETNS'
# bytes below which the launcher stops the mission as on Ctrl-C: the ends (a bag's last chunk
# and summary from the recorder's own reserve, pids.json and status.json in place) need no more
LOW_SPACE = 1 << 20
# MB per agent and sim minute of a recorded bag, measured on case 1 (docs/machine-faults.md):
# the warning when the whole mission will not fit
BAG_RATE = {True: 2.2, False: 8.8}   # compressed or not


def agent_argv(run: RunFolder, k: int, cmd_subscribers: int | None = None) -> list[str]:
    extra = [] if cmd_subscribers is None else ['-p', f'cmd_subscribers:={cmd_subscribers}']
    return [sys.executable, '-m', 'agent_node.agent_ros', '--ros-args', '-r',
            f'__ns:=/agent_{k}', '--params-file', str(run.agent_params(k)), *extra]


def sim_argv(run: RunFolder) -> list[str]:
    return [sys.executable, '-m', 'sim_node.sim_ros', '--ros-args', '--params-file',
            str(run.sim_params)]


def recorder_argv(run: RunFolder, sc: Scenario, compress: bool, index: int,
                  viewer_socket: str = '', scheduling: str = 'normal') -> list[str]:
    return [sys.executable, '-m', 'swarmlift_bags.recorder', '--out', str(run.bag(index)),
            '--swarm-size', str(sc.physics.n), '--scenario', str(run.scenario)] + \
        ([] if compress else ['--no-compress']) + \
        (['--viewer-socket', viewer_socket] if viewer_socket else []) + \
        ['--folder-metadata', 'yes' if index == 0 else 'no', '--scheduling', scheduling]


def describe_exit(code: int | None) -> str:
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'


class Monitor:
    """The launcher's ROS node: sim time and payload error from the sim's status, losses and
    recoveries from its events; ``/clock`` only while a scheduled kill or restart waits."""

    def __init__(self, say, with_clock: bool) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from payload_msgs.msg import SimEvent
        from swarmlift_ros import qos
        from swarmlift_ros.waitset import Waker

        self.say = say
        self.sim_time = 0.0
        self.payload_err = math.nan
        self.lost: set[int] = set()
        self.recorded: dict[int, float] = {}   # {recorder pid: sim s its bag reaches}
        self._kinds = SimEvent
        self._handled = 0   # callbacks run in this spin
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = qos.LeanNode('run_mission_monitor')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._clock_sub = None
        if with_clock:
            from rosgraph_msgs.msg import Clock
            self._clock_sub = self.node.create_subscription(Clock, '/clock', self._on_clock,
                                                            qos.CLOCK)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      qos.EVENTS)
        self.node.create_subscription(SimEvent, '/sim/events', self._on_event, qos.EVENTS)
        # its waits end on the monotonic clock, whatever the wall clock does (waitset.Waker)
        self._wake, self._waker = self.node.create_guard_condition(self._on_wake), Waker
        Waker.add(self._wake)

    def spin(self, timeout: float) -> None:
        """Handles what comes within ``timeout`` s, then all that is already waiting (at most
        MONITOR_DRAIN messages). One message a call let a starved launcher's sim time fall
        behind the sim by its /clock queue (qos.CLOCK keeps 10, a second of sim time): a
        scheduled kill came late, and the link counters were stamped with a stale time."""
        self._handled = 0
        interruptible(lambda: self.executor.spin_once(timeout_sec=timeout))
        idle = 0   # rclpy's executor returns empty-handed every other call while work waits
        for _ in range(2 * MONITOR_DRAIN):
            before = self._handled
            interruptible(lambda: self.executor.spin_once(timeout_sec=0))
            idle = idle + 1 if self._handled == before else 0
            if idle == 2:
                return

    def _on_wake(self) -> None:
        self._handled += 1   # a call that ran this has not come back empty-handed

    def drop_clock(self) -> None:
        """No scheduled kill or restart left: the sim's 1 Hz status is enough from now on."""
        if self._clock_sub is not None:
            self.node.destroy_subscription(self._clock_sub)
            self._clock_sub = None

    def close(self) -> None:
        import rclpy
        self._waker.remove(self._wake)
        self.node.destroy_node()
        rclpy.try_shutdown()

    def _on_clock(self, msg) -> None:
        self._handled += 1
        self.sim_time = convert.from_time(msg.clock)

    def _on_diagnostics(self, msg) -> None:
        self._handled += 1
        for name, reach in diagnostics.recorder_progress(msg).items():
            pid = diagnostics.recorder_pid(name)
            if pid is not None:
                self.recorded[pid] = reach
        values = diagnostics.sim_status(msg)
        if values is not None:
            self.payload_err = float(values.get(diagnostics.PAYLOAD_ERROR, 'nan'))
            self.sim_time = max(self.sim_time, float(values.get(diagnostics.SIM_TIME, 0.0)))

    def _on_event(self, msg) -> None:
        self._handled += 1
        t = convert.from_time(msg.header.stamp)
        if msg.kind == self._kinds.AGENT_LOST:
            self.lost.add(msg.agent_id)
            self.say(f'sim: agent {msg.agent_id} lost at t = {t:.2f} s')
        elif msg.kind == self._kinds.AGENT_RECOVERED:
            self.lost.discard(msg.agent_id)
            self.say(f'sim: agent {msg.agent_id} live again at t = {t:.2f} s')


class Launcher:
    def __init__(self, sc: Scenario, args: argparse.Namespace) -> None:
        self.sc = sc
        self.args = args
        self.n = sc.physics.n
        self.procs = ChildProcesses()
        self.run_folder = RunFolder(args.run_dir) if args.run_dir else RunFolder.new(sc.name)
        self.made_folder = not self.run_folder.path.exists()
        self.duration = sc.duration if args.duration is None else args.duration
        extra = [FailureEvent(t, k, FailureKind.LOSE) for k, t in args.kill_agent] + \
            [FailureEvent(t, k, FailureKind.RESTART) for k, t in args.restart_agent]
        self.schedule = FailureSchedule(sc.failures, extra)
        self.killed_by_us: set[str] = set()
        self.hosts: hosts.Hosts | None = None
        # (sim s, agent, up): link cuts and restores of the hosts layout, in time order
        self.link_events = sorted([(t, k, False) for k, t in args.cut_link] +
                                  [(t, k, True) for k, t in args.restore_link])
        self.recorder_starts = 0
        self.sim_time = 0.0  # as the monitor last heard it
        self.fault: str | None = None   # the first file the disk refused (ExitCode.WRITE_FAILED)

    @property
    def run_dir(self):
        return self.run_folder.path

    def say(self, text: str) -> None:
        if not self.args.quiet:
            print(f'[run_mission] {text}', flush=True)

    # --- files and processes -----------------------------------------------------------------
    def _unmake_folder(self) -> None:
        """Remove what the launcher wrote of a run that never started (its folder was new or
        empty: new_folder_problem)."""
        with contextlib.suppress(OSError):
            if self.made_folder:
                shutil.rmtree(self.run_dir)
            else:
                for child in self.run_dir.iterdir():
                    shutil.rmtree(child) if child.is_dir() else child.unlink()

    def _write_files(self) -> None:
        sc, run = self.sc, self.run_folder
        run.create()
        mode = (Mode.REALTIME if self.args.realtime else Mode.LOCKSTEP).value
        # the scenario as merged and validated: what the sim runs and the bag keeps
        run.scenario.write_text(yaml.safe_dump(sc.raw, sort_keys=False))
        key = self._key_file()
        run.sim_params.write_text(yaml.safe_dump(sim_params(
            sc, run.scenario, run.path, mode, self.duration, self.args.clock_rate,
            self.args.payload_rate, self.args.record, auth_key_file=key,
            tick_path=self.args.tick_path, max_speed=self.args.max_speed or 0.0,
            marker_rate=self.args.marker_rate, scheduling=self.args.scheduling)))
        readers = 2 if self.args.record else 1  # the sim (and the recorder) read every cmd
        for k in range(1, self.n + 1):
            run.agent_params(k).write_text(yaml.safe_dump(agent_params(
                sc, k, readers, key, self.args.tick_path, self.args.scheduling)))
        run.write_env({k: os.environ[k] for k in isolation.ROS_KEYS if k in os.environ} |
                      {'launcher_pid': os.getpid(), 'swarm_size': self.n,
                       'hosts': self.hosts is not None,
                       'namespaces': isolation.namespaces()})
        run.mark_latest()

    def _key_file(self) -> str:
        """The run's key file: the operator's (--auth-key), else a new secret in the run
        folder (mode 600); '' with --no-auth."""
        if not self.args.auth:
            return ''
        if self.args.auth_key:
            return str(pathlib.Path(self.args.auth_key).resolve())
        return str(auth.write_secret(self.run_folder.path / 'auth.key'))

    def _write_pids(self) -> None:
        self._guarded(self.run_folder / 'pids.json', self.run_folder.write_pids,
                      {name: c.pid for name, c in self.procs.children.items() if c.alive()})

    def _guarded(self, path, write, *args) -> bool:
        """Run ``write(*args)`` (of ``path``); a disk that refuses it becomes ``self.fault``,
        which stops the mission, instead of a traceback. Returns whether it was written."""
        try:
            write(*args)
            return True
        except OSError as exc:
            if not files.disk_fault(exc):
                raise
            if self.fault is None:
                self.fault = files.fault_message(path, exc)
            return False

    def _space_fault(self) -> str | None:
        """Why the run folder's filesystem is too full to go on (None: it is not)."""
        free = files.free_bytes(self.run_dir)
        if 0 <= free < LOW_SPACE:
            return f'out of space: {files.megabytes(free)} free on the filesystem of ' \
                f'{self.run_dir} (at least {files.megabytes(LOW_SPACE)} must stay free)'
        return None

    def _child_fault(self) -> str | None:
        """Why a child stopped because the disk refused its file (None: none did)."""
        for name, what in (('sim', 'its events, trajectory or summary'),
                           (RECORDER, 'its bag')):
            child = self.procs.children.get(name)
            if child is not None and not child.alive() and \
                    child.popen.returncode == ExitCode.WRITE_FAILED:
                return f'the {name} could not write {what} in {self.run_dir} ' \
                    f'({files.megabytes(files.free_bytes(self.run_dir))} free; see ' \
                    f'{self.run_folder.log(name)})'
        return None

    def _start(self, name: str, argv: list[str], deadline: float = DEADLINE,
               env: dict[str, str] | None = None) -> int:
        # the child holds its log open, the launcher does not: its open files stay few
        with open(self.run_folder.log(name), 'ab') as log:
            child = self.procs.start(name, argv, env=env, stdout=log,
                                     stderr=subprocess.STDOUT, deadline=deadline)
        self.killed_by_us.discard(name)
        self._write_pids()
        return child.pid

    def alive(self, name: str) -> bool:
        child = self.procs.children.get(name)
        return child is not None and child.alive()

    def start_agent(self, k: int) -> int:
        # a restarted agent waits for the recorder's match only while one runs
        readers = None if self.alive(RECORDER) or not self.args.record else 1
        argv = agent_argv(self.run_folder, k, readers)
        if self.hosts is None:
            return self._start(f'agent_{k}', argv)
        host = self.hosts.agents[k]   # on its own host, with that host's ROS setting
        return self._start(f'agent_{k}', host.prefix() + argv,
                           env=hosts.host_env(host.addr, int(os.environ['ROS_DOMAIN_ID']),
                                              self.args.discovery))

    def dump_stacks(self) -> None:
        for name, child in self.procs.children.items():
            if child.alive() and name not in (RECORDER, DISCOVERY_SERVER, VIEWER):  # not ours
                try:
                    os.kill(child.pid, STACKS)
                except ProcessLookupError:
                    pass

    def set_link(self, k: int, up: bool, sim_time: float) -> None:
        self.hosts.set_link(k, up)
        self.say(f'{"restored" if up else "cut"} the link of agent {k} ({hosts.link(k)}) at '
                 f't = {sim_time:.2f} s')

    def start_recorder(self) -> int:
        index = self.recorder_starts
        self.recorder_starts += 1
        return self._start(RECORDER, recorder_argv(self.run_folder, self.sc, self.args.compress,
                                                   index, os.environ.get(viewer.SOCKET_ENV, ''),
                                                   self.args.scheduling),
                           deadline=RECORDER_DEADLINE)

    def kill_agent(self, k: int, sim_time: float) -> None:
        name = f'agent_{k}'
        if self.alive(name):
            self.killed_by_us.add(name)
            self.procs.signal(name, signal.SIGKILL)
            self.say(f'killed agent {k} (SIGKILL, pid {self.procs.children[name].pid}) at '
                     f't = {sim_time:.2f} s')

    # --- the run -------------------------------------------------------------------------------
    def run(self) -> int:
        if self.args.hosts:
            # the launcher's namespace becomes the sim's host, with the switch
            self.hosts = hosts.Hosts(self.n)
            os.environ.update(hosts.host_env(
                hosts.address(hosts.SIM_HOST), int(os.environ['ROS_DOMAIN_ID']),
                self.args.discovery, [h.addr for h in self.hosts.agents.values()]))
        if not self._guarded(self.run_dir, self._write_files):
            self._unmake_folder()
            self.say(f'{self.fault}: nothing started')
            return int(ExitCode.WRITE_FAILED)
        if self.args.discovery == 'server':   # first: every participant is its client
            argv, env = hosts.discovery_server_argv()
            self._start(DISCOVERY_SERVER, argv, env=env)
        self.say(f'scenario {self.sc.name}: n = {self.n}, {self.duration:g} s, run folder '
                 f'{self.run_dir}')
        if self.args.record:
            self.start_recorder()
        if self.args.foxglove is not None and not self.args.record:
            # the recorder forwards what it records to the live view; without one, a relay
            self._start(VIEWER, viewer.relay_argv(os.environ[viewer.SOCKET_ENV]))
        # the sim first: its start-up (imports, the physics, its writers) is the longest, and
        # it waits for the agents anyway
        self._start('sim', sim_argv(self.run_folder))
        for k in range(1, self.n + 1):
            self.start_agent(k)
        monitor = Monitor(self.say, with_clock=bool(self.schedule or self.link_events))
        try:
            code = self._watch(monitor)
        except KeyboardInterrupt:
            code = ExitCode.INTERRUPTED
            self._let_the_recorder_reach_the_sim(monitor)
            self.say('interrupted: stopping every process')
        finally:
            arm_exit_deadline(LAUNCHER_EXIT_DEADLINE)
            monitor.close()
            self._stop_all()
            if self.hosts is not None:
                self.hosts.close()
            viewer.wait_server()
        return self._report(code)

    def _watch(self, monitor: Monitor) -> ExitCode:
        """Until the sim ends or an agent crashes: scheduled failures, start requests and the
        progress line, at most ten times a second (the monitor shares the sim's cores)."""
        wall0 = last_move = time.monotonic()
        last_print = last_status = 0.0
        dumped = False
        while True:
            monitor.spin(0.1)
            if monitor.sim_time != self.sim_time:
                last_move = time.monotonic()
            elif monitor.sim_time > 0 and not dumped and \
                    time.monotonic() - last_move > STALL_DUMP:
                dumped = True
                self.say(f'the sim has not moved for {STALL_DUMP:g} s (t = '
                         f'{monitor.sim_time:.2f} s): every node writes its stacks to its log')
                self.dump_stacks()
            for ev in self.schedule.due(monitor.sim_time):
                if ev.kind is FailureKind.LOSE:
                    self.kill_agent(ev.agent, monitor.sim_time)
                elif not self.alive(f'agent_{ev.agent}'):
                    self.say(f'restarting agent {ev.agent} at t = {monitor.sim_time:.2f} s')
                    self.start_agent(ev.agent)
            while self.link_events and self.link_events[0][0] <= monitor.sim_time + 1e-9:
                _, k, up = self.link_events.pop(0)
                self.set_link(k, up, monitor.sim_time)
            if not self.schedule and not self.link_events:
                monitor.drop_clock()
            self._answer_requests()
            now = time.monotonic()
            if now - last_print >= self.args.progress_every:
                last_print = now
                rtf = monitor.sim_time / max(now - wall0, 1e-9)
                self.say(f't = {monitor.sim_time:7.2f} / {self.duration:g} s  rtf {rtf:5.2f}'
                         f'  payload error {monitor.payload_err:6.2f} m  agents live '
                         f'{self.n - len(monitor.lost)}/{self.n}')
            if monitor.sim_time != self.sim_time and now - last_status >= 0.5:
                last_status = now
                run = self.run_folder
                self._guarded(run / 'status.json', run.write_status, {
                    'sim_time': monitor.sim_time, 'agents_live': self.n - len(monitor.lost),
                    'recorder': self._recorder_status(monitor)})
                if self.hosts is not None:
                    self._guarded(run.links, run.add_links, {
                        't': monitor.sim_time, 'wall': now, 'links': self.hosts.counters()})
            self.sim_time = monitor.sim_time
            self.fault = self.fault or self._child_fault() or self._space_fault()
            if self.fault:
                self.say(f'{self.fault}: stopping every process at t = {self.sim_time:.2f} s')
                return ExitCode.WRITE_FAILED
            sim = self.procs.children['sim']
            if not sim.alive():
                return ExitCode.OK if sim.popen.returncode == 0 else ExitCode.SIM_DIED
            crashed = self._crashed_agent()
            if crashed:
                rc = self.procs.children[crashed].popen.returncode
                self.say(f'{crashed} crashed ({describe_exit(rc)}); see '
                         f'{self.run_folder.log(crashed)}')
                return ExitCode.PROCESS_FAILED

    def _recorder_status(self, monitor: Monitor) -> dict | None:
        """The live recorder's pid and the sim s its bag reaches (-1: nothing of the sim yet);
        None: no recorder running."""
        rec = self.procs.children.get(RECORDER)
        if rec is None or not rec.alive():
            return None
        return {'pid': rec.pid, 'reaches': monitor.recorded.get(rec.pid, -1.0)}

    def _let_the_recorder_reach_the_sim(self, monitor: Monitor) -> None:
        """At a Ctrl-C: a recorder whose bag has nothing of the sim yet (restarted moments
        before) gets RECORDER_CATCHUP wall s at most to reach it, while everything flies on;
        a second Ctrl-C stops at once."""
        rec, sim = self.procs.children.get(RECORDER), self.procs.children['sim']

        def waiting() -> bool:
            return rec.alive() and sim.alive() and monitor.recorded.get(rec.pid, -1.0) < 0

        if rec is None or not waiting():
            return
        self.say(f'interrupted while the recorder (pid {rec.pid}) has not reached the sim: '
                 f'waiting up to {RECORDER_CATCHUP:g} s for it (Ctrl-C again to stop now)')
        end = time.monotonic() + RECORDER_CATCHUP
        try:
            while waiting() and time.monotonic() < end:
                monitor.spin(0.1)
        except KeyboardInterrupt:
            self.say('stopping now')
            return
        reach = monitor.recorded.get(rec.pid, -1.0)
        self.say(f'the recorder reached the sim (its bag reaches t = {reach:.2f} s)'
                 if reach >= 0 else 'the recorder did not reach the sim')

    def _crashed_agent(self) -> str | None:
        """An agent that ended on its own with an error (a signal means someone ended it)."""
        for name, c in self.procs.children.items():
            if name.startswith('agent_') and not c.alive() and name not in self.killed_by_us \
                    and c.popen.returncode > 0:
                return name
        return None

    def _answer_requests(self) -> None:
        """Start requests from scripts/start_agent (and the chaos test): each is answered, a
        bad one with its reason; none can end the mission."""
        for name, request in self.run_folder.pending_requests():
            try:
                ok, message, pid = self._start_on_request(name)
            except Exception as exc:  # noqa: BLE001 - a request must never end the mission
                ok, message, pid = False, f'could not start {name}: {exc}', None
            self.say(f'start request for {name}: {message}')
            self._guarded(request, self.run_folder.answer, request, ok, message, pid)

    def _start_on_request(self, name: str) -> tuple[bool, str, int | None]:
        if name == RECORDER:
            if not self.args.record:
                return False, 'this mission does not record (--no-record)', None
            if self.alive(RECORDER):
                return False, f'the recorder is running (pid {self.procs.children[name].pid})', \
                    None
            pid = self.start_recorder()
            return True, f'recorder started (pid {pid}), writing ' \
                f'{self.run_folder.bag(self.recorder_starts - 1).name}', pid
        k = name[len('agent_'):] if name.startswith('agent_') else ''
        if not k.isdigit() or not 1 <= int(k) <= self.n:
            return False, f'no such process {name!r}: agents are agent_1..agent_{self.n}, ' \
                f'or {RECORDER}', None
        if self.alive(name):
            return False, f'{name} is running (pid {self.procs.children[name].pid}); kill it ' \
                'first', None
        pid = self.start_agent(int(k))
        return True, f'{name} started (pid {pid})', pid

    def _stop_all(self) -> None:
        # the recorder last, so that it takes everything the others sent
        # (and the discovery server after it, which every participant may still ask)
        self.procs.stop_many([m for m in self.procs.children
                              if m not in (RECORDER, DISCOVERY_SERVER)])
        if RECORDER in self.procs.children:  # it drains what is queued, then finishes the bag
            self.procs.stop(RECORDER, timeout=RECORDER_STOP)
        self.procs.stop_all()
        # pids.json and status.json say that nothing runs any more, even on a full disk (in
        # place); a read-only one keeps the last: kill_agent and start_agent check the launcher
        run = self.run_folder
        for path, write, data in (
                (run / 'pids.json', run.write_pids, {}),
                (run / 'status.json', run.write_status, {
                    'sim_time': self.sim_time, 'agents_live': 0, 'recorder': None,
                    'ended': True})):
            if path.parent.exists() and not self._guarded(path, write, data):
                self.say(f'could not update {path.name}: {self.fault}')

    # --- what the user is told at the end ------------------------------------------------------
    def _report(self, code: ExitCode) -> int:
        run = self.run_folder
        if code == ExitCode.SIM_DIED:
            rc = self.procs.children['sim'].popen.returncode
            self.say(f'the sim died ({describe_exit(rc)}) at about t = {self.sim_time:.2f} s: '
                     f"no trajectory and no summary. Kept: the sim's events in {run.events}, "
                     f'the logs in {run.path} (see {run.log("sim")})')
        if code == ExitCode.WRITE_FAILED:
            self.say(f'stopped: {self.fault}. Kept: what each process wrote before, in '
                     f'{run.path}; free some space (or give --run-dir on another disk) and run '
                     'again')
        bags_ok = self._check_bags()
        if code == ExitCode.WRITE_FAILED and run.bag(0).exists():
            self.say(f'scripts/summary {run.bag(0)} reads the mission as far as the bag goes')
        if code != ExitCode.OK:
            return int(code)
        data = self._summary()
        if data is None:
            self.say(f'the sim ended without writing {run.summary}; see {run.log("sim")}')
            return int(ExitCode.SIM_DIED)
        print(f'--- run summary: {self.sc.name} (distributed, {self.n} agent processes) ---')
        from swarmlift.metrics import Summary
        for line in Summary(**data['summary']).lines():
            print(line)
        print(f'run folder: {run.path}')
        return int(ExitCode.OK if bags_ok else ExitCode.BAG_RECOVERED)

    def _summary(self) -> dict | None:
        import json
        try:
            return json.loads(self.run_folder.summary.read_text())
        except (OSError, ValueError):
            return None

    def _check_bags(self) -> bool:
        """Say what each bag of the run is; recover the ones never finished. True when every
        bag was finished by its recorder."""
        from swarmlift_bags.bag import is_finished, recover
        all_finished = True
        for bag in self.run_folder.bags():
            if is_finished(bag):
                print(f'bag: {bag}')
                continue
            all_finished = False
            fixed = bag.with_name(bag.stem + '.recovered.mcap')
            room = files.copy_room(bag, bag.parent)
            if room:   # a copy on a full disk would fail half way, and take the last space
                print(f'bag: {bag} was never finished, and there is no room to recover it here '
                      f'({room}); it is kept as it is: scripts/recover {bag} OUT, with OUT on a '
                      'disk with room, makes the finished copy')
                continue
            try:
                # the first recorder's bag, recovered, is the folder's (metadata.yaml)
                counts = recover(bag, fixed, folder_metadata=bag == self.run_folder.bag(0))
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                with contextlib.suppress(OSError):
                    fixed.unlink(missing_ok=True)
                print(f'bag: {bag} was never finished; its recovery failed '
                      f'({files.fault_message(fixed, exc)}); it is kept as it is: '
                      f'scripts/recover {bag} OUT, with OUT on a disk with room')
                continue
            print(f'bag: {bag} was never finished (its recorder was stopped); recovered '
                  f'{sum(counts.values())} messages into {fixed}')
        return all_finished


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='run_mission', description=__doc__.splitlines()[0],
                                 epilog='exit codes: 0 complete; 1 a process failed; 2 bad '
                                 'input; 3 complete, a bag had to be recovered; 4 the sim died; '
                                 '5 a file could not be written (disk full or read-only); '
                                 '130 interrupted')
    ap.add_argument('scenario', nargs='?', default='case1_obstacle',
                    help='scenario file or shipped name (default: case1_obstacle)')
    ap.add_argument('--kill-agent', nargs=2, action='append', default=[], metavar=('K', 'T'),
                    type=float, help="SIGKILL agent K's process at sim time T (repeatable)")
    ap.add_argument('--restart-agent', nargs=2, action='append', default=[],
                    metavar=('K', 'T'), type=float,
                    help="start agent K's process again at sim time T (repeatable)")
    ap.add_argument('--duration', type=float, help='sim seconds (default: the scenario)')
    ap.add_argument('--clock-rate', type=float, default=10.0,
                    help='Hz of /clock in sim time (default 10; at most the control rate). The '
                    'law runs on the state stamps; every /clock message wakes every node')
    ap.add_argument('--payload-rate', type=float, default=100.0,
                    help='Hz of /payload/state in sim time (default 100)')
    ap.add_argument('--marker-rate', type=float, default=30.0,
                    help='Hz of the 3D scene on /swarm/markers in sim time (default 30; 0: off)')
    ap.add_argument('--realtime', action='store_true', help='pace the sim with the wall clock')
    ap.add_argument('--hosts', action='store_true',
                    help='every agent on an emulated host of its own (a network namespace with '
                    "a veth into one bridge, 198.18.0.0/24), the sim on the bridge's; DDS over "
                    'UDP with multicast discovery on the subnet, as on a LAN')
    ap.add_argument('--discovery', choices=hosts.DISCOVERY, default='subnet',
                    help="--hosts: how the participants find each other: 'subnet' (multicast, "
                    "the default), 'server' (a Fast DDS discovery server on the sim's host, "
                    "ROS_DISCOVERY_SERVER) or 'peers' (ROS_STATIC_PEERS: the sim's host knows "
                    "every agent's, each agent's the sim's; no multicast)")
    ap.add_argument('--cut-link', nargs=2, action='append', default=[], metavar=('K', 'T'),
                    type=float, help="--hosts: take agent K's link down at sim time T "
                    '(repeatable)')
    ap.add_argument('--restore-link', nargs=2, action='append', default=[],
                    metavar=('K', 'T'), type=float,
                    help="--hosts: bring agent K's link up again at sim time T (repeatable)")
    ap.add_argument('--max-speed', type=float, metavar='X',
                    help='lock-step, but at most X times real time (to watch it, or to act '
                    'beside it); the trajectory is the same at any pace')
    ap.add_argument('--no-record', dest='record', action='store_false',
                    help='do not record run.mcap')
    ap.add_argument('--no-compress', dest='compress', action='store_false',
                    help='write the bag uncompressed (default: zstd chunks, about a fifth of '
                    'the size)')
    ap.add_argument('--zstd', action='store_true', help=argparse.SUPPRESS)   # the default now
    ap.add_argument('--run-dir', help='run folder (default: runs/<scenario>-<time>-<pid>)')
    ap.add_argument('--progress-every', type=float, default=5.0, help='wall s between lines')
    ap.add_argument('--quiet', action='store_true')
    ap.add_argument('--tick-path', choices=('fast', 'typed'), default='fast',
                    help="how the sim and the agents move the per-tick messages: 'fast' (our "
                    "CDR codec, a wait set without an executor) or 'typed' (rclpy's "
                    'serialization and executor, the fallback)')
    ap.add_argument('--scheduling', choices=('normal', 'batch'), default='normal',
                    help="the scheduling policy of the sim, the agents and the recorder: "
                    "'normal' (SCHED_OTHER, the default) or 'batch' (SCHED_BATCH: a woken agent "
                    'does not preempt the sim mid-tick: faster lock-step on a machine the mission '
                    'has to itself, but a busy one then runs it at about a third of the pace; '
                    'docs/architecture.md)')
    ap.add_argument('--auth-key', metavar='FILE', help='the key file that seals the per-tick '
                    'traffic and the mission (owner-only mode; python -m swarmlift_sandbox.auth '
                    'new FILE makes one); default: a new secret in the run folder')
    ap.add_argument('--no-auth', dest='auth', action='store_false',
                    help='send and take unsealed messages (anything on the network may then '
                    'steer an agent)')
    ap.add_argument('--foxglove', nargs='?', type=int, const=viewer.DEFAULT_PORT, metavar='PORT',
                    help='serve the mission live over the Foxglove WebSocket protocol on '
                    f'ws://127.0.0.1:PORT (default port {viewer.DEFAULT_PORT})')
    args = ap.parse_args(argv)
    args.kill_agent = [(int(k), t) for k, t in args.kill_agent]
    args.restart_agent = [(int(k), t) for k, t in args.restart_agent]
    args.cut_link = [(int(k), t) for k, t in args.cut_link]
    args.restore_link = [(int(k), t) for k, t in args.restore_link]
    return args


def check_args(args: argparse.Namespace, sc: Scenario) -> list[str]:
    """Every problem of the command line against the scenario (empty: fine)."""
    problems = [p for p in (check_duration(args.duration, '--duration'),
                            speed_problem(args.max_speed, args.realtime)) if p]
    problems += rate_problems(sc, {'--clock-rate': args.clock_rate,
                                   '--payload-rate': args.payload_rate,
                                   '--marker-rate': args.marker_rate})
    if args.discovery != 'subnet' and not args.hosts:
        problems.append('--discovery needs --hosts (on one host discovery stays on loopback)')
    if (args.cut_link or args.restore_link) and not args.hosts:
        problems.append('--cut-link and --restore-link need --hosts (agents on hosts of their '
                        'own, linked by a network that can be cut)')
    if args.hosts and sc.physics.n > hosts.MAX_AGENTS:
        problems.append(f'--hosts: room for {hosts.MAX_AGENTS} agents, the scenario has '
                        f'{sc.physics.n}')
    for flag, pairs in (('--kill-agent', args.kill_agent),
                        ('--restart-agent', args.restart_agent),
                        ('--cut-link', args.cut_link), ('--restore-link', args.restore_link)):
        for k, t in pairs:
            if not 1 <= k <= sc.physics.n:
                problems.append(f'{flag}: agent {k} does not exist (1..{sc.physics.n})')
            if not math.isfinite(t) or t < 0:
                problems.append(f'{flag} {k}: the time must be >= 0 s, got {t!r}')
    if args.foxglove is not None and not 1024 <= args.foxglove <= 65535:
        problems.append(f'--foxglove: the port must be 1024..65535, got {args.foxglove}')
    if args.auth and args.auth_key:
        try:
            auth.read_secret(args.auth_key)
        except auth.AuthError as exc:
            problems.append(f'--auth-key: {exc}')
    need = MIN_FREE_RECORDED if args.record else MIN_FREE
    if args.run_dir:
        problems += filter(None, [new_folder_problem(args.run_dir, need)])
    else:
        problem = files.folder_problem(runs_root(), need)
        if problem:
            problems.append(f'the runs folder {runs_root()}: {problem}')
    return problems


def space_warning(args: argparse.Namespace, sc: Scenario) -> str | None:
    """A warning when the bag of the whole mission will not fit where it goes (the mission
    then stops when the disk is full)."""
    if not args.record:
        return None
    duration = sc.duration if args.duration is None else args.duration
    need = BAG_RATE[args.compress] * sc.physics.n * duration / 60 * 1e6
    free = files.free_bytes(args.run_dir or runs_root())
    if 0 <= free < need:
        return f'{files.megabytes(free)} free where the run goes, and the bag of this mission ' \
            f'takes about {files.megabytes(int(need))}: it stops when the disk is full'
    return None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f'run_mission: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    problems = check_args(args, sc)
    problems += filter(None, [files.open_files_problem()])
    if problems:
        for p in problems:
            print(f'run_mission: error: {p}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    warning = space_warning(args, sc)
    if warning:
        print(f'run_mission: warning: {warning}', file=sys.stderr)
    if args.foxglove is not None and viewer.SOCKET_ENV not in os.environ:
        try:   # on the machine's loopback: before this process isolates itself
            viewer.start_server(args.foxglove)
        except viewer.ViewerError as exc:
            print(f'run_mission: error: --foxglove: {exc}', file=sys.stderr)
            return ExitCode.BAD_INPUT
    busy = [] if args.hosts else running_sims()
    if busy:
        print(f'run_mission: error: a sim already runs in the network of scripts/rosnet (pid '
              f'{busy[0]}); one mission at a time per network: stop it, or `scripts/rosnet '
              'down` first', file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        isolate(args.hosts)
    except isolation.IsolationError as exc:   # no namespace, or no room for its profile
        print(f'run_mission: error: {exc}', file=sys.stderr)
        return ExitCode.PROCESS_FAILED
    stop_on_signals()
    return Launcher(sc, args).run()


def isolate(own_namespace: bool) -> None:
    """Return once this process runs isolated, re-executing it into a namespace if need be:
    a fresh one of its own (--hosts, whose switch and hosts are made there), else the
    scripts/rosnet network when one is up."""
    if own_namespace and os.environ.pop(OWN_NAMESPACE, '') != '1':
        isolation.exec_isolated(sys.orig_argv, extra_env={OWN_NAMESPACE: '1'})
    isolation.ensure_isolated()   # isolated already with --hosts: Ctrl-C made to work


def running_sims() -> list[int]:
    """PIDs of the sims in the network of scripts/rosnet that this launcher would join."""
    if isolation.is_isolated():
        return []
    net = rosnet.current()
    return [] if net is None else [pid for pid, what in net.members() if what.startswith(
        ('sim_node.sim_ros', 'swarmlift_bringup.by_hand sim'))]


if __name__ == '__main__':
    sys.exit(main())
