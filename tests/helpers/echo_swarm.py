"""Benchmark helper: one process that answers AgentState on /agent_<k>/state with an
AgentCommand echoing the tick on /agent_<k>/cmd, with no control law (the middleware ceiling)."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift import qos
from swarmlift.isolation import require_isolated


def main() -> None:
    require_isolated('echo_swarm')
    k = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('echo', namespace=f'agent_{k}')
    pub = node.create_publisher(AgentCommand, 'cmd', qos.COMMAND)

    def on_state(msg):
        out = AgentCommand(tick=msg.tick, agent_id=msg.agent_id)
        out.header = msg.header
        pub.publish(out)

    node.create_subscription(AgentState, 'state', on_state, qos.STATE)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
