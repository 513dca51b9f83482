"""recorder: record swarm topics to MCAP in rosbag2's layout (swarmlift_bags.bag).

    scripts/recorder [--out run.mcap] [--swarm-size N] [--topics /a /b ...] [--no-compress]
    (scripts/record is the same command)

Subscribes raw (serialized CDR) and writes the bytes as received, with the message's own stamp
as log time where its type has one (else the sim time of the newest ``/clock``) and the
sender's timestamp as publish time. The chunk in progress is closed every ``--flush-every``
wall seconds, so a SIGKILL loses at most that much. On SIGINT or SIGTERM it takes what is
still queued, finishes the file (summary, indexes, rosbag2 metadata) and prints the message
count of every topic, and its CPU per message.

It takes the messages without an executor (which makes a wait set, a generator and a task for
every message): a wait set on its subscriptions (swarmlift_ros.waitset, as on the tick path of
the sim and the agents), each ready subscription emptied at once; its periodic work (chunks,
reports, discovery, the live view) runs between two waits. scripts/bench_recorder prints the
CPU it spends per message.

Back-pressure: ten times a second the recorder reports on ``/diagnostics`` how far its bag
reaches: the oldest of the newest stamps of the topics the sim itself sends every tick (agent
states, ``/payload/state``) and of ``/clock`` (not the commands: a lost agent sends none).
Each topic has its own queue, so one topic's newest stamp says nothing of another's. A
lock-step sim does not run more than its ``recorder_lead`` ahead of any recorder that reports,
so a slow recorder slows the run instead of building a backlog that a SIGKILL would lose.

This module is the command line; the node is swarmlift_bags.recording.
"""

from __future__ import annotations

import argparse
import pathlib
import signal
import sys
import time
from typing import NoReturn

import rclpy
import yaml
from rclpy.signals import SignalHandlerOptions

from swarmlift.exitcodes import ExitCode
from swarmlift.files import disk_fault, folder_problem, make_folder
from swarmlift.scenario import ScenarioError
from swarmlift_bags.bag import SCENARIO_KEY
from swarmlift_bags.recording import RECORDER_EXIT_DEADLINE, Recorder, drain, finish, swarm_topics
from swarmlift_ros.process import (
    SCHEDULING,
    arm_exit_deadline,
    leave,
    prepare_node,
    set_scheduling,
)
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import rosnet
from swarmlift_sandbox.isolation import ensure_isolated, is_isolated, require_isolated
from swarmlift_sandbox.runfolder import RunFolder, latest, runs_root
from swarmlift_viewer import viewer


def out_problem(out: pathlib.Path) -> str | None:
    """Return what keeps ``out`` from being a new bag, or None.

    An existing file is refused, as ``ros2 bag record`` refuses an existing output: a second writer
    on a bag, the mission's own say, damages it.
    """
    if out.exists():
        return f'--out {out}: exists already (a bag? a second writer damages it); give a ' \
            'new file'
    problem = folder_problem(out.parent)
    return f'--out {out}: {problem}' if problem else None


def _parser() -> argparse.ArgumentParser:
    """Return the recorder's command-line parser."""
    ap = argparse.ArgumentParser(prog='record', description=__doc__.splitlines()[0])
    ap.add_argument('--join', metavar='RUN_DIR', default=str(latest()),
                    help='record the running mission of this run folder (default: runs/latest)'
                    "; started outside a mission's namespace, the recorder joins it (while "
                    'scripts/rosnet holds a network, it joins that instead)')
    ap.add_argument('--out', help='the .mcap file to write (default: '
                    'runs/recording-<time>.mcap)')
    ap.add_argument('--swarm-size', type=int, default=7,
                    help='record the swarm topics of this many agents (default 7)')
    ap.add_argument('--topics', nargs='+', help='record only these topics (types from the '
                    'graph when not swarm topics)')
    ap.add_argument('--no-compress', dest='compress', action='store_false',
                    help='write the chunks uncompressed (default: zstd, a fifth to a third of the '
                    'size)')
    ap.add_argument('--zstd', action='store_true', help=argparse.SUPPRESS)   # the default now
    ap.add_argument('--flush-every', type=float, default=0.25, help='wall s between chunks')
    ap.add_argument('--scenario', help='the scenario (file or shipped name) to store in the bag '
                    'metadata, so that scripts/summary can read the bag')
    ap.add_argument('--viewer-socket', default='', help=argparse.SUPPRESS)   # run_mission's
    ap.add_argument('--folder-metadata', choices=('auto', 'yes', 'no'), default='auto',
                    help='write metadata.yaml beside the bag: yes, no, or auto (when the '
                    "folder has none, or it is this bag's)")
    ap.add_argument('--scheduling', choices=tuple(SCHEDULING), default='normal',
                    help="this process's scheduling policy: 'normal' (SCHED_OTHER) or 'batch' "
                    "(SCHED_BATCH, what run_mission --scheduling batch gives its recorder: its "
                    'wakeups do not preempt the sim)')
    return ap


