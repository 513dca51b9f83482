"""The named QoS profiles of swarmlift: one home, used by every node, the recorder and replay."""

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lock-step state and command traffic: nothing may be lost, only the newest matters.
STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COMMAND = STATE
# The mission is latched: an agent that starts (or restarts) late still receives it.
MISSION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Sim time. Reliable publishers also serve the best-effort subscription of rclpy's TimeSource.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Observers (payload state, markers) and events.
OBSERVER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)


def quiet_subscription() -> SubscriptionEventCallbacks:
    """Event callbacks for the per-tick state and command endpoints: none.

    rclpy gives every endpoint default QoS-event handlers (incompatible QoS, incompatible
    type) that only log, and each one is walked on every executor wait: at 100 Hz in eight
    processes that is measurable (tests/bench/bench_lockstep.py). The profiles above are the
    one home of swarmlift's QoS, so its own endpoints cannot be incompatible.
    """
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def quiet_publisher() -> PublisherEventCallbacks:
    """See quiet_subscription."""
    return PublisherEventCallbacks(use_default_callbacks=False)
