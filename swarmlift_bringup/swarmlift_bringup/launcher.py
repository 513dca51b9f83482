"""Launch a mission: the sim, one process per agent and the recorder, in a network of their own.

All of them run inside one loopback-only network namespace; the launcher prints progress and
the run summary.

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
finished or recovered as far as the disk allows; 6 the mission completed but its bags miss
messages of the topics the sim sends every period (a recorder stalled past ``--recorder-wait``,
or was killed): what is missing is said, in status.json too; 130 interrupted (Ctrl-C or
SIGTERM).

The modules: ``config`` (the mission's typed configuration, which the flags build),
``processes`` (names, command lines, exits), ``monitor`` (what the sim says), ``supervisor``
(the mission, start to end) with ``runfiles`` and ``ending``; this one is the command line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from swarmlift import files
from swarmlift.engines import ENGINES
from swarmlift.exitcodes import ExitCode
from swarmlift.scenario import Scenario, ScenarioError, with_changes, with_flags
from swarmlift.scenario_checks import check_duration, check_positive
from swarmlift_bringup.config import MissionConfig
from swarmlift_bringup.node_params import rate_problems, speed_problem
from swarmlift_bringup.supervisor import Supervisor
from swarmlift_ros.process import stop_on_signals
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import auth, hosts, isolation, rosnet
from swarmlift_sandbox.runfolder import (
    MIN_FREE,
    MIN_FREE_RECORDED,
    new_folder_problem,
    runs_root,
)
from swarmlift_viewer import viewer

# set for the launcher's own re-exec into a fresh namespace (--hosts): the switch and the hosts
# are made there, never in a namespace others share (the test suite's, scripts/rosnet's)
OWN_NAMESPACE = 'SWARMLIFT_LAUNCHER_OWN_NETNS'


# MB per agent and sim minute of a recorded bag, measured on case 1 (docs/machine-faults.md):
# the warning when the whole mission will not fit
BAG_RATE = {True: 2.1, False: 6.3}   # compressed or not: 14.5 and 44.1 MB / min at n = 7


def _mission_flags(ap) -> None:
    """Add the flags of what flies, and how the sim paces it."""
    ap.add_argument('scenario', nargs='?', default='case1_obstacle',
                    help='scenario file or shipped name (default: case1_obstacle)')
    ap.add_argument('--duration', type=float, help='sim seconds (default: the scenario)')
    ap.add_argument('--law', help="every agent's law (swarmlift.laws: a name, module:Class or "
                    "file.py:Class; default: the scenario's, the paper's unless it says)")
    ap.add_argument('--engine', choices=ENGINES, help="the physics engine (swarmlift.engines; "
                    "default: the scenario's physics.engine, lumped unless it says)")
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='change one scenario key (dotted, the value as YAML), e.g. '
                    "--set 'failures=[{agent: 3, at: 12}]'; may be given again")
    ap.add_argument('--wait-for-goals', action='store_true',
                    help="fly no goal of the scenario's: the swarm holds (on the ground, or "
                    'where it starts) until scripts/goto or the Transport action gives it one '
                    '(the ground station starts with the mission; the robust law flies goals)')
    ap.add_argument('--realtime', action='store_true', help='pace the sim with the wall clock')
    ap.add_argument('--max-speed', type=float, metavar='X',
                    help='lock-step, but at most X times real time (to watch it, or to act '
                    'beside it); the trajectory is the same at any pace')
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


def _failures_flags(ap) -> None:
    """Add the flags of failures injected at chosen sim times."""
    ap.add_argument('--kill-agent', nargs=2, action='append', default=[], metavar=('K', 'T'),
                    type=float, help="SIGKILL agent K's process at sim time T (repeatable)")
    ap.add_argument('--restart-agent', nargs=2, action='append', default=[],
                    metavar=('K', 'T'), type=float,
                    help="start agent K's process again at sim time T (repeatable)")
    ap.add_argument('--cut-link', nargs=2, action='append', default=[], metavar=('K', 'T'),
                    type=float, help="--hosts: take agent K's link down at sim time T "
                    '(repeatable)')
    ap.add_argument('--restore-link', nargs=2, action='append', default=[],
                    metavar=('K', 'T'), type=float,
                    help="--hosts: bring agent K's link up again at sim time T (repeatable)")


def _network_flags(ap) -> None:
    """Add the flags of where the processes run, and how their traffic is sealed."""
    ap.add_argument('--hosts', action='store_true',
                    help='every agent on an emulated host of its own (a network namespace with '
                    "a veth into one bridge, 198.18.0.0/24), the sim on the bridge's; DDS over "
                    'UDP with multicast discovery on the subnet, as on a LAN')
    ap.add_argument('--discovery', choices=hosts.DISCOVERY, default='subnet',
                    help="--hosts: how the participants find each other: 'subnet' (multicast, "
                    "the default), 'server' (a Fast DDS discovery server on the sim's host, "
                    "ROS_DISCOVERY_SERVER) or 'peers' (ROS_STATIC_PEERS: the sim's host knows "
                    "every agent's, each agent's the sim's; no multicast)")
    ap.add_argument('--auth-key', metavar='FILE', help='the key file that seals the per-tick '
                    'traffic and the mission (owner-only mode; python -m swarmlift_sandbox.auth '
                    'new FILE makes one); default: a new secret in the run folder')
    ap.add_argument('--no-auth', dest='auth', action='store_false',
                    help='send and take unsealed messages (anything on the network may then '
                    'steer an agent)')


def _output_flags(ap) -> None:
    """Add the flags of the run folder, the bag, the observer topics and the progress lines."""
    ap.add_argument('--no-record', dest='record', action='store_false',
                    help='do not record run.mcap')
    ap.add_argument('--no-compress', dest='compress', action='store_false',
                    help='write the bag uncompressed (default: zstd chunks, a fifth to a third of '
                    'the size)')
    ap.add_argument('--zstd', action='store_true', help=argparse.SUPPRESS)   # the default now
    ap.add_argument('--recorder-wait', type=float, default=20.0, metavar='S',
                    help='lock-step: wall s the sim waits for a recorder that stalls (stopped, '
                    'starved) while its process lives (default 20); past it the run goes on, '
                    'and says what the bag misses (exit 6)')
    ap.add_argument('--run-dir', help='run folder (default: runs/<scenario>-<time>-<pid>)')
    ap.add_argument('--clock-rate', type=float, default=10.0,
                    help='Hz of /clock in sim time (default 10; at most the control rate). The '
                    'law runs on the state stamps; every /clock message wakes every node')
    ap.add_argument('--payload-rate', type=float, default=100.0,
                    help='Hz of /payload/state in sim time (default 100)')
    ap.add_argument('--marker-rate', type=float, default=30.0,
                    help='Hz of the 3D scene on /swarm/markers in sim time (default 30; 0: off)')
    ap.add_argument('--foxglove', nargs='?', type=int, const=viewer.DEFAULT_PORT, metavar='PORT',
                    help='serve the mission live over the Foxglove WebSocket protocol on '
                    f'ws://127.0.0.1:PORT (default port {viewer.DEFAULT_PORT})')
    ap.add_argument('--progress-every', type=float, default=5.0, help='wall s between lines')
    ap.add_argument('--quiet', action='store_true')


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Return the command line's arguments (argparse exits 2 on a bad one)."""
    ap = argparse.ArgumentParser(prog='run_mission', description=__doc__.splitlines()[0],
                                 epilog='exit codes: 0 complete; 1 a process failed; 2 bad '
                                 'input; 3 complete, a bag had to be recovered; 4 the sim died; '
                                 '5 a file could not be written (disk full or read-only); '
                                 '6 complete, but the bags miss messages (said in status.json); '
                                 '130 interrupted')
    _mission_flags(ap)
    _failures_flags(ap.add_argument_group('failures'))
    _network_flags(ap.add_argument_group('network'))
    _output_flags(ap.add_argument_group('output'))
    args = ap.parse_args(argv)
    args.kill_agent = [(int(k), t) for k, t in args.kill_agent]
    args.restart_agent = [(int(k), t) for k, t in args.restart_agent]
    args.cut_link = [(int(k), t) for k, t in args.cut_link]
    args.restore_link = [(int(k), t) for k, t in args.restore_link]
    return args


