"""A node's teardown racing rclpy's signal thread (swarmlift_ros.process.settle_after_signal).

python signal_race.py settle|nosettle N: N times, init rclpy with its signal handlers, make
four executors (four SIGINT guard conditions on rclpy's list), SIGINT this process and, on
the KeyboardInterrupt, destroy the executors and shut down, after settle_after_signal or
straight away. Straight away, rclpy's thread still walks its list while the main thread frees
it: SIGSEGV within a few hundred rounds (on a 2-core AMD EPYC: 4 of 5 runs of 300 rounds,
2 of 2 of 2000). Prints the rounds whose context rclpy's thread had shut down before the
teardown."""

import os
import signal
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

from swarmlift_ros.process import settle_after_signal


def main() -> int:
    settle, rounds = sys.argv[1] == 'settle', int(sys.argv[2])
    down = 0
    for _ in range(rounds):
        rclpy.init()
        executors = [SingleThreadedExecutor() for _ in range(4)]
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            if settle:
                settle_after_signal()
        down += not rclpy.ok()
        for executor in executors:
            executor.shutdown()
        rclpy.try_shutdown()
    print(f'{rounds} rounds, context down before the teardown in {down}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
