"""Take a mission's messages into a bag: the recorder node, what it records and how it ends."""

from __future__ import annotations

import os
import pathlib
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from swarmlift.files import disk_fault
from swarmlift_bags.bag import SCENARIO_KEY, BagWriter
from swarmlift_bags.coverage import periodic_topics
from swarmlift_ros import diagnostics, process, topics
from swarmlift_ros import qos as swarm_qos
from swarmlift_ros.convert import message_class
from swarmlift_ros.msgtypes import leading_stamp_ns, schema_text, stamp_offset
from swarmlift_ros.waitset import TickWait
from swarmlift_viewer import viewer

# wall s from SIGINT/SIGTERM to the recorder's end, whatever hangs
RECORDER_EXIT_DEADLINE = 15.0


# wall s at most of taking what is still queued after SIGINT/SIGTERM: a recorder kept behind
# by a busy machine holds up to recorder_lead of every topic, which a large swarm with zstd
# takes seconds to write
DRAIN_MAX = 10.0


# bytes held beside the bag for its last chunk (1 MiB at most) and its summary: on a full disk
# the recorder stops and still finishes the bag
BAG_RESERVE = 4 << 20


# the observer topics every bag has (the agents' topics join them per swarm size)
BASE_TOPICS = topics.OBSERVERS


def paces_the_sim(topic: str) -> bool:
    """Return whether the sim sends ``topic`` every tick, lost agents or not.

    /clock comes at a steady rate of its own. The recorder's progress is the oldest of these
    topics' newest stamps.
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
                             reserve=BAG_RESERVE,
                             periodic=periodic_topics(custom_data.get(SCENARIO_KEY)))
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
        self.own_report = self.status_name.encode()   # as its CDR string holds it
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
            durability = DurabilityPolicy.TRANSIENT_LOCAL if topic in topics.LATCHED else \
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
        # is 0, a stamp like any other (a command of tick 0 its writer sends again at the
        # recorder's asking comes after later ticks)
        log_ns = stamp_ns if has_stamp else self.sim_ns
        pub_ns = int(info.get('source_timestamp', 0))
        # its own reports stay out of its bag: they are about the bag, and ten a second they
        # would be the last /diagnostics at almost any time a player seeks to, which is all a
        # viewer's diagnostics panel shows then (the sim's status would never show)
        if topic != '/diagnostics' or self.own_report not in data:
            self.bag.write(topic, data, log_ns, pub_ns)
        if topic in self.viewer_ids:
            self.viewer.send(self.viewer_ids[topic], log_ns, data)
        self.received += 1
        if topic != '/diagnostics':
            self.received_swarm += 1
        if topic in self.paced:
            self.newest[topic] = stamp_ns * 1e-9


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
