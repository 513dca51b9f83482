"""Follow a mission from the launcher: the sim's status, clock and events, read by a lean node."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from payload_msgs.msg import SimEvent
from swarmlift_ros import convert, diagnostics
from swarmlift_ros.process import interruptible

# messages the monitor handles at most per loop beyond the first (Monitor.spin)
MONITOR_DRAIN = 200


class Monitor:
    """The launcher's ROS node: the sim's status, its events, and /clock while needed.

    Sim time and payload error come from the sim's status, losses and recoveries from its
    events; it reads ``/clock`` only while a scheduled kill or restart waits.
    """

    def __init__(self, say, with_clock: bool) -> None:
        # rclpy only now, not with the module: the launcher imports this before it isolates
        # itself, and rclpy's import maps shared memory in /dev/shm, the machine's until then
        # (a full one is a SIGBUS; tests/tools/test_layout.py checks the launcher's imports)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from swarmlift_ros import qos, topics
        from swarmlift_ros.waitset import Waker

        self.say = say
        self.sim_time = 0.0
        self.payload_err = math.nan
        self.lost: set[int] = set()
        self.recorded: dict[int, float] = {}   # {recorder pid: sim s its bag reaches}
        self._kinds = SimEvent
        self._handled = 0   # callbacks run in this spin
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = qos.LeanNode(topics.LAUNCHER_NODE)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._clock_sub = None
        if with_clock:
            self._clock_sub = self.node.create_subscription(Clock, '/clock', self._on_clock,
                                                            qos.CLOCK)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      qos.EVENTS)
        self.node.create_subscription(SimEvent, '/sim/events', self._on_event, qos.EVENTS)
        # its waits end on the monotonic clock, whatever the wall clock does (waitset.Waker)
        self._wake, self._waker = self.node.create_guard_condition(self._on_wake), Waker
        Waker.add(self._wake)

    def spin(self, timeout: float) -> None:
        """Handle what comes within ``timeout`` s, then all that already waits.

        At most MONITOR_DRAIN messages more: a launcher starved of CPU must not fall behind
        the sim by its /clock queue, or its scheduled kills come late.
        """
        self._handled = 0
        interruptible(lambda: self.executor.spin_once(timeout_sec=timeout))
        idle = 0   # rclpy's executor returns empty-handed every other call while work waits
        for _ in range(2 * MONITOR_DRAIN):
            before = self._handled
            interruptible(lambda: self.executor.spin_once(timeout_sec=0))
            idle = idle + 1 if self._handled == before else 0
            if idle == 2:
                return

    def _on_wake(self) -> None:
        self._handled += 1   # a call that ran this has not come back empty-handed

    def drop_clock(self) -> None:
        """No scheduled kill or restart left: the sim's 1 Hz status is enough from now on."""
        if self._clock_sub is not None:
            self.node.destroy_subscription(self._clock_sub)
            self._clock_sub = None

    def close(self) -> None:
        """Stop waking the node and destroy it."""
        import rclpy
        self._waker.remove(self._wake)
        self.node.destroy_node()
        rclpy.try_shutdown()

    def _on_clock(self, msg) -> None:
        self._handled += 1
        self.sim_time = convert.from_time(msg.clock)

    def _on_diagnostics(self, msg) -> None:
        self._handled += 1
        for name, reach in diagnostics.recorder_progress(msg).items():
            pid = diagnostics.recorder_pid(name)
            if pid is not None:
                self.recorded[pid] = reach
        values = diagnostics.sim_status(msg)
        if values is not None:
            self.payload_err = float(values.get(diagnostics.PAYLOAD_ERROR, 'nan'))
            self.sim_time = max(self.sim_time, float(values.get(diagnostics.SIM_TIME, 0.0)))

    def _on_event(self, msg) -> None:
        self._handled += 1
        t = convert.from_time(msg.header.stamp)
        if msg.kind == self._kinds.AGENT_LOST:
            self.lost.add(msg.agent_id)
            self.say(f'sim: agent {msg.agent_id} lost at t = {t:.2f} s')
        elif msg.kind == self._kinds.AGENT_RECOVERED:
            self.lost.discard(msg.agent_id)
            self.say(f'sim: agent {msg.agent_id} live again at t = {t:.2f} s')
