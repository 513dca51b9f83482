"""Print the ROS graph of the network this process runs in: nodes, then topics.

Topics come with their types and how many publishers and subscribers each has: a small ``ros2 node
list`` / ``ros2 topic list -v`` of our own, as the ros2 CLI is not on PyPI.

    python -m swarmlift_ros.graph [--wait S]     (scripts/rosnet status runs it)
"""

from __future__ import annotations

import argparse
import sys
import time

from swarmlift_sandbox import isolation

STABLE = 3.5   # wall s without a change before the graph is taken as complete
NAME = '_swarmlift_graph'   # a leading underscore: hidden, as ros2 node list hides it


def snapshot(node) -> tuple[list[str], list[tuple[str, list[str], int, int]]]:
    """Return the node names and the topics (types, publishers, subscribers) the node sees."""
    nodes = sorted(f'{ns.rstrip("/")}/{name}' for name, ns in
                   node.get_node_names_and_namespaces() if name != NAME)
    topics = []
    for t, types in sorted(node.get_topic_names_and_types()):
        pubs = [i for i in node.get_publishers_info_by_topic(t) if i.node_name != NAME]
        subs = [i for i in node.get_subscriptions_info_by_topic(t) if i.node_name != NAME]
        if pubs or subs:  # not this node's own /rosout and /parameter_events
            topics.append((t, types, len(pubs), len(subs)))
    return nodes, topics


def main(argv: list[str] | None = None) -> int:
    """Print the graph after ``--wait`` s of discovery (``scripts/rosnet status``)."""
    ap = argparse.ArgumentParser(prog='graph', description=__doc__.splitlines()[0])
    ap.add_argument('--wait', type=float, default=1.5,
                    help='wall s of discovery before the graph is read (default 1.5)')
    args = ap.parse_args(argv)
    isolation.ensure_isolated()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(NAME, start_parameter_services=False)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        # until the graph has not changed for STABLE s (args.wait at least, 10 s at most): a
        # participant that the new one's first announcements missed announces itself again
        # only every 3 s (Fast DDS's default period)
        start = time.monotonic()
        seen, stable_since = None, start
        while time.monotonic() - start < max(args.wait, 10.0):
            ex.spin_once(timeout_sec=0.05)
            now = snapshot(node)
            if now != seen:
                seen, stable_since = now, time.monotonic()
            elif time.monotonic() - start >= args.wait and \
                    time.monotonic() - stable_since >= STABLE:
                break
        nodes, topics = seen
        print(f'nodes ({len(nodes)}):')
        for name in nodes:
            print(f'  {name}')
        print(f'topics ({len(topics)}):')
        for t, types, pubs, subs in topics:
            print(f'  {t}  [{", ".join(types)}]  {pubs} publishers, {subs} subscribers')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
