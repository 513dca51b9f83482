"""Test helper: subscribe raw to topics and log (receive time, topic, hex bytes) as JSON lines.

    raw_listener.py OUT TYPE:TOPIC [TYPE:TOPIC ...]

Ends after 2 s without a message once the first arrived (or after 120 s).
"""

import importlib
import json
import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from swarmlift_sandbox.isolation import require_isolated


def main() -> None:
    require_isolated('raw_listener')
    out = open(sys.argv[1], 'w')
    rclpy.init()
    node = rclpy.create_node('raw_listener')
    last = {'t': None}

    def cb(topic):
        def on(data):
            now = time.monotonic()
            last['t'] = now
            out.write(json.dumps([now, topic, data.hex()]) + '\n')
        return on

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE)
    for spec in sys.argv[2:]:
        type_name, topic = spec.split(':', 1)
        pkg, sub, name = type_name.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.{sub}'), name)
        node.create_subscription(cls, topic, cb(topic), qos, raw=True)
    start = time.monotonic()
    print('ready', flush=True)
    while time.monotonic() - start < 120:
        rclpy.spin_once(node, timeout_sec=0.05)
        if last['t'] is not None and time.monotonic() - last['t'] > 2.0:
            break
    out.close()
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
