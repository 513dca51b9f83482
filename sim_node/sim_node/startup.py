"""Start a mission only once everyone hears everyone: the recorder, the agents, the writers."""

from __future__ import annotations

import time

from rclpy.duration import Duration

from swarmlift_ros.topics import LAUNCHER_NODE

SETTLE = 1.0       # wall s at most between 'all agents are in' and tick 0 (matching)
WAIT_REPEAT = 5.0  # wall s between two 'waiting for' lines that say the same


class StartupMixin:
    """The sim's start-up: wait for the recorder and every agent, then for the writers to match."""

    # --- start ------------------------------------------------------------------------------
    def _recorder_ready(self) -> bool:
        """Return whether a recorder reads every topic and the sim's writers matched it.

        Whether a recorder subscribes to every topic and each of the sim's writers has
        matched every reader the graph shows on it (the graph shows a reader before the
        writer has matched it, and a writer sends a volatile reader nothing from before).
        The agents' writers are the agents' to match (agent_node's cmd_subscribers).
        """
        for pub in (self.pub_clock, self.pub_mission, self.pub_payload, self.pub_events,
                    self.pub_diag, *self.pub_state):
            readers = self.get_subscriptions_info_by_topic(pub.topic_name)
            if not any(i.node_name == 'recorder' for i in readers) or \
                    pub.get_subscription_count() < len(readers):
                return False
        return all(any(i.node_name == 'recorder' for i in
                       self.get_subscriptions_info_by_topic(f'/agent_{k + 1}/cmd'))
                   for k in range(self.world.n))

    def _launcher_ready(self) -> bool:
        """Return whether the launcher's node reads /clock and the sim's writer matched it."""
        readers = self.get_subscriptions_info_by_topic(self.pub_clock.topic_name)
        return any(i.node_name == LAUNCHER_NODE for i in readers) and \
            self.pub_clock.get_subscription_count() >= len(readers)

    def _commands_matched(self) -> bool:
        return all(sub.get_publisher_count() >= max(1, self.count_publishers(sub.topic_name))
                   for sub in self.cmd_subs)

    def _missing_agents(self) -> list[int]:
        """Return the agents (1-based) whose state nobody reads or whose cmd nobody publishes."""
        return [k + 1 for k in range(self.world.n)
                if self.pub_state[k].get_subscription_count() == 0 or
                self.count_publishers(f'/agent_{k + 1}/cmd') == 0]

    def _wait_for_agents(self) -> None:
        deadline = time.monotonic() + self.cfg.startup_timeout
        said, said_at = None, 0.0
        while time.monotonic() < deadline:
            missing = self._missing_agents()
            ready = not missing
            if ready and self.cfg.wait_for_recorder:
                ready = self._recorder_ready()
                missing = [] if ready else ['the recorder']
            if ready and self.cfg.wait_for_launcher:
                # its node starts after the agents, on the same cores: on a busy start it first
                # heard the clock seconds in, and what it schedules came that late
                ready = self._launcher_ready()
                missing = [] if ready else ['the launcher']
            now = time.monotonic()
            if missing and (missing != said or now - said_at >= WAIT_REPEAT):
                # a person starting the agents by hand sees whom the sim still waits for
                self.get_logger().info('waiting for ' + (
                    'agents ' + ', '.join(map(str, missing)) if isinstance(missing[0], int)
                    else missing[0]))
                said, said_at = missing, now
            self.service_executor.spin_once(timeout_sec=0.0)
            if ready:
                self.get_logger().info(f'all {self.world.n} agents are in: flying')
                if self.cfg.wait_for_recorder and self.cfg.lockstep:
                    self.pacing.expect(time.monotonic())
                # the graph shows an endpoint a little before every peer has matched it: until
                # each command reader has matched every writer the graph shows (1 s at most)
                end = time.monotonic() + SETTLE
                while time.monotonic() < end and not self._commands_matched():
                    self.command_executor.spin_once(timeout_sec=0.02)
                return
            self.command_executor.spin_once(timeout_sec=0.05)
        self.get_logger().warn('not every agent (or the recorder) appeared before the '
                               'startup timeout')

    def await_acks(self, budget: float) -> None:
        """Wait until every reader has acknowledged what the sim sent, ``budget`` s at most.

        Until every reader of every topic has acknowledged what the sim sent (``budget``
        wall s at most in all): a writer that goes away takes with it what a slow reader (a
        recorder on a busy machine) has not acknowledged yet.
        """
        deadline = time.monotonic() + budget
        for pub in (*self.pub_state, self.pub_clock, self.pub_payload, self.pub_events,
                    self.pub_diag, self.pub_markers, self.pub_mission):
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warn(f'not every reader acknowledged {pub.topic_name} '
                                       f'within {budget} s')
                return
