"""The run's goals: the scenario's, and those the ground station asks for while it flies.

The sim is the one clock of a run, so it stamps each goal with the control tick it takes
effect at: a request taken while tick j is answered takes effect at tick j + 1, whose states
are the next to go out. Every goal goes out on /mission/goals (latched, every one kept) before
the first state of its tick, and each state says how many are in force (AgentState.goals), so
no agent flies a tick without its goals. The bag records them, tick and all: the in-process
run given the same goals (swarmlift.goals) is the distributed run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from payload_msgs.msg import MissionGoal, SimEvent
from swarmlift import goals as goals_mod
from swarmlift import metrics, plan
from swarmlift_ros import convert, qos, topics

GOALS_TOPIC = '/mission/goals'


class GoalBoard:
    """Stamp, publish and count the run's goals."""

    def __init__(self, node, cmd_node, sc, codec, run_id: int, sealer, report,
                 retarget=None) -> None:
        self.sc, self._codec, self._run, self._sealer = sc, codec, run_id, sealer
        self._report, self._retarget = report, retarget
        self.pub = node.create_publisher(MissionGoal, GOALS_TOPIC, qos.GOALS)
        self.goals: list[goals_mod.Goal] = []
        self._pending = sorted(sc.goals, key=lambda g: g.tick)   # the scenario's: at theirs
        self.requests: list[MissionGoal] = []
        self.refused = 0
        # on the command node: the tick's wait takes the requests with the answers
        self.sub = cmd_node.create_subscription(MissionGoal, topics.GOAL_REQUESTS,
                                                self._on_request, qos.GOAL_REQUESTS, raw=True)
        self._aim()

    def _aim(self) -> None:
        """Tell the observers where the payload is to end now: their distance is to it."""
        if self._retarget is None or not (self.sc.mission.delivery or self.goals):
            return
        point, n = plan.target(self.sc.mission, self.goals, self.sc.control_period,
                               metrics.centre_of(self.sc))
        self._retarget(dataclasses.replace(
            self.sc.mission, goal=np.array(point), azimuth=math.atan2(n[1], n[0]),
            elevation=math.asin(min(n[2], 1.0)), set_down=False))

    def _on_request(self, data: bytes, info=None) -> None:
        if self._sealer is not None and not self._sealer.genuine(topics.GOAL_REQUESTS, data):
            self.refused += 1
            self._report(SimEvent.GOAL_REFUSED, 0, 'a goal request not sealed with the run '
                         'key: refused')
            return
        msg = deserialize_message(data, MissionGoal)
        if msg.seal.run != self._run:
            self.refused += 1
            return
        self.requests.append(msg)

    def due(self, tick: int) -> bool:
        """Return whether a goal of the scenario's takes effect at ``tick``."""
        return bool(self._pending) and self._pending[0].tick <= tick

    def take(self, tick: int, t: float) -> None:
        """Put in force what is due at ``tick`` (sim time t): the scenario's, then requests."""
        due = [g for g in self._pending if g.tick <= tick]
        self._pending = [g for g in self._pending if g.tick > tick]
        for g in due:
            self._publish(goals_mod.Goal(len(self.goals) + 1, tick, g.stops, g.set_down,
                                         g.cancel), t, 0)
        requests, self.requests = self.requests, []
        for msg in requests:
            g = goals_mod.Goal.of_flat(0, tick, msg.stops, msg.stop_count, msg.set_down,
                                       msg.cancel)
            why = goals_mod.problems(g.stops, g.set_down, g.cancel, self.sc.bounds,
                                     self.sc.mission.rest_height)
            if len(self.goals) >= qos.MAX_GOALS:
                why.append(f'the run holds at most {qos.MAX_GOALS} goals')
            if why:   # the ground station checks first; this is the sim's own guard
                self.refused += 1
                self._report(SimEvent.GOAL_REFUSED, 0, f'goal request {msg.request} refused: '
                             f'{"; ".join(why)}')
                continue
            self._publish(goals_mod.Goal(len(self.goals) + 1, tick, g.stops, g.set_down,
                                         g.cancel), t, msg.request)

    def _publish(self, g: goals_mod.Goal, t: float, request: int) -> None:
        self.goals.append(g)
        msg = MissionGoal(seq=g.seq, tick=g.tick, stop_count=len(g.stops),
                          set_down=g.set_down, cancel=g.cancel, request=request)
        flat = g.flat()
        msg.stops = flat + [0.0] * (len(msg.stops) - len(flat))
        msg.header.stamp = convert.to_time(t)
        msg.header.frame_id = convert.FRAME
        msg.seal.run = self._run
        self.pub.publish(msg if self._sealer is None else
                         self._sealer.seal(GOALS_TOPIC, serialize_message(msg)))
        self._codec.goals = len(self.goals)
        self._aim()
        what = 'cancel: hold' if g.cancel else f'{len(g.stops)} stops to ' \
            f'{list(g.stops[-1][0])}' + (', set down' if g.set_down else '')
        self._report(SimEvent.GOAL, 0, f'goal {g.seq} in force from tick {g.tick}: {what}')
