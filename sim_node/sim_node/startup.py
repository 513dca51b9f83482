"""Start a mission only once everyone hears everyone: the recorder, the agents, the writers.

A subscription shows in the ROS graph before the writers have matched it, and a writer sends a
volatile reader nothing it wrote before the match: the sim flies only once every agent reads
its state and publishes its command, and (as asked) a recorder reads every topic and the
launcher the clock, each matched by the sim's own writers. At the end, the sim waits for its
readers to acknowledge what it sent.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.duration import Duration

from swarmlift_ros.topics import LAUNCHER_NODE

SETTLE = 1.0       # wall s at most between 'all agents are in' and tick 0 (matching)
WAIT_REPEAT = 5.0  # wall s between two 'waiting for' lines that say the same


class Startup:
    """Who the sim waits for before tick 0, and for whose acknowledgements at the end."""

    def __init__(self, node, cfg, observers, mission_writer, exchange, command_readers,
                 spin_commands: Callable[[float], object],
                 spin_services: Callable[[float], object], pacing) -> None:
        self._node, self._cfg, self._pacing = node, cfg, pacing
        self._observers, self._mission, self._exchange = observers, mission_writer, exchange
        self._readers = command_readers
        self._spin_commands, self._spin_services = spin_commands, spin_services

    def _recorder_ready(self) -> bool:
        """Return whether a recorder reads every topic and the sim's writers matched it.

        The graph shows a reader before the writer has matched it, and a writer sends a volatile
        reader nothing from before. The agents' writers are the agents' to match (agent_node's
        cmd_subscribers).
        """
        obs, node = self._observers, self._node
        for pub in (obs.clock, self._mission, obs.payload, obs.events_pub, obs.diagnostics,
                    *self._exchange.writers):
            readers = node.get_subscriptions_info_by_topic(pub.topic_name)
            if not any(i.node_name == 'recorder' for i in readers) or \
                    pub.get_subscription_count() < len(readers):
                return False
        return all(any(i.node_name == 'recorder' for i in
                       node.get_subscriptions_info_by_topic(f'/agent_{k + 1}/cmd'))
                   for k in range(len(self._exchange.writers)))

    def _launcher_ready(self) -> bool:
        """Return whether the launcher's node reads /clock and the sim's writer matched it."""
        clock = self._observers.clock
        readers = self._node.get_subscriptions_info_by_topic(clock.topic_name)
        return any(i.node_name == LAUNCHER_NODE for i in readers) and \
            clock.get_subscription_count() >= len(readers)

    def _commands_matched(self) -> bool:
        return all(sub.get_publisher_count() >= max(1, self._node.count_publishers(
            sub.topic_name)) for sub in self._readers)

    def _missing_agents(self) -> list[int]:
        """Return the agents (1-based) whose state nobody reads or whose cmd nobody publishes."""
        return [k + 1 for k, pub in enumerate(self._exchange.writers)
                if pub.get_subscription_count() == 0 or
                self._node.count_publishers(f'/agent_{k + 1}/cmd') == 0]

    def _missing(self) -> list:
        """Return whom the sim still waits for: agents (1-based), or one named party."""
        missing = self._missing_agents()
        if not missing and self._cfg.wait_for_recorder and not self._recorder_ready():
            return ['the recorder']
        if not missing and self._cfg.wait_for_launcher and not self._launcher_ready():
            # its node starts after the agents, on the same cores: on a busy start it first
            # heard the clock seconds in, and what it schedules came that late
            return ['the launcher']
        return missing

    def wait_for_everyone(self) -> None:
        """Return once every agent (and the recorder, the launcher, as asked) is matched."""
        log = self._node.get_logger()
        n = len(self._exchange.writers)
        deadline = time.monotonic() + self._cfg.startup_timeout
        said, said_at = None, 0.0
        while time.monotonic() < deadline:
            missing = self._missing()
            now = time.monotonic()
            if missing and (missing != said or now - said_at >= WAIT_REPEAT):
                # a person starting the agents by hand sees whom the sim still waits for
                log.info('waiting for ' + (
                    'agents ' + ', '.join(map(str, missing)) if isinstance(missing[0], int)
                    else missing[0]))
                said, said_at = missing, now
            self._spin_services(0.0)
            if not missing:
                log.info(f'all {n} agents are in: flying')
                if self._cfg.wait_for_recorder and self._cfg.lockstep:
                    self._pacing.expect(time.monotonic())
                # the graph shows an endpoint a little before every peer has matched it: until
                # each command reader has matched every writer the graph shows (1 s at most)
                end = time.monotonic() + SETTLE
                while time.monotonic() < end and not self._commands_matched():
                    self._spin_commands(0.02)
                return
            self._spin_commands(0.05)
        log.warn('not every agent (or the recorder) appeared before the startup timeout')

    def await_acks(self, budget: float) -> None:
        """Wait until every reader has acknowledged what the sim sent, ``budget`` s at most.

        A writer that goes away takes with it what a slow reader (a recorder on a busy machine) has
        not acknowledged yet.
        """
        obs = self._observers
        deadline = time.monotonic() + budget
        for pub in (*self._exchange.writers, obs.clock, obs.payload, obs.events_pub,
                    obs.diagnostics, obs.markers, self._mission):
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self._node.get_logger().warn(f'not every reader acknowledged {pub.topic_name} '
                                             f'within {budget} s')
                return
