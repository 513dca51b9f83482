"""A SIGTERM that lands during a publish (swarmlift_ros.process.overtaken_by_shutdown).

python publish_race.py handled|unhandled N: N times, init rclpy with its signal handlers,
publish in a loop and SIGTERM this process a moment later. rclpy's signal thread shuts the
context down while the main thread is inside ``publish``, which fails with RCLError
("publisher's context is invalid"), no KeyboardInterrupt: the sim's log had that traceback
after its launcher was SIGKILLed (its guard SIGTERMs it). Handled as the nodes' mains do, each
round ends as a stop; unhandled, the error escapes. Prints how many rounds were stops."""

import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String

from swarmlift_ros.process import overtaken_by_shutdown, settle_after_signal


def main() -> int:
    handled, rounds = sys.argv[1] == 'handled', int(sys.argv[2])
    stops = 0
    for _ in range(rounds):
        rclpy.init()
        node = rclpy.create_node('publish_race')
        pub = node.create_publisher(String, '/publish_race', 10)
        threading.Timer(0.05, os.kill, [os.getpid(), signal.SIGTERM]).start()
        try:
            while True:
                pub.publish(String(data='x' * 100))
        except (KeyboardInterrupt, ExternalShutdownException):
            settle_after_signal(node.context)
            stops += 1
        except Exception:
            if not handled or not overtaken_by_shutdown(node.context):
                raise
            stops += 1
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    print(f'{rounds} rounds, {stops} stops')
    return 0


if __name__ == '__main__':
    sys.exit(main())
