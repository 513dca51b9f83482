"""Launch a mission: the sim node, one agent process per agent (and the recorder), all inside
one loopback-only network namespace; print progress and the run summary.

    scripts/run_mission [SCENARIO] [--kill-agent K --at T] [--restart-agent K --at T] ...

Every process is started by swarmlift.procs in its own process group and stopped by its PGID
on exit, Ctrl-C or a crash. The run folder (``runs/<scenario>-<time>/``, and ``runs/latest``)
holds the parameter files, logs, ``pids.json`` (for scripts/kill_agent), the sim's
``trajectory.npz`` and ``summary.json``, and the bag.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import signal
import sys
import time

import yaml

from agent_node.controller import PARAM_SCALARS, PARAM_VECTORS
from swarmlift import isolation
from swarmlift.files import write_atomic
from swarmlift.procs import ProcessGroup
from swarmlift.scenario import ROOT, Scenario, ScenarioError, load

RUNS = ROOT / 'runs'


def agent_params(sc: Scenario, k: int) -> dict:
    """The params file of agent k (1-based): the scenario's law, nothing about the payload's
    state. Floats are written with repr, so they load back bit for bit."""
    c = sc.control
    prm = {'use_sim_time': True, 'agent_id': k, 'control_period': sc.control_period}
    prm.update({n: [float(v) for v in getattr(c, n)] for n in PARAM_VECTORS})
    prm.update({n: float(getattr(c, n)) for n in PARAM_SCALARS})
    return {f'/agent_{k}/agent': {'ros__parameters': prm}}


def sim_params(sc: Scenario, run_dir: pathlib.Path, mode: str, duration: float,
               clock_rate: float, record: bool) -> dict:
    return {'/sim': {'ros__parameters': {
        'scenario': str(run_dir / 'scenario.yaml'), 'mode': mode, 'duration': float(duration),
        'loss_timeout': sc.loss_timeout, 'run_dir': str(run_dir),
        'clock_rate': float(clock_rate), 'wait_for_recorder': bool(record)}}}


def agent_argv(run_dir: pathlib.Path, k: int) -> list[str]:
    return [sys.executable, '-m', 'agent_node.agent_ros', '--ros-args', '-r',
            f'__ns:=/agent_{k}', '--params-file', str(run_dir / f'agent_{k}.yaml')]


def sim_argv(run_dir: pathlib.Path) -> list[str]:
    return [sys.executable, '-m', 'sim_node.sim_ros', '--ros-args', '--params-file',
            str(run_dir / 'sim.yaml')]


def recorder_argv(run_dir: pathlib.Path, sc: Scenario, zstd: bool) -> list[str]:
    return [sys.executable, '-m', 'swarmlift.recorder', '--out', str(run_dir / 'run.mcap'),
            '--swarm-size', str(sc.physics.n), '--scenario', str(run_dir / 'scenario.yaml')] + \
        (['--zstd'] if zstd else [])


class Launcher:
    def __init__(self, sc: Scenario, args: argparse.Namespace) -> None:
        self.sc = sc
        self.args = args
        self.procs = ProcessGroup()
        stamp = time.strftime('%Y%m%d-%H%M%S')
        self.run_dir = pathlib.Path(args.run_dir) if args.run_dir else \
            RUNS / f'{sc.name}-{stamp}-{os.getpid()}'
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / 'requests').mkdir(exist_ok=True)
        self.duration = args.duration or sc.duration
        self.kills = sorted((t, k) for k, t in args.kill_agent)
        self.restarts = sorted((t, k) for k, t in args.restart_agent)
        for f in sc.failures:
            self.kills.append((f.at, f.agent))
            if f.restart_at is not None:
                self.restarts.append((f.restart_at, f.agent))
        self.kills.sort()
        self.restarts.sort()
        self.killed_by_us: set[str] = set()
        self.sim_time = 0.0
        self.payload_err = math.nan
        self.lost: set[int] = set()
        self.log = {}

    def _log(self, name: str):
        f = open(self.run_dir / f'{name}.log', 'ab')
        self.log[name] = f
        return f

    def _write_files(self) -> None:
        sc = self.sc
        mode = 'realtime' if self.args.realtime else 'lockstep'
        # the scenario as merged and validated: what the sim runs and the bag keeps
        (self.run_dir / 'scenario.yaml').write_text(yaml.safe_dump(sc.raw, sort_keys=False))
        (self.run_dir / 'sim.yaml').write_text(
            yaml.safe_dump(sim_params(sc, self.run_dir, mode, self.duration,
                                      self.args.clock_rate, self.args.record)))
        for k in range(1, sc.physics.n + 1):
            (self.run_dir / f'agent_{k}.yaml').write_text(yaml.safe_dump(agent_params(sc, k)))
        write_atomic(self.run_dir / 'env.json', json.dumps(
            {k: os.environ[k] for k in isolation.ros_env() if k in os.environ} |
            {'launcher_pid': os.getpid()}, indent=1))
        latest = RUNS / 'latest'
        if self.run_dir.parent == RUNS:
            if latest.is_symlink() or latest.exists():
                latest.unlink()
            latest.symlink_to(self.run_dir.name)

    def _write_pids(self) -> None:
        pids = {name: c.pid for name, c in self.procs.children.items() if c.alive()}
        write_atomic(self.run_dir / 'pids.json', json.dumps(pids, indent=1))

    def start_agent(self, k: int) -> None:
        name = f'agent_{k}'
        self.procs.start(name, agent_argv(self.run_dir, k), stdout=self._log(name),
                         stderr=subprocess_stdout())
        self.killed_by_us.discard(name)
        self._write_pids()

    def kill_agent(self, k: int) -> None:
        name = f'agent_{k}'
        if name in self.procs.children and self.procs.children[name].alive():
            self.killed_by_us.add(name)
            self.procs.signal(name, signal.SIGKILL)
            self.say(f'killed agent {k} (SIGKILL, pid {self.procs.children[name].pid}) at '
                     f't = {self.sim_time:.2f} s')

    def say(self, text: str) -> None:
        if not self.args.quiet:
            print(f'[run_mission] {text}', flush=True)

    def run(self) -> int:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        from payload_msgs.msg import SimEvent
        from sim_node.sim_ros import SIM_STATUS
        from swarmlift import qos

        self._write_files()
        n = self.sc.physics.n
        self.say(f'scenario {self.sc.name}: n = {n}, {self.duration:.0f} s, run folder '
                 f'{self.run_dir}')
        if self.args.record:
            self.procs.start('recorder', recorder_argv(self.run_dir, self.sc, self.args.zstd),
                             stdout=self._log('recorder'), stderr=subprocess_stdout())
        for k in range(1, n + 1):
            self.start_agent(k)
        self.procs.start('sim', sim_argv(self.run_dir), stdout=self._log('sim'),
                         stderr=subprocess_stdout())
        self._write_pids()

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = qos.LeanNode('run_mission_monitor')
        ex = SingleThreadedExecutor()
        ex.add_node(node)

        def on_clock(msg):
            self.sim_time = msg.clock.sec + msg.clock.nanosec * 1e-9

        def on_diagnostics(msg):
            # the sim's once-a-second status; the payload error is the sim's to know
            for status in msg.status:
                if status.name == SIM_STATUS:
                    values = {kv.key: kv.value for kv in status.values}
                    self.payload_err = float(values.get('payload_position_error', 'nan'))
                    self.sim_time = max(self.sim_time, float(values.get('sim_time', 0.0)))

        def on_event(msg):
            if msg.kind == SimEvent.AGENT_LOST:
                self.lost.add(msg.agent_id)
                self.say(f'sim: agent {msg.agent_id} lost at t = '
                         f'{msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9:.2f} s')
            elif msg.kind == SimEvent.AGENT_RECOVERED:
                self.lost.discard(msg.agent_id)
                self.say(f'sim: agent {msg.agent_id} live again')

        # /clock only while a kill or a restart waits for its sim time: otherwise the sim's
        # once-a-second status is enough for the progress line, and the monitor stays asleep
        clock_sub = node.create_subscription(Clock, '/clock', on_clock, qos.CLOCK) \
            if self.kills or self.restarts else None
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos.EVENTS)
        node.create_subscription(SimEvent, '/sim/events', on_event, qos.EVENTS)
        wall0 = time.monotonic()
        last_print = 0.0
        code = 1
        next_look = 0.0
        try:
            while True:
                # woken by events, the sim's status and (while a kill or restart waits) /clock;
                # the monitor is one more process on the sim's cores, so it looks around at
                # most 10 times a second
                ex.spin_once(timeout_sec=0.1)
                now = time.monotonic()
                if now < next_look and not self.kills and not self.restarts:
                    continue
                next_look = now + 0.1
                while self.kills and self.sim_time >= self.kills[0][0]:
                    self.kill_agent(self.kills.pop(0)[1])
                while self.restarts and self.sim_time >= self.restarts[0][0]:
                    k = self.restarts.pop(0)[1]
                    self.say(f'restarting agent {k} at t = {self.sim_time:.2f} s')
                    self.start_agent(k)
                if clock_sub is not None and not self.kills and not self.restarts:
                    node.destroy_subscription(clock_sub)
                    clock_sub = None
                for req in sorted((self.run_dir / 'requests').glob('start_*')):
                    k = int(req.name.split('_')[1])
                    req.unlink()
                    if not self.procs.children[f'agent_{k}'].alive():
                        self.say(f'start request: agent {k}')
                        self.start_agent(k)
                now = time.monotonic()
                if now - last_print >= self.args.progress_every:
                    last_print = now
                    rtf = self.sim_time / max(now - wall0, 1e-9)
                    self.say(f't = {self.sim_time:7.2f} / {self.duration:.0f} s  rtf {rtf:5.2f}'
                             f'  payload error {self.payload_err:6.2f} m  agents live '
                             f'{n - len(self.lost)}/{n}')
                sim = self.procs.children['sim']
                if not sim.alive():
                    code = sim.popen.returncode
                    break
                crashed = [name for name, c in self.procs.children.items()
                           if name.startswith('agent_') and not c.alive() and
                           name not in self.killed_by_us and c.popen.returncode not in
                           (0, -signal.SIGKILL, -signal.SIGTERM, -signal.SIGINT)]
                if crashed:
                    rc = self.procs.children[crashed[0]].popen.returncode
                    self.say(f'{crashed[0]} crashed (exit {rc}); see '
                             f'{self.run_dir}/{crashed[0]}.log')
                    code = 1
                    break
        except KeyboardInterrupt:
            self.say('interrupted: stopping every process')
            code = 130
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            # the recorder last, so that it takes everything the others sent
            for name in [m for m in self.procs.children if m != 'recorder']:
                self.procs.signal(name, signal.SIGINT)
            for name in [m for m in self.procs.children if m != 'recorder']:
                self.procs.stop(name)
            self.procs.stop_all()
            for f in self.log.values():
                f.close()
            write_atomic(self.run_dir / 'pids.json', '{}')
        if code != 0:
            if code != 130:
                self.say(f'sim exited with {code}; see {self.run_dir}/sim.log')
            return code
        summary = json.loads((self.run_dir / 'summary.json').read_text())
        print(f'--- run summary: {self.sc.name} (distributed, {n} agent processes) ---')
        from swarmlift.metrics import Summary
        for line in Summary(**summary['summary']).lines():
            print(line)
        print(f'run folder: {self.run_dir}')
        if self.args.record:
            print(f'bag: {self.run_dir / "run.mcap"}')
        return 0


def subprocess_stdout():
    import subprocess
    return subprocess.STDOUT


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='run_mission', description=__doc__.splitlines()[0])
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
    ap.add_argument('--realtime', action='store_true', help='pace the sim with the wall clock')
    ap.add_argument('--no-record', dest='record', action='store_false',
                    help='do not record run.mcap')
    ap.add_argument('--zstd', action='store_true', help='zstd-compress the bag')
    ap.add_argument('--run-dir', help='run folder (default: runs/<scenario>-<time>-<pid>)')
    ap.add_argument('--progress-every', type=float, default=5.0, help='wall s between lines')
    ap.add_argument('--quiet', action='store_true')
    args = ap.parse_args(argv)
    args.kill_agent = [(int(k), t) for k, t in args.kill_agent]
    args.restart_agent = [(int(k), t) for k, t in args.restart_agent]
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        sc = load(args.scenario)
    except ScenarioError as exc:
        print(f'run_mission: error: {exc}', file=sys.stderr)
        return 2
    for k, _ in args.kill_agent + args.restart_agent:
        if not 1 <= k <= sc.physics.n:
            print(f'run_mission: error: agent {k} does not exist (1..{sc.physics.n})',
                  file=sys.stderr)
            return 2
    isolation.ensure_isolated()
    signal.signal(signal.SIGTERM, _terminate)
    return Launcher(sc, args).run()


def _terminate(signum, frame):
    raise KeyboardInterrupt


if __name__ == '__main__':
    sys.exit(main())