def check_args(args: argparse.Namespace, sc: Scenario) -> list[str]:
    """Every problem of the command line against the scenario (empty: fine)."""
    problems = [p for p in (check_duration(args.duration, '--duration'),
                            check_positive(args.recorder_wait, '--recorder-wait'),
                            speed_problem(args.max_speed, args.realtime)) if p]
    problems += rate_problems(sc, {'--clock-rate': args.clock_rate,
                                   '--payload-rate': args.payload_rate,
                                   '--marker-rate': args.marker_rate})
    if args.discovery != 'subnet' and not args.hosts:
        problems.append('--discovery needs --hosts (on one host discovery stays on loopback)')
    if args.hosts and args.discovery == 'peers' and args.record:
        # the recorder on the sim's host matches none of the sim's topics then, and the sim
        # waits for it: refused, not a silent empty bag (docs/known-limits.md)
        problems.append("--discovery peers: the recorder finds none of the sim's topics; add "
                        '--no-record')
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
    """Return a warning when the whole mission's bag will not fit where it goes, or None.

    The mission then stops when the disk is full.
    """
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
    """Run a mission from the command line (``scripts/run_mission``); return its exit code."""
    args = parse_args(argv)
    try:
        sc = with_flags(load_scenario(args.scenario), args.law, args.engine, args.set)
        if args.wait_for_goals:
            sc = with_changes(sc.raw, {'mission.wait_for_goals': True}, sc.source)
    except ScenarioError as exc:
        print(f'run_mission: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    problems = check_args(args, sc)
    problems += filter(None, [files.open_files_problem()])
    if problems:
        for p in problems:
            print(f'run_mission: error: {p}', file=sys.stderr)
        return ExitCode.BAD_INPUT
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
    # once isolated: the process re-executes itself into its namespace, and said it twice
    warning = space_warning(args, sc)
    if warning:
        print(f'run_mission: warning: {warning}', file=sys.stderr)
    stop_on_signals()
    return Supervisor(sc, MissionConfig.from_args(args)).run()


def isolate(own_namespace: bool) -> None:
    """Return once this process runs isolated, re-executing it into a namespace if need be.

    A fresh one of its own (--hosts, whose switch and hosts are made there), else the
    scripts/rosnet network when one is up.
    """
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
