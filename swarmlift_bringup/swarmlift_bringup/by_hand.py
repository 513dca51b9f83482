"""Run one node per terminal, as ``ros2 run`` starts it: scripts/sim_node and agent_node.

The front ends of scripts/sim_node and scripts/agent_node (scripts/recorder is
swarmlift_bags.recorder itself).

    scripts/sim_node [SCENARIO] [--lockstep | --realtime] [--duration S] [--wait-for-recorder]
    scripts/agent_node K [--scenario S | --params-file F] [--cmd-subscribers N]

Each runs in the foreground with its log on the terminal; Ctrl-C stops it cleanly. Started
while ``scripts/rosnet up`` holds a network, each joins it, so nodes started in separate
terminals see each other; otherwise each makes a namespace of its own (and sees nobody). Extra
ROS arguments go after ``--ros-args``, as with ``ros2 run``.

Started in a network of scripts/rosnet, the sim and the agents seal their traffic with the
network's secret (swarmlift_sandbox.auth); --auth-key names another, --no-auth sends it unsealed.

A lock-step sim waits, saying whom it waits for, until every agent of the scenario is in, then
flies; an agent started late, or again after Ctrl-C, joins as a restarted agent does.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile

import yaml

from sim_node.settings import Mode
from swarmlift.exitcodes import ExitCode
from swarmlift.files import InputError, read_yaml
from swarmlift.metrics import summary_lines
from swarmlift.scenario import ScenarioError
from swarmlift.scenario_checks import check_duration
from swarmlift_bringup.node_params import agent_params, rate_problems, sim_params, speed_problem
from swarmlift_ros.process import leave
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import auth, isolation, rosnet
from swarmlift_sandbox.runfolder import MIN_FREE, RunFolder, new_folder_problem

HAND_STARTUP_TIMEOUT = 600.0  # wall s a sim started by hand waits for its agents


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Return the script's own arguments, and ``--ros-args ...`` (everything from it on)."""
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def add_auth_flags(ap: argparse.ArgumentParser) -> None:
    """Add --auth-key and --no-auth to a node script's arguments."""
    ap.add_argument('--auth-key', metavar='FILE', help="the run's key file (owner-only mode): "
                    "sim and agents seal their traffic with it (default: the network's, "
                    'made by scripts/rosnet up)')
    ap.add_argument('--no-auth', dest='auth', action='store_false',
                    help='send and take unsealed messages')


def auth_key(args: argparse.Namespace, problems: list[str]) -> str:
    """Return the key file a node seals with ('' : none); add its problem to ``problems``."""
    if not args.auth:
        return ''
    key = args.auth_key or rosnet.network_key()
    if key:
        try:
            auth.read_secret(key)
        except auth.AuthError as exc:
            problems.append(f'--auth-key: {exc}')
        key = str(pathlib.Path(key).resolve())
    return key


def _fail(prog: str, problems: list[str]) -> int:
    for p in problems:
        print(f'{prog}: error: {p}', file=sys.stderr)
    return ExitCode.BAD_INPUT


def _sim_parser() -> argparse.ArgumentParser:
    """Return the parser of ``scripts/sim_node``'s own arguments."""
    ap = argparse.ArgumentParser(prog='sim_node', description='the physics node in the '
                                 'foreground; Ctrl-C stops it', epilog='ROS arguments go '
                                 'after --ros-args (e.g. -p loss_timeout:=1.0)')
    ap.add_argument('scenario', nargs='?', default='case1_obstacle',
                    help='scenario file or shipped name (default: case1_obstacle)')
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument('--lockstep', dest='mode', action='store_const',
                      const=Mode.LOCKSTEP.value, help='wait for every answer (the default)')
    mode.add_argument('--realtime', dest='mode', action='store_const',
                      const=Mode.REALTIME.value, help='pace the sim with the wall clock')
    ap.add_argument('--max-speed', type=float, metavar='X',
                    help='lock-step, but at most X times real time')
    ap.add_argument('--duration', type=float, help='sim seconds (default: the scenario)')
    ap.add_argument('--clock-rate', type=float, default=10.0, help='Hz of /clock (default 10)')
    ap.add_argument('--payload-rate', type=float, default=100.0,
                    help='Hz of /payload/state (default 100)')
    ap.add_argument('--marker-rate', type=float, default=30.0,
                    help='Hz of the 3D scene on /swarm/markers in sim time (default 30; 0: off)')
    ap.add_argument('--wait-for-recorder', action='store_true',
                    help='fly only once a recorder records every topic (start scripts/recorder '
                    'first), so that its bag has the run from tick 0')
    ap.add_argument('--startup-timeout', type=float, default=HAND_STARTUP_TIMEOUT,
                    help=f'wall s to wait for the agents (default {HAND_STARTUP_TIMEOUT:g})')
    ap.add_argument('--run-dir', help='folder for the events, trajectory and summary '
                    '(default: runs/<scenario>-<time>-<pid>)')
    add_auth_flags(ap)
    return ap


