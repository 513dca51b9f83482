"""Test and benchmark helper process: answers every AgentState on /agent_<k>/state with an
AgentCommand on /agent_<k>/cmd, with no control law (the middleware alone).

    echo_agent.py [K] [--raw] [--batch]      (default 1)

The force is the received position times 2 (z: plus the number of neighbours), so a test can
check the round trip end to end. ``--raw``: the benchmark's floor, the machine's best round trip
in Python: serialized bytes taken through swarmlift_ros.waitset (no executor), and one
command's bytes, made once, sent back for every state. ``--batch``: every thread of the
process under SCHED_BATCH (swarmlift_ros.process.set_scheduling), as the agents of a lock-step
mission run.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift_ros import qos
from swarmlift_sandbox.isolation import require_isolated


def main() -> None:
    require_isolated('echo_agent')
    rclpy.init()
    args = [a for a in sys.argv[1:] if a not in ('--raw', '--batch')]
    k = int(args[0]) if args else 1
    # the same lean node as agent_node, so that the benchmark's ceiling is the middleware's
    # best, not a handicapped one
    node = qos.LeanNode('echo_agent', namespace=f'agent_{k}')
    pub = node.create_publisher(AgentCommand, 'cmd', qos.COMMAND_WRITER)

    def on_state(msg: AgentState) -> None:
        out = AgentCommand()
        out.header = msg.header
        out.tick = msg.tick
        out.agent_id = msg.agent_id
        out.force.x = 2.0 * msg.position.x
        out.force.y = 2.0 * msg.position.y
        out.force.z = 2.0 * msg.position.z + len(msg.neighbours)
        pub.publish(out)

    if '--raw' in sys.argv:
        from rclpy.serialization import serialize_message

        from swarmlift_ros.waitset import TickWait
        reply = serialize_message(AgentCommand(agent_id=k))
        sub = node.create_subscription(AgentState, 'state', lambda m: None, qos.STATE,
                                       raw=True)
        wait = TickWait(node.context, [(sub, lambda data, info: pub.publish(reply))])
    else:
        node.create_subscription(AgentState, 'state', on_state, qos.STATE)
    if '--batch' in sys.argv:
        from swarmlift_ros.process import set_scheduling
        set_scheduling('batch')
    try:
        if '--raw' in sys.argv:
            while True:
                wait.spin_once(None)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