def _enter_mission(args: argparse.Namespace) -> int | None:
    """Check ``--out``, then run inside the mission (re-exec into it); return 2 on an error."""
    if args.out is None:
        args.out = str(runs_root() / f'recording-{time.strftime("%Y%m%d-%H%M%S")}.mcap')
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        argv = [*sys.orig_argv, '--out', args.out]  # the same name after the re-exec
    else:
        argv = sys.orig_argv
    problem = out_problem(pathlib.Path(args.out))
    if problem:
        print(f'record: error: {problem}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if not is_isolated():
        if rosnet.current() is not None:
            ensure_isolated(argv)  # joins the network (no return)
        run = RunFolder(args.join)
        if run.running() is None:
            print(f'record: error: no running mission in {args.join}; start scripts/run_mission'
                  ' first (it records by itself), give --join RUN_DIR, or start a network '
                  '(scripts/rosnet up) and the nodes in it', file=sys.stderr)
            return ExitCode.BAD_INPUT
        run.join(argv)
    require_isolated('recorder')
    return None


def _custom_data(args: argparse.Namespace) -> dict | None:
    """Return the bag's custom data (the merged scenario), or None after saying why not."""
    custom = {}
    if args.scenario:  # as merged and validated: what scripts/summary rebuilds the run from
        try:
            custom[SCENARIO_KEY] = yaml.safe_dump(load_scenario(args.scenario).raw,
                                                          sort_keys=False)
        except ScenarioError as exc:
            print(f'record: error: {exc}', file=sys.stderr)
            return None
    return custom


def _stop_on_signals() -> dict:
    """Make SIGINT and SIGTERM end the recording (armed with its exit deadline)."""
    stop = {'now': False}

    def on_signal(signum, frame):
        if not stop['now']:  # draining takes 2 s at most, finishing the file less
            arm_exit_deadline(RECORDER_EXIT_DEADLINE)
        stop['now'] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def _record_until_stopped(node: Recorder, stop: dict) -> tuple[bool, dict]:
    """Record until a signal or a disk fault, then finish the bag; return (finished, counts)."""
    finished = broken = False
    try:
        try:
            while not stop['now'] and node.bag.fault is None:
                node.spin_once(0.1)
            if node.bag.fault is None:
                drain(node)
        except OSError as exc:   # a write cut short, even with the reserve freed
            if not disk_fault(exc):
                raise
            broken = True   # a summary after a cut record would hide it: left unfinished
        finished = not broken and finish(node.bag)
    finally:
        if not finished and node.bag.fault is None:   # an error on its way out
            node.bag.finish()
        if node.viewer is not None:
            node.viewer.close()
            print(f'recorder: {node.viewer.sent} messages to the live view '
                  f'({node.viewer.dropped} dropped: the viewer was slow; '
                  f'{node.viewer.thinned} thinned to {viewer.LIVE_RATE:g} per wall s)')
        counts = {t: i.count for t, i in node.bag.topics.items()}
        if sys.exc_info()[0] is not None:   # an error on its way out: torn down, printed
            node.close()
            rclpy.try_shutdown()
    return finished, counts


def record(argv: list[str] | None = None) -> int:
    """Record a mission to an MCAP bag until Ctrl-C or its end; return the exit code."""
    args = _parser().parse_args(argv)
    code = _enter_mission(args)
    if code is not None:
        return code
    out = pathlib.Path(args.out)
    known = swarm_topics(args.swarm_size)
    topics = {t: known.get(t) for t in args.topics} if args.topics else known
    custom = _custom_data(args)
    if custom is None:
        return ExitCode.BAD_INPUT
    prepare_node('recorder', [])
    stop = _stop_on_signals()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Recorder(make_folder(out), topics, 'zstd' if args.compress else 'none',
                        args.flush_every, custom, args.viewer_socket,
                        {'auto': None, 'yes': True, 'no': False}[args.folder_metadata])
    except FileExistsError:   # made since the check: by another recorder
        print(f'record: error: {out_problem(out)}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    set_scheduling(args.scheduling)   # every thread, the middleware's too (started by now)
    finished, counts = _record_until_stopped(node, stop)
    if node.bag.fault is not None:
        print(f'recorder: {node.bag.fault}: stopped recording; the bag is '
              f'{"finished" if finished else "not finished (scripts/recover makes a copy)"}',
              file=sys.stderr)
        return ExitCode.WRITE_FAILED
    total = sum(counts.values())
    cpu = time.process_time() - (node.cpu_at_first or 0.0)   # from its first message on
    print(f'recorder: wrote {args.out}: {total} messages; CPU {cpu:.2f} s after the first '
          f'({1e6 * cpu / max(total - 1, 1):.0f} us per message)')
    for topic in sorted(counts):   # and when its first message came (discovery's time)
        first = node.first_after[topic]
        print(f'  {topic:24s} {counts[topic]:8d}   first {first:6.2f} s after start')
    return ExitCode.OK


def main(argv: list[str] | None = None) -> NoReturn:
    """Run the recorder executable: ``record``, then end without tearing DDS down.

    The DDS participant is left as it is (process.leave); the bag is finished by then.
    """
    leave(record(argv))


if __name__ == '__main__':
    main()