def _sim_problems(args: argparse.Namespace, sc) -> tuple[list[str], str]:
    """Return what is wrong with the sim's arguments, and the run's key file."""
    problems = [p for p in (check_duration(args.duration, '--duration'),
                            speed_problem(args.max_speed, args.mode == Mode.REALTIME.value))
                if p]
    problems += rate_problems(sc, {'--clock-rate': args.clock_rate,
                                   '--payload-rate': args.payload_rate,
                                   '--marker-rate': args.marker_rate})
    if not 0.1 <= args.startup_timeout <= 600:
        problems.append(f'--startup-timeout must be in [0.1, 600] s, got {args.startup_timeout}')
    key = auth_key(args, problems)
    if args.run_dir:
        problems += filter(None, [new_folder_problem(args.run_dir, MIN_FREE)])
    return problems, key


def sim(argv: list[str] | None = None) -> int:
    """Run the sim in the foreground (``scripts/sim_node``); return the exit code."""
    own, ros = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    args = _sim_parser().parse_args(own)
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        return _fail('sim_node', [str(exc)])
    problems, key = _sim_problems(args, sc)
    if problems:
        return _fail('sim_node', problems)
    isolation.ensure_isolated()
    run = RunFolder(args.run_dir) if args.run_dir else RunFolder.new(sc.name)
    run.create()
    run.scenario.write_text(yaml.safe_dump(sc.raw, sort_keys=False))
    duration = sc.duration if args.duration is None else args.duration
    run.sim_params.write_text(yaml.safe_dump(sim_params(
        sc, run.scenario, run.path, args.mode or Mode.LOCKSTEP.value, duration,
        args.clock_rate, args.payload_rate, args.wait_for_recorder, args.startup_timeout,
        auth_key_file=key, max_speed=args.max_speed or 0.0, marker_rate=args.marker_rate)))
    print(f'sim_node: scenario {sc.name}, n = {sc.physics.n}, {duration:g} s, '
          f'{args.mode or Mode.LOCKSTEP.value}; domain {os.environ["ROS_DOMAIN_ID"]}'
          f'; {"sealed with " + key if key else "unsealed"}; run folder {run.path}',
          flush=True)
    from sim_node import sim_ros  # the node's imports (numba) only once the checks passed
    try:
        code = sim_ros.run(args=['sim_node', '--ros-args', '--params-file',
                                 str(run.sim_params), *ros[1:]])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
        if not isinstance(exc.code, int) and exc.code is not None:
            print(exc.code, file=sys.stderr)
    if code == 0 and run.summary.exists():
        _print_summary(sc.name, run)
    return code


def _print_summary(name: str, run: RunFolder) -> None:
    """Print the summary the sim wrote to the run folder."""
    data = json.loads(run.summary.read_text())
    print(f'--- run summary: {name} (sim_node; agents started by hand) ---')
    for line in summary_lines(data):
        print(line)
    print(f'run folder: {run.path}')


