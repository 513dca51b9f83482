"""Supervise a mission from its start to its report.

Supervise a mission: start its processes, act on its schedule and requests, watch for
faults, stop everything, and report.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

from swarmlift.exitcodes import ExitCode
from swarmlift.failures import FailureEvent, FailureKind, FailureSchedule
from swarmlift.scenario import Scenario
from swarmlift_bringup.config import MissionConfig
from swarmlift_bringup.ending import EndingMixin
from swarmlift_bringup.monitor import Monitor
from swarmlift_bringup.processes import (
    DISCOVERY_SERVER,
    GROUND_STATION,
    RECORDER,
    RECORDER_DEADLINE,
    VIEWER,
    agent_argv,
    ground_station_argv,
    recorder_argv,
    sim_argv,
)
from swarmlift_bringup.runfiles import RunFilesMixin
from swarmlift_ros.process import STACKS, arm_exit_deadline
from swarmlift_sandbox import hosts
from swarmlift_sandbox.children import DEADLINE, ChildProcesses
from swarmlift_sandbox.runfolder import (
    RunFolder,
)
from swarmlift_viewer import viewer

# wall s a Ctrl-C waits for a just-started recorder to reach the sim, so that its bag can be
# summarized (twice the longest reach scripts/bench_recorder --restarts measures on a busy
# machine: docs/benchmarks.md)
RECORDER_CATCHUP = 20.0


# wall s the launcher itself has to end once it began stopping (its children take <= 9 s each)
LAUNCHER_EXIT_DEADLINE = 60.0


# wall s without a move of sim time, once flying, after which the launcher has every node write
# its threads' stacks to its log (process.STACKS): no wait of the sim lasts this long
STALL_DUMP = 30.0


class Supervisor(RunFilesMixin, EndingMixin):
    """One mission's supervisor: its processes, schedule, requests, faults and end."""

    def __init__(self, sc: Scenario, cfg: MissionConfig) -> None:
        self.sc = sc
        self.cfg = cfg
        self.n = sc.physics.n
        self.procs = ChildProcesses()
        self.run_folder = RunFolder(cfg.run_dir) if cfg.run_dir else RunFolder.new(sc.name)
        self.made_folder = not self.run_folder.path.exists()
        self.duration = sc.duration if cfg.duration is None else cfg.duration
        extra = [FailureEvent(t, k, FailureKind.LOSE) for k, t in cfg.kill_agent] + \
            [FailureEvent(t, k, FailureKind.RESTART) for k, t in cfg.restart_agent]
        self.schedule = FailureSchedule(sc.failures, extra)
        self.killed_by_us: set[str] = set()
        self.hosts: hosts.Hosts | None = None
        # (sim s, agent, up): link cuts and restores of the hosts layout, in time order
        self.link_events = sorted([(t, k, False) for k, t in cfg.cut_link] +
                                  [(t, k, True) for k, t in cfg.restore_link])
        self.recorder_starts = 0
        self.sim_time = 0.0  # as the monitor last heard it
        self.fault: str | None = None   # the first file the disk refused (ExitCode.WRITE_FAILED)
        # --hosts: the ROS environment of the sim's host (every agent's host has its own)
        self.host_env: dict[str, str] = {}
        self.key_file = ''   # the run's key file, once written (runfiles)
        self.failed: dict | None = None  # the process whose end failed the run (status.json)

    @property
    def run_dir(self):
        """Return the run folder's path."""
        return self.run_folder.path

    def say(self, text: str) -> None:
        """Print a line of the launcher's (unless --quiet)."""
        if not self.cfg.quiet:
            print(f'[run_mission] {text}', flush=True)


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
        """Return whether process ``name`` runs."""
        child = self.procs.children.get(name)
        return child is not None and child.alive()

    def start_agent(self, k: int) -> int:
        """Start agent k's process; return its PID."""
        # a restarted agent waits for the recorder's match only while one runs
        readers = None if self.alive(RECORDER) or not self.cfg.record else 1
        argv = agent_argv(self.run_folder, k, readers)
        if self.hosts is None:
            return self._start(f'agent_{k}', argv)
        host = self.hosts.agents[k]   # on its own host, with that host's ROS setting
        return self._start(f'agent_{k}', host.prefix() + argv,
                           env=hosts.host_env(host.addr, self.cfg.domain_id, self.cfg.discovery))

    def dump_stacks(self) -> None:
        """Have every node of ours write its threads' stacks to its log."""
        for name, child in self.procs.children.items():
            if child.alive() and name not in (RECORDER, DISCOVERY_SERVER, VIEWER):  # not ours
                try:
                    os.kill(child.pid, STACKS)
                except ProcessLookupError:
                    pass

    def set_link(self, k: int, up: bool, sim_time: float) -> None:
        """Take agent k's link down or up at sim time ``sim_time``."""
        self.hosts.set_link(k, up)
        self.say(f'{"restored" if up else "cut"} the link of agent {k} ({hosts.link(k)}) at '
                 f't = {sim_time:.2f} s')

    def start_recorder(self) -> int:
        """Start a recorder (a successor writes run.<i>.mcap); return its PID."""
        index = self.recorder_starts
        self.recorder_starts += 1
        return self._start(RECORDER, recorder_argv(self.run_folder, self.sc, self.cfg.compress,
                                                   index, os.environ.get(viewer.SOCKET_ENV, ''),
                                                   self.cfg.scheduling),
                           deadline=RECORDER_DEADLINE)

    def kill_agent(self, k: int, sim_time: float) -> None:
        """SIGKILL agent k's process at sim time ``sim_time``."""
        name = f'agent_{k}'
        if self.alive(name):
            self.killed_by_us.add(name)
            self.procs.signal(name, signal.SIGKILL)
            self.say(f'killed agent {k} (SIGKILL, pid {self.procs.children[name].pid}) at '
                     f't = {sim_time:.2f} s')

    # --- the run -------------------------------------------------------------------------------
    def run(self) -> int:
        """Fly the mission from start to report; return the exit code."""
        if self.cfg.hosts:
            # the launcher's namespace becomes the sim's host, with the switch
            self.hosts = hosts.Hosts(self.n)
            self.host_env = hosts.host_env(
                hosts.address(hosts.SIM_HOST), self.cfg.domain_id, self.cfg.discovery,
                [h.addr for h in self.hosts.agents.values()])
            # this process is on that host too (its namespace holds the switch): its own
            # isolation check and its monitor's participant read the host's environment
            os.environ.update(self.host_env)
        if not self._guarded(self.run_dir, self._write_files):
            self._unmake_folder()
            self.say(f'{self.fault}: nothing started')
            return int(ExitCode.WRITE_FAILED)
        if self.cfg.discovery == 'server':   # first: every participant is its client
            argv, env = hosts.discovery_server_argv()
            self._start(DISCOVERY_SERVER, argv, env=env)
        self.say(f'scenario {self.sc.name}: n = {self.n}, {self.duration:g} s, run folder '
                 f'{self.run_dir}')
        if self.cfg.record:
            self.start_recorder()
        if self.cfg.foxglove is not None and not self.cfg.record:
            # the recorder forwards what it records to the live view; without one, a relay
            self._start(VIEWER, viewer.relay_argv(os.environ[viewer.SOCKET_ENV]))
        # the sim first: its start-up (imports, the physics, its writers) is the longest, and
        # it waits for the agents anyway
        self._start('sim', sim_argv(self.run_folder))
        for k in range(1, self.n + 1):
            self.start_agent(k)
        if self.cfg.wait_for_goals:
            self.start_ground_station()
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
        """Watch the mission until the sim ends or an agent crashes; return the exit code.

        Meanwhile: scheduled failures, start requests and the progress line, at most ten times a
        second (the monitor shares the sim's cores).
        """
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
            self._do_what_is_due(monitor)
            self._answer_requests()
            now = time.monotonic()
            if now - last_print >= self.cfg.progress_every:
                last_print = now
                self._say_progress(monitor, now - wall0)
            if monitor.sim_time != self.sim_time and now - last_status >= 0.5:
                last_status = now
                self._write_status(monitor, now)
            self.sim_time = monitor.sim_time
            code = self._ending()
            if code is not None:
                return code

    def _do_what_is_due(self, monitor: Monitor) -> None:
        """Kill, restart and cut or restore links as scheduled up to the monitor's sim time."""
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

    def _say_progress(self, monitor: Monitor, wall: float) -> None:
        """Say the sim time, the real-time factor, the payload error and the agents live."""
        rtf = monitor.sim_time / max(wall, 1e-9)
        err = monitor.payload_err   # NaN until the sim's first status
        error = f'{err:6.2f} m' if math.isfinite(err) else 'not yet known'
        self.say(f't = {monitor.sim_time:7.2f} / {self.duration:g} s  rtf {rtf:5.2f}'
                 f'  payload error {error}  agents live {self.n - len(monitor.lost)}/{self.n}')

    def _write_status(self, monitor: Monitor, now: float) -> None:
        """Write status.json and, on hosts, a sample of the links' counters."""
        run = self.run_folder
        self._guarded(run / 'status.json', run.write_status, {
            'sim_time': monitor.sim_time, 'agents_live': self.n - len(monitor.lost),
            'recorder': self._recorder_status(monitor)})
        if self.hosts is not None:
            self._guarded(run.links, run.add_links, {
                't': monitor.sim_time, 'wall': now, 'links': self.hosts.counters()})

    def _recorder_status(self, monitor: Monitor) -> dict | None:
        """Return the live recorder's pid and the sim s its bag reaches, or None.

        The sim s is -1 while the bag has nothing of the sim yet.
        """
        rec = self.procs.children.get(RECORDER)
        if rec is None or not rec.alive():
            return None
        return {'pid': rec.pid, 'reaches': monitor.recorded.get(rec.pid, -1.0)}

    def _let_the_recorder_reach_the_sim(self, monitor: Monitor) -> None:
        """Give a recorder with nothing of the sim yet RECORDER_CATCHUP s to reach it.

        At a Ctrl-C: a recorder whose bag has nothing of the sim yet (restarted moments
        before) gets RECORDER_CATCHUP wall s at most to reach it, while everything flies on;
        a second Ctrl-C stops at once.
        """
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

    def _answer_requests(self) -> None:
        """Answer every start request: a bad one with its reason, never ending the mission.

        Start requests from scripts/start_agent (and the chaos test): each is answered, a
        bad one with its reason; none can end the mission.
        """
        for name, request in self.run_folder.pending_requests():
            try:
                ok, message, pid = self._start_on_request(name)
            except Exception as exc:  # noqa: BLE001 - a request must never end the mission
                ok, message, pid = False, f'could not start {name}: {exc}', None
            self.say(f'start request for {name}: {message}')
            self._guarded(request, self.run_folder.answer, request, ok, message, pid)

    def start_ground_station(self) -> int:
        """Start the ground station, the Transport action's server; return its pid."""
        return self._start(GROUND_STATION, ground_station_argv(self.run_folder, self.key_file))

    def _start_on_request(self, name: str) -> tuple[bool, str, int | None]:
        if name == GROUND_STATION:
            if self.alive(name):
                return True, f'the ground station is running (pid ' \
                    f'{self.procs.children[name].pid})', self.procs.children[name].pid
            pid = self.start_ground_station()
            return True, f'ground station started (pid {pid})', pid
        if name == RECORDER:
            if not self.cfg.record:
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


