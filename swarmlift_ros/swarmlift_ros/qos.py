"""The named QoS profiles of swarmlift: one home, used by every node, the recorder and replay."""

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lock-step state and command traffic: nothing may be lost, only the newest matters to the
# sim and the agents (their readers keep the last 10).
STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COMMAND = STATE
# Their writers keep WRITER_DEPTH samples: a sample a reader missed (a recorder starved while
# its socket's buffer filled) is sent again only while it is still in the writer's history, and
# it is asked for at the writer's next heartbeat (isolation.HEARTBEAT, 0.2 s), when the sim may
# be a recorder_lead (0.5 s, 50 ticks) ahead of that recorder and runs some hundred ticks a
# second (tests/tools/test_bag.py: every tick in the bag).
WRITER_DEPTH = 256
STATE_WRITER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=WRITER_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
COMMAND_WRITER = STATE_WRITER
# The mission is latched: an agent that starts (or restarts) late still receives it.
MISSION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# An agent's reader keeps MISSION_READER_DEPTH: a new reader gets every matched writer's latched
# mission at once, the sim's and any other (an intruder's, a replayed bag's), and with a depth
# of 1 the sim's was pushed out before it was taken when another came just after it
# (tests/ros/test_nodes.py; agent_ros retakes the mission after a flood larger than that).
MISSION_READER_DEPTH = 32
MISSION_READER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=MISSION_READER_DEPTH,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The run-time goals are latched, every one: an agent that starts (or restarts) late replans
# through all of them from the mission's start (swarmlift.goals). MAX_GOALS at most a run.
MAX_GOALS = 1000
GOALS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=MAX_GOALS,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A goal's request, from the ground station to the sim (which stamps its tick).
GOAL_REQUESTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
# Sim time. Reliable publishers also serve the best-effort subscription of rclpy's TimeSource.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Observers (payload state, markers) and events. Their writers keep more than recorder_lead
# (0.5 s, 50 payload states) of samples, so that a recorder that stalls while the sim waits for
# it is sent again what it missed when it comes back.
OBSERVER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=WRITER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)


class LeanNode(Node):
    """A node for the processes on the lock-step path, with no QoS-event handlers.

    Agents, the sim's command node, the launcher's monitor, the benchmark's hub and echo processes.

    Its endpoints carry no QoS-event handlers unless they are given some, including the ones
    rclpy makes itself (/parameter_events, and TimeSource's /clock subscription under
    use_sim_time), and it starts no parameter services unless asked to: every executor wait
    walks each of them (bench/bench_lockstep.py). rclpy's default handlers only log
    incompatible QoS or types; the profiles above are the one home of swarmlift's QoS, so its
    own endpoints cannot be incompatible.
    """

    def __init__(self, node_name: str, **kwargs) -> None:
        kwargs.setdefault('start_parameter_services', False)
        super().__init__(node_name, **kwargs)

    def create_publisher(self, *args, **kwargs):
        """Create a publisher without QoS-event handlers unless given some."""
        kwargs.setdefault('event_callbacks', PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args, **kwargs):
        """Create a subscription without QoS-event handlers unless given some."""
        kwargs.setdefault('event_callbacks',
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)
