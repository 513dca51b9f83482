"""Test helper: a second publisher on /agent_2/cmd, created once the sim runs, sends bad commands.

    foreign_commands.py COUNT [PAUSE]

Sends, after sim time 5 s, COUNT rounds of: a NaN force, a wrong agent id, and a sane
command with the current tick (which only the locked first publisher may send), PAUSE wall
seconds apart (default 0.2; 0: a flood).
"""

import math
import sys
import time

import rclpy
from rosgraph_msgs.msg import Clock

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift_ros import qos
from swarmlift_sandbox.isolation import require_isolated


def main() -> None:
    require_isolated('foreign_commands')
    count = int(sys.argv[1])
    pause = float(sys.argv[2]) if len(sys.argv) > 2 else 0.2
    rclpy.init()
    node = rclpy.create_node('intruder')
    state = {'t': 0.0, 'tick': 0}
    node.create_subscription(Clock, '/clock', lambda m: state.update(
        t=m.clock.sec + m.clock.nanosec * 1e-9), qos.CLOCK)
    node.create_subscription(AgentState, '/agent_2/state', lambda m: state.update(tick=m.tick),
                             qos.STATE)
    while state['t'] < 5.0:
        rclpy.spin_once(node, timeout_sec=0.05)
    # a second publisher appears on the topic once the agent flies
    pub = node.create_publisher(AgentCommand, '/agent_2/cmd', qos.COMMAND)
    end = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    for _ in range(count):
        for kind in ('nan', 'wrong_id', 'foreign'):
            msg = AgentCommand(tick=state['tick'], agent_id=2)
            msg.force.z = 40.0
            if kind == 'nan':
                msg.force.x = math.nan
            elif kind == 'wrong_id':
                msg.agent_id = 5
            pub.publish(msg)
        end = time.monotonic() + pause
        while True:
            rclpy.spin_once(node, timeout_sec=0.0 if pause == 0 else 0.02)
            if time.monotonic() >= end:
                break
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    print('sent', count)


if __name__ == '__main__':
    main()
