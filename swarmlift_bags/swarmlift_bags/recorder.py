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
"""

from __future__ import annotations

import argparse
import os
import pathlib
import signal
import sys
import time
from typing import NoReturn

import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from swarmlift.files import WRITE_FAILED, disk_fault, folder_problem, make_folder
from swarmlift.scenario import ScenarioError
from swarmlift_bags.bag import BagWriter
from swarmlift_ros import diagnostics, process
from swarmlift_ros import qos as swarm_qos
from swarmlift_ros.convert import message_class
from swarmlift_ros.msgtypes import leading_stamp_ns, schema_text, stamp_offset
from swarmlift_ros.process import (
    SCHEDULING,
    arm_exit_deadline,
    leave,
    prepare_node,
    set_scheduling,
)
from swarmlift_ros.scenarios import load_scenario
from swarmlift_ros.waitset import TickWait
from swarmlift_sandbox import rosnet
from swarmlift_sandbox.isolation import ensure_isolated, is_isolated, require_isolated
from swarmlift_sandbox.runfolder import RunFolder, latest, runs_root
from swarmlift_viewer import viewer

# wall s from SIGINT/SIGTERM to the recorder's end, whatever hangs
RECORDER_EXIT_DEADLINE = 15.0
# wall s at most of taking what is still queued after SIGINT/SIGTERM: a recorder kept behind
# by a busy machine holds up to recorder_lead of every topic (n = 30, zstd, two CPU hogs: more
# than the 2 s this once was, and the last messages were lost)
DRAIN_MAX = 10.0
# bytes held beside the bag for its last chunk (1 MiB at most) and its summary: on a full disk
# the recorder stops and still finishes the bag
BAG_RESERVE = 4 << 20

BASE_TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/mission': 'payload_msgs/msg/Mission',
    '/payload/state': 'payload_msgs/msg/PayloadState',
    '/swarm/markers': 'visualization_msgs/msg/MarkerArray',
    '/sim/events': 'payload_msgs/msg/SimEvent',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def paces_the_sim(topic: str) -> bool:
    """Return whether the sim sends ``topic`` every tick, lost agents or not.

    Topics the sim itself sends every tick (/clock: at a steady rate), lost agents or not:
    the recorder's progress is the oldest of their newest stamps.
    """
    return topic in ('/clock', '/payload/state') or (
        topic.startswith('/agent_') and topic.endswith('/state'))


def swarm_topics(n: int) -> dict[str, str]:
    """Return the swarm's topics and their types for n agents."""
    topics = dict(BASE_TOPICS)
    for k in range(1, n + 1):
        topics[f'/agent_{k}/state'] = 'payload_msgs/msg/AgentState'
        topics[f'/agent_{k}/cmd'] = 'payload_msgs/msg/AgentCommand'
    return topics


def _policy(value) -> str:
    name = getattr(value, 'name', str(value)).lower()
    return {'system_default': 'system_default'}.get(name, name)


