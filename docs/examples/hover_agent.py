"""A node of one's own in an agent's place: hover where the first state found it.

    scripts/rosnet shell -- python docs/examples/hover_agent.py 3 [--hover-force N]

The whole interface between the sim and agent K (payload_msgs, see payload_msgs/msg/):
- subscribe ``/agent_K/state`` (AgentState: tick, agent_id, position, velocity, neighbours,
  obstacles; header.stamp = sim time of the tick);
- publish ``/agent_K/cmd`` (AgentCommand) once per state: the same ``tick`` and
  ``header.stamp``, ``agent_id`` = K, ``force`` in N in the world frame with gravity included,
  ``centre`` = the agent's swarm centre p(t) (observers only; here its own hold point);
- QoS of both: reliable, volatile, keep last 10 (a writer may keep more);
- the seal (payload_msgs/Seal, the last field of both): ``seal.run`` echoes the state's run
  id, and when the network seals its traffic ($SWARMLIFT_AUTH_KEY names the key file; set in
  ``scripts/rosnet shell``) ``seal.mac`` is the keyed BLAKE2b-256 of the serialized message
  before it, under the topic's key from the secret (swarmlift_sandbox.auth does it). The
  node checks the state's seal the same way: a state that is not the sim's is dropped.
The sim rejects (and counts) a command with a wrong id, a stale tick, a non-finite or too large
force, a missing or wrong seal, or from a second publisher while the first one is in place;
it takes a new publisher once it has declared agent K lost (``loss_timeout`` of silence).

Plain rclpy, nothing of swarmlift but its messages and its seal. It refuses to start outside a
swarmlift network namespace (scripts/rosnet shell, or the test suite), as every node of this
repository does: DDS discovery would otherwise reach the machine's network.
"""

import argparse
import os
import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift_sandbox import auth

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


class HoverAgent(Node):
    def __init__(self, k: int, hover_force: float, kp: float, kd: float,
                 sealer: auth.Sealer | None) -> None:
        super().__init__('hover_agent', namespace=f'agent_{k}')
        self.k, self.hover_force, self.kp, self.kd = k, hover_force, kp, kd
        self.sealer = sealer
        self.hold = None  # where the first state found the agent
        self.pub = self.create_publisher(AgentCommand, 'cmd', QOS)
        # raw bytes: the seal is checked on what came
        self.create_subscription(AgentState, 'state', self.on_state, QOS, raw=True)
        self.get_logger().info(f'hovering in place of agent {k} '
                               f'({"sealed" if sealer else "unsealed"})')

    def on_state(self, data: bytes) -> None:
        if self.sealer and not self.sealer.genuine(f'/agent_{self.k}/state', data):
            return  # not the sim's
        s = deserialize_message(data, AgentState)
        p, v = s.position, s.velocity
        if self.hold is None:
            self.hold = (p.x, p.y, p.z)
        cmd = AgentCommand()
        cmd.header = s.header
        cmd.tick = s.tick
        cmd.agent_id = self.k
        hx, hy, hz = self.hold
        cmd.force.x = self.kp * (hx - p.x) - self.kd * v.x
        cmd.force.y = self.kp * (hy - p.y) - self.kd * v.y
        cmd.force.z = self.hover_force + self.kp * (hz - p.z) - self.kd * v.z
        cmd.centre.x, cmd.centre.y, cmd.centre.z = hx, hy, hz
        cmd.seal.run = s.seal.run
        if self.sealer is None:
            self.pub.publish(cmd)
        else:
            self.pub.publish(self.sealer.seal(f'/agent_{self.k}/cmd', serialize_message(cmd)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('k', type=int, help='the agent whose place it takes')
    # the law's u_g of the nominal scenario: (m_P / n + m + t_n m_t) g
    ap.add_argument('--hover-force', type=float, default=(20.0 / 7 + 1.3 + 2 * 0.003) * 9.8)
    ap.add_argument('--kp', type=float, default=4.0)
    ap.add_argument('--kd', type=float, default=4.0)
    args = ap.parse_args()
    if os.environ.get('SWARMLIFT_ISOLATION') not in ('netns', 'network'):
        sys.exit('hover_agent: run me inside scripts/rosnet shell')
    key = os.environ.get('SWARMLIFT_AUTH_KEY', '')
    rclpy.init()
    node = HoverAgent(args.k, args.hover_force, args.kp, args.kd, auth.sealer_from(key))
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
