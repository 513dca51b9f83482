"""Test helper process: answers every AgentState on /agent_1/state with an AgentCommand.

The force is the received position times 2, so a test can check the round trip end to end.
"""

import rclpy
from rclpy.executors import ExternalShutdownException

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift import qos
from swarmlift.isolation import require_isolated


def main() -> None:
    require_isolated('echo_agent')
    rclpy.init()
    node = rclpy.create_node('echo_agent', namespace='agent_1')
    pub = node.create_publisher(AgentCommand, 'cmd', qos.COMMAND)

    def on_state(msg: AgentState) -> None:
        out = AgentCommand()
        out.header = msg.header
        out.tick = msg.tick
        out.agent_id = msg.agent_id
        out.force.x = 2.0 * msg.position.x
        out.force.y = 2.0 * msg.position.y
        out.force.z = 2.0 * msg.position.z + len(msg.neighbours)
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