def qos_dict(q) -> dict:
    """Return a QoS profile as the mapping rosbag2 records."""
    def dur(d):
        ns = d.nanoseconds
        if ns <= 0 or ns >= 9223372036854775807:
            return {'sec': 9223372036, 'nsec': 854775807}
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}
    return {'history': _policy(q.history), 'depth': q.depth,
            'reliability': _policy(q.reliability), 'durability': _policy(q.durability),
            'deadline': dur(q.deadline), 'lifespan': dur(q.lifespan),
            'liveliness': _policy(q.liveliness),
            'liveliness_lease_duration': dur(q.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': q.avoid_ros_namespace_conventions}


class Recorder(Node):
    """The recorder node: takes every message of its topics into one bag."""

    def __init__(self, out: pathlib.Path, topics: dict[str, str | None], compression: str,
                 flush_every: float, custom_data: dict, viewer_socket: str = '',
                 folder_metadata: bool | None = None) -> None:
        super().__init__('recorder')
        self.bag = BagWriter(out, compression=compression, custom_data=custom_data,
                             folder_metadata=folder_metadata, overwrite=False,
                             reserve=BAG_RESERVE)
        self.wanted = dict(topics)
        self.subscribed: set[str] = set()
        # the sim time of the newest /clock (ns): the log time of a message without a stamp
        # and the stamp of this recorder's reports; /clock is taken for it, recorded or not
        self.sim_ns = 0
        self.record_clock = '/clock' in self.wanted
        self.subs: list = []            # (subscription, handler) of every topic taken
        self.cpu_at_first: float | None = None   # process CPU s when the first message came
        self.first_after: dict[str, float] = {}  # topic: wall s from the process's start
        self._wait: TickWait | None = None   # on self.subs
        self._wait_stale = True              # a topic joined: the wait set is made again
        self.stamped: dict[str, int] = {}   # topic: where its messages' stamp is
        self.received = 0
        # what the swarm sent (not /diagnostics, where this recorder and others report ten
        # times a second): the drain at the end waits until this stops growing
        self.received_swarm = 0
        self.paced = frozenset(t for t in self.wanted if paces_the_sim(t))
        self.newest: dict[str, float] = {}   # topic that paces the sim: newest stamp written
        self.status_name = f'{diagnostics.RECORDER_PREFIX}{os.getpid()}: {out}'
        self.pub_status = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                swarm_qos.EVENTS)
        self.viewer, self.viewer_ids = None, {}
        if viewer_socket:   # run_mission --foxglove: what it records, to the viewer too
            try:
                self.viewer = viewer.Forwarder(viewer_socket, viewer.LIVE_RATE)
                self.viewer_ids = {t: self.viewer.advertise(t, type_name, schema_text(type_name))
                                   for t, type_name in viewer.TOPICS.items()}
            except viewer.ViewerError as exc:
                self.get_logger().warn(f'no live view: {exc}')
        # periodic work, between two waits: [period (wall s), what, when next]
        now = time.monotonic()
        self.periodic = [[flush_every, self.bag.flush, now + flush_every],
                         [0.1, self._report, now + 0.1], [0.2, self._discover, now + 0.2]]
        if self.viewer is not None:
            self.periodic.append([0.05, self.viewer.flush, now + 0.05])
        self._discover()

    def spin_once(self, timeout: float) -> None:
        """Run the periodic work that is due, then take every message that waits.

        Run the periodic work that is due, then wait at most ``timeout`` wall s (less when
        periodic work comes due sooner) and take every message that waits.
        """
        now = time.monotonic()
        for entry in self.periodic:
            if now >= entry[2]:
                entry[1]()
                entry[2] = max(entry[2] + entry[0], now)
        if self._wait_stale:
            if self._wait is not None:
                self._wait.destroy()
            self._wait, self._wait_stale = TickWait(self.context, self.subs, batch=True), False
        due = min(entry[2] for entry in self.periodic)
        self._wait.spin_once(max(0.0, min(timeout, due - time.monotonic())))

    def close(self) -> None:
        """Destroy the wait and close the live view's forwarder."""
        if self._wait is not None:
            self._wait.destroy()
            self._wait = None
        self.destroy_node()

    def _discover(self) -> None:
        """Subscribe to each wanted topic once its type is known (given, or from the graph)."""
        graph = dict(self.get_topic_names_and_types())
        wanted = self.wanted if self.record_clock else \
            {**self.wanted, '/clock': 'rosgraph_msgs/msg/Clock'}
        for topic, type_name in wanted.items():
            if topic in self.subscribed:
                continue
            if type_name is None:
                types = graph.get(topic)
                if not types:
                    continue
                type_name = types[0]
                self.wanted[topic] = type_name
            durability = DurabilityPolicy.TRANSIENT_LOCAL if topic == '/mission' else \
                DurabilityPolicy.VOLATILE
            # KEEP_ALL: a slow moment of the recorder must not overwrite what DDS delivered
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE, durability=durability)
            def handler(taken, topic=topic):
                for data, info in taken:
                    self._on_msg(topic, data, info)
            sub = self.create_subscription(message_class(type_name), topic, handler, qos,
                                           raw=True)
            self.subs.append((sub, handler))
            self._wait_stale = True
            self.subscribed.add(topic)
            offset = stamp_offset(type_name)
            if offset is not None:
                self.stamped[topic] = offset

    @property
    def recorded_until(self) -> float:
        """Sim time up to which every pacing topic is in the bag (-1: not all seen yet)."""
        if not self.paced or any(t not in self.newest for t in self.paced):
            return -1.0
        return min(self.newest[t] for t in self.paced)

    def _report(self) -> None:
        if not self.paced:
            return  # no measure of progress: no back-pressure from this recorder
        reaches = self.recorded_until
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.status_name,
                                  hardware_id='swarmlift',
                                  message=f'{self.received} messages, bag reaches t = '
                                  f'{reaches:.2f} s')
        status.values = [KeyValue(key=diagnostics.RECORDED_UNTIL, value=repr(reaches)),
                         KeyValue(key=diagnostics.MESSAGES, value=str(self.received))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = Time(sec=self.sim_ns // 1_000_000_000,
                                nanosec=self.sim_ns % 1_000_000_000)
        self.pub_status.publish(msg)

    def _on_msg(self, topic: str, data: bytes, info: dict) -> None:
        # (read once: the pacing topics below are all stamped, and their progress is this stamp)
        offset = self.stamped.get(topic)
        has_stamp = offset is not None and len(data) >= offset + 8   # not an empty sequence
        stamp_ns = leading_stamp_ns(data, offset) if has_stamp else 0
        if topic == '/clock':
            self.sim_ns = max(self.sim_ns, stamp_ns)
            if not self.record_clock:
                return
        if self.cpu_at_first is None:
            self.cpu_at_first = time.process_time()
        if topic not in self.bag.topics:
            self.first_after[topic] = process.age()
            pubs = self.get_publishers_info_by_topic(topic)
            self.bag.add_topic(topic, self.wanted[topic], [qos_dict(p.qos_profile)
                                                           for p in pubs])
        # log time: the message's own stamp (the sim time it was sent for) where it has one, so
        # that a player shows it at its time, not at the next /clock the recorder had; tick 0's
        # is 0 (a command of tick 0 its writer sent again at the recorder's asking came after
        # tick 39's, and was logged there while 0 meant "no stamp")
        log_ns = stamp_ns if has_stamp else self.sim_ns
        pub_ns = int(info.get('source_timestamp', 0))
        self.bag.write(topic, data, log_ns, pub_ns)
        if topic in self.viewer_ids:
            self.viewer.send(self.viewer_ids[topic], log_ns, data)
        self.received += 1
        if topic != '/diagnostics':
            self.received_swarm += 1
        if topic in self.paced:
            self.newest[topic] = stamp_ns * 1e-9


def out_problem(out: pathlib.Path) -> str | None:
    """Return what keeps ``out`` from being a new bag, or None.

    What keeps ``out`` from being a new bag (None: nothing). An
    existing file is refused, as ``ros2 bag record`` refuses an existing output: a second
    writer on a bag, the mission's own say, damages it.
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
                    help='write the chunks uncompressed (default: zstd, about a fifth of the '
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
        return 2
    if not is_isolated():
        if rosnet.current() is not None:
            ensure_isolated(argv)  # joins the network (no return)
        run = RunFolder(args.join)
        if run.running() is None:
            print(f'record: error: no running mission in {args.join}; start scripts/run_mission'
                  ' first (it records by itself), give --join RUN_DIR, or start a network '
                  '(scripts/rosnet up) and the nodes in it', file=sys.stderr)
            return 2
        run.join(argv)
    require_isolated('recorder')
    return None


def _custom_data(args: argparse.Namespace) -> dict | None:
    """Return the bag's custom data (the merged scenario), or None after saying why not."""
    custom = {}
    if args.scenario:  # as merged and validated: what scripts/summary rebuilds the run from
        try:
            custom['swarmlift.scenario'] = yaml.safe_dump(load_scenario(args.scenario).raw,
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
        return 2
    prepare_node('recorder', [])
    stop = _stop_on_signals()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Recorder(make_folder(out), topics, 'zstd' if args.compress else 'none',
                        args.flush_every, custom, args.viewer_socket,
                        {'auto': None, 'yes': True, 'no': False}[args.folder_metadata])
    except FileExistsError:   # made since the check: by another recorder
        print(f'record: error: {out_problem(out)}', file=sys.stderr)
        return 2
    set_scheduling(args.scheduling)   # every thread, the middleware's too (started by now)
    finished, counts = _record_until_stopped(node, stop)
    if node.bag.fault is not None:
        print(f'recorder: {node.bag.fault}: stopped recording; the bag is '
              f'{"finished" if finished else "not finished (scripts/recover makes a copy)"}',
              file=sys.stderr)
        return WRITE_FAILED
    total = sum(counts.values())
    cpu = time.process_time() - (node.cpu_at_first or 0.0)   # from its first message on
    print(f'recorder: wrote {args.out}: {total} messages; CPU {cpu:.2f} s after the first '
          f'({1e6 * cpu / max(total - 1, 1):.0f} us per message)')
    for topic in sorted(counts):   # and when its first message came (discovery's time)
        first = node.first_after[topic]
        print(f'  {topic:24s} {counts[topic]:8d}   first {first:6.2f} s after start')
    return 0


def drain(node: Recorder) -> None:
    """Take what is still queued, until the swarm has been quiet for 0.3 s.

    Take what is still queued: until 0.3 s without a message of the swarm's (the
    recorders' own reports on /diagnostics never stop), DRAIN_MAX at most.
    """
    quiet_since = start = time.monotonic()
    while time.monotonic() - quiet_since < 0.3 and time.monotonic() - start < DRAIN_MAX:
        before = node.received_swarm
        node.spin_once(0.05)
        if node.received_swarm != before:
            quiet_since = time.monotonic()


def finish(bag: BagWriter) -> bool:
    """Finish the bag; False when the disk refused it even with its reserve freed."""
    try:
        bag.finish()
        return True
    except OSError as exc:
        if not disk_fault(exc):
            raise
        return False


def main(argv: list[str] | None = None) -> NoReturn:
    """Run the recorder executable: ``record``, then end without tearing DDS down.

    The recorder executable: ``record``, then the process ends without tearing its DDS
    participant down (process.leave; the bag is finished by then).
    """
    leave(record(argv))


if __name__ == '__main__':
    main()
