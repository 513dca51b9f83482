"""Relay the observer topics to the viewer's socket: the forwarder of a mission without a recorder.

A ROS node inside the mission's namespace (``run_mission --foxglove --no-record`` starts it):
it takes the observer topics raw and best effort, so that the sim never waits for it, and hands
them to ``swarmlift_viewer.viewer``'s server through a Forwarder, which never waits either.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from swarmlift_ros import topics
from swarmlift_ros.convert import message_class
from swarmlift_ros.msgtypes import leading_stamp_ns, schema_text, stamp_offset
from swarmlift_ros.process import settle_after_signal
from swarmlift_sandbox.isolation import require_isolated
from swarmlift_viewer.viewer import LIVE_RATE, TOPICS, Forwarder, ViewerError


def relay(socket_path: str) -> int:
    """Relay the observer topics to the viewer's socket (the mission runs without a recorder)."""
    require_isolated('the viewer relay')
    try:
        out = Forwarder(socket_path, LIVE_RATE)
    except ViewerError as exc:
        print(f'viewer relay: error: {exc}', file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node('viewer_relay')

    def forward(cid: int, offset: int | None, data: bytes) -> None:
        # a stamp of 0 is tick 0's (as the recorder logs it): the wall clock only for no stamp
        if offset is not None and len(data) >= offset + 8:
            out.send(cid, leading_stamp_ns(data, offset), data)
        else:
            out.send(cid, node.get_clock().now().nanoseconds, data)

    for topic, type_name in TOPICS.items():
        cid = out.advertise(topic, type_name, schema_text(type_name))
        latched = topic in topics.LATCHED
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
            reliability=ReliabilityPolicy.RELIABLE if latched else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else
            DurabilityPolicy.VOLATILE)
        offset = stamp_offset(type_name)
        node.create_subscription(
            message_class(type_name), topic,
            lambda data, cid=cid, off=offset: forward(cid, off, data), qos, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        settle_after_signal(node.context)
    except (BrokenPipeError, ConnectionResetError):
        pass
    finally:
        print(f'viewer relay: forwarded {out.sent} messages ({out.dropped} dropped: the server '
              f'was slow; {out.thinned} thinned to {LIVE_RATE:g} per wall s)', flush=True)
        out.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the relay node: ``python -m swarmlift_viewer.relay --socket PATH``."""
    ap = argparse.ArgumentParser(prog='viewer relay', description=__doc__.splitlines()[0])
    ap.add_argument('--socket', required=True)
    return relay(ap.parse_args(argv).socket)


if __name__ == '__main__':
    sys.exit(main())