def agent(argv: list[str] | None = None) -> int:
    """Run one agent in the foreground (``scripts/agent_node K``); return the exit code."""
    own, ros = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    ap = argparse.ArgumentParser(prog='agent_node', description='one agent in the foreground; '
                                 'Ctrl-C stops it', epilog='ROS arguments go after --ros-args')
    ap.add_argument('k', type=int, help='the agent (1-based): it runs in /agent_K')
    src = ap.add_mutually_exclusive_group()
    src.add_argument('--scenario', default='case1_obstacle',
                     help="take the law's gains from this scenario (default: case1_obstacle)")
    src.add_argument('--params-file', help='a ROS params file for node /agent_K/agent instead')
    ap.add_argument('--cmd-subscribers', type=int, default=1,
                    help='readers of cmd to match before the first command: 1 (the sim), 2 '
                    'when a recorder records (default 1)')
    add_auth_flags(ap)
    args = ap.parse_args(own)
    problems = []
    if args.k < 1:
        problems.append(f'K must be >= 1, got {args.k}')
    if not 0 <= args.cmd_subscribers <= 100:
        problems.append(f'--cmd-subscribers must be in [0, 100], got {args.cmd_subscribers}')
    params = None
    if args.params_file:
        params = pathlib.Path(args.params_file)
        try:
            read_yaml(params, 'parameter file')
        except InputError as exc:
            problems.append(f'--params-file {exc}')
    else:
        try:
            sc = load_scenario(args.scenario)
        except ScenarioError as exc:
            problems.append(str(exc))
        else:
            if not 1 <= args.k <= sc.physics.n:   # it would wait for a state for ever
                problems.append(f'there is no agent {args.k} in {args.scenario}: its agents '
                                f'are 1..{sc.physics.n}')
    key = auth_key(args, problems)
    if problems:
        return _fail('agent_node', problems)
    isolation.ensure_isolated()
    from agent_node import agent_ros  # the node's imports only once the checks passed
    with tempfile.TemporaryDirectory(prefix=f'agent_{args.k}-') as tmp:
        if params is None:
            params = pathlib.Path(tmp) / 'params.yaml'
            params.write_text(yaml.safe_dump(agent_params(sc, args.k, args.cmd_subscribers)))
        try:
            code = agent_ros.run(args=[
                'agent_node', '--ros-args', '-r', f'__ns:=/agent_{args.k}', '--params-file',
                str(params), '-p', f'agent_id:={args.k}', '-p',
                f'cmd_subscribers:={args.cmd_subscribers}',
                *(['-p', f'auth_key_file:={key}'] if key else []), *ros[1:]])
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else 1
    return code


def ground_station(argv: list[str] | None = None) -> int:
    """Run the ground station in the foreground (``scripts/ground_station``)."""
    own, ros = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    ap = argparse.ArgumentParser(prog='ground_station', description='The ground station: '
                                 "serves the Transport action for the network's mission "
                                 '(docs/delivery.md).')
    ap.add_argument('scenario', nargs='?', default='delivery',
                    help="the mission's scenario, file or shipped name (default: delivery)")
    ap.add_argument('--queue', action='store_true',
                    help='queue a goal behind the one flying rather than refuse it')
    add_auth_flags(ap)
    args = ap.parse_args(own)
    problems: list[str] = []
    try:
        sc_path = load_scenario(args.scenario).source
    except ScenarioError as exc:
        problems.append(str(exc))
        sc_path = ''
    key = auth_key(args, problems)
    if problems:
        return _fail('ground_station', problems)
    isolation.ensure_isolated()
    from swarmlift_bringup import ground_station as node
    try:
        return node.run(args=['ground_station', '--ros-args', '-p', f'scenario:={sc_path}',
                              '-p', f'auth_key_file:={key}', '-p',
                              f'queue:={str(args.queue).lower()}', '-p', 'use_sim_time:=true',
                              *ros[1:]])
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


NODES = {'sim': sim, 'agent': agent, 'ground_station': ground_station}

if __name__ == '__main__':
    if len(sys.argv) < 2 or sys.argv[1] not in NODES:
        sys.exit(f'usage: python -m swarmlift_bringup.by_hand {"|".join(NODES)} ...')
    which = sys.argv.pop(1)
    # the node's participant was left as it was: the process ends without tearing it down
    leave(NODES[which]())
