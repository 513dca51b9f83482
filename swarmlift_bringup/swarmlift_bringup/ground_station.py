"""ground_station: the mission node an operator or a planner gives goals to, as a ROS 2 action.

Serves ``/transport`` (payload_msgs/action/Transport), as Nav2's NavigateToPose serves a pose:
a goal takes the payload through waypoints to a position with an attitude, and may set it
down. The node checks the goal (numbers, the world's bounds, the ground, the delivery's phase,
one goal at a time unless ``queue``), asks the sim for it on /mission/goal_requests (sealed
with the run's key), and follows it: feedback (the phase, the stop, the payload's distance
from where it is to end) until the result (reached, set down, or failed with a reason).
Cancelling holds the swarm where it is. The node never commands an agent: the sim stamps the
goal with its tick and the agents, told it on /mission/goals, replan by themselves
(swarmlift.goals); it reads the payload's state as a ground station's tracker would.

    scripts/goto X Y Z [--azimuth A] [--elevation E] [--via X,Y,Z ...] [--set-down]
"""

from __future__ import annotations

import math
import threading
import time
from typing import NoReturn

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from payload_msgs.action import Transport
from payload_msgs.msg import Mission as MissionMsg
from payload_msgs.msg import MissionGoal, PayloadState, SimEvent
from swarmlift import goals as goals_mod
from swarmlift import laws, metrics, plan
from swarmlift.scenario import ScenarioError
from swarmlift_ros import convert, qos, topics
from swarmlift_ros.process import leave, run_node
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import auth

ACTION = '/transport'
TAKE_TIMEOUT = 10.0   # wall s for the sim to stamp a request (it takes them every tick)
LOOK = 0.1            # wall s between two looks at a goal's progress
REACHED = 0.3         # m: the payload's centre this near where it was to end is there
SETTLE = 60.0         # sim s after the plan's end for it to get there, else it failed


def stops_of(req) -> list[tuple[tuple[float, float, float], float, float]]:
    """Return a Transport goal's stops: (point m, azimuth rad, elevation rad), goal last."""
    n = len(req.waypoints)
    az = list(req.waypoint_azimuths) or [0.0] * n
    el = list(req.waypoint_elevations) or [90.0] * n
    if len(az) != n or len(el) != n:
        raise ValueError(f'{n} waypoints with {len(az)} azimuths and {len(el)} elevations')
    stops = [((p.x, p.y, p.z), math.radians(a), math.radians(e))
             for p, a, e in zip(req.waypoints, az, el, strict=True)]
    return stops + [((req.goal.x, req.goal.y, req.goal.z), math.radians(req.azimuth),
                     math.radians(req.elevation))]


class GroundStation(Node):
    """Serve the Transport action: check a goal, ask the sim for it, follow it to its end."""

    def __init__(self, **kwargs) -> None:
        super().__init__('ground_station', **kwargs)
        self.declare_parameter('scenario', '')
        self.declare_parameter('auth_key_file', '')
        self.declare_parameter('queue', False)
        try:
            self.sc = load_scenario(self.get_parameter('scenario').value)
            self.sealer = auth.sealer_from(self.get_parameter('auth_key_file').value)
        except (ScenarioError, auth.AuthError) as exc:
            raise SystemExit(f'ground_station: {exc}') from None
        self.queue = bool(self.get_parameter('queue').value)
        self.takes_goals = getattr(laws.resolve(self.sc.law), 'accepts_goals', False)
        self.lock = threading.Lock()
        self.run = 0
        self.goals: dict[int, tuple[goals_mod.Goal, int]] = {}   # seq: (goal, request)
        self.refusals: dict[int, str] = {}                       # request: the sim's reason
        self.requests = 0
        self.r_P, self.t = None, 0.0
        self.lost: set[int] = set()
        self.ended = False
        self.active = None   # the goal handle being flown
        group = ReentrantCallbackGroup()
        self.pub = self.create_publisher(MissionGoal, topics.GOAL_REQUESTS, qos.GOAL_REQUESTS)
        self.create_subscription(MissionMsg, '/mission', self._on_mission, qos.MISSION_READER,
                                 raw=True, callback_group=group)
        self.create_subscription(MissionGoal, '/mission/goals', self._on_goal, qos.GOALS,
                                 raw=True, callback_group=group)
        self.create_subscription(PayloadState, '/payload/state', self._on_payload, qos.OBSERVER,
                                 callback_group=group)
        self.create_subscription(SimEvent, '/sim/events', self._on_event, qos.EVENTS,
                                 callback_group=group)
        self.server = ActionServer(self, Transport, ACTION, execute_callback=self._execute,
                                   goal_callback=lambda _: GoalResponse.ACCEPT,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=group)
        self.get_logger().info(f'ground station up: {ACTION} for {self.sc.name}')

    # --- what it hears ----------------------------------------------------------------------
    def _on_mission(self, data: bytes) -> None:
        if self.sealer is not None and not self.sealer.genuine('/mission', data):
            return
        with self.lock:
            self.run = deserialize_message(data, MissionMsg).seal.run

    def _on_goal(self, data: bytes) -> None:
        if self.sealer is not None and not self.sealer.genuine('/mission/goals', data):
            return
        m = deserialize_message(data, MissionGoal)
        with self.lock:
            if self.run and m.seal.run != self.run:
                return
            self.goals[m.seq] = (goals_mod.Goal.of_flat(m.seq, m.tick, m.stops, m.stop_count,
                                                        m.set_down, m.cancel), m.request)

    def _on_payload(self, msg: PayloadState) -> None:
        with self.lock:
            p = msg.pose.position
            self.r_P, self.t = (p.x, p.y, p.z), convert.from_time(msg.header.stamp)

    def _on_event(self, msg: SimEvent) -> None:
        with self.lock:
            if msg.kind == SimEvent.AGENT_LOST:
                self.lost.add(msg.agent_id)
            elif msg.kind == SimEvent.AGENT_RECOVERED:
                self.lost.discard(msg.agent_id)
            elif msg.kind == SimEvent.MISSION_COMPLETE:
                self.ended = True
            elif msg.kind == SimEvent.GOAL_REFUSED and msg.detail.startswith('goal request '):
                number = msg.detail.split()[2]
                if number.isdigit():
                    self.refusals[int(number)] = msg.detail

    # --- the plan, as every agent has it ------------------------------------------------------
    def plan_now(self) -> tuple[plan.Plan | None, list[goals_mod.Goal], list]:
        """Return the plan in force, the goals so far and the plans they make (plan.pieces).

        The plan in force is None before any goal of a mission without a plan (Eq. 65's p).
        """
        with self.lock:
            seqs = sorted(self.goals)
            goals = [self.goals[s][0] for s in seqs if s == seqs.index(s) + 1]
        pieces = plan.pieces(self.sc.mission, goals, self.sc.control_period,
                             metrics.centre_of(self.sc))
        return (pieces[-1][1] if pieces else None), goals, pieces

    def refusal(self, stops, set_down: bool) -> str:
        """Return why a goal is refused now ('' if it is not)."""
        if not self.takes_goals:
            return f'law {self.sc.law} takes no goals at run time (the robust law does)'
        why = goals_mod.problems(stops, set_down, False, self.sc.bounds,
                                 self.sc.mission.rest_height)
        if why:
            return '; '.join(why)
        deadline = time.monotonic() + TAKE_TIMEOUT   # a mission just started: its sim's soon
        while not self.run and time.monotonic() < deadline:
            time.sleep(0.05)
        with self.lock:
            run, ended, busy = self.run, self.ended, self.active is not None
        if not run:
            return 'no mission is running (no /mission from a sim)'
        if ended:
            return 'the mission has ended'
        if busy and not self.queue:
            return 'a goal is running and queuing is off (cancel it first, or start the ' \
                'ground station with queue: true)'
        pl, _, _ = self.plan_now()
        return '' if pl is None else pl.goal_problem(self.t)

    def _request(self, stops, set_down: bool, cancel: bool) -> int:
        """Ask the sim for a goal; return the request's number."""
        with self.lock:
            self.requests += 1
            number, run = self.requests, self.run
        g = goals_mod.Goal(0, 0, tuple(stops), set_down, cancel)
        msg = MissionGoal(request=number, stop_count=len(stops), set_down=set_down,
                          cancel=cancel)
        flat = g.flat()
        msg.stops = flat + [0.0] * (len(msg.stops) - len(flat))
        msg.seal.run = run
        self.pub.publish(msg if self.sealer is None else
                         self.sealer.seal(topics.GOAL_REQUESTS, serialize_message(msg)))
        return number

    def _taken(self, number: int) -> tuple[goals_mod.Goal | None, str]:
        """Wait for the sim to stamp request ``number``: its goal, or None and why not."""
        deadline = time.monotonic() + TAKE_TIMEOUT
        while time.monotonic() < deadline:
            with self.lock:
                for g, request in self.goals.values():
                    if request == number:
                        return g, ''
                if number in self.refusals:
                    return None, self.refusals[number]
            time.sleep(0.02)
        return None, f'the sim did not take the goal within {TAKE_TIMEOUT:g} s'

    # --- a goal, from start to result -----------------------------------------------------------
    def _execute(self, handle) -> Transport.Result:
        try:
            stops = stops_of(handle.request)
            set_down = bool(handle.request.set_down)
            why = self.refusal(stops, set_down)
        except ValueError as exc:
            why = str(exc)
        if why:
            return self._end(handle, 'abort', f'refused: {why}')
        while True:   # one at a time: queued behind the one flying, or refused
            with self.lock:
                if self.active is None:
                    self.active = handle
                    break
                if not self.queue:
                    why = 'a goal is running and queuing is off (cancel it first, or start ' \
                        'the ground station with queue: true)'
            if why:
                return self._end(handle, 'abort', f'refused: {why}')
            time.sleep(LOOK)
        try:
            return self._follow(handle, stops, set_down)
        finally:
            with self.lock:
                self.active = None

    def _follow(self, handle, stops, set_down: bool) -> Transport.Result:
        goal, why = self._taken(self._request(stops, set_down, False))
        if goal is None:
            return self._end(handle, 'abort', f'refused: {why}')
        self.get_logger().info(f'goal {goal.seq} in force from tick {goal.tick}')
        feedback = Transport.Feedback()
        while True:
            time.sleep(LOOK)
            pl, goals, plans = self.plan_now()
            target, _ = plan.target(self.sc.mission, goals, plans=plans)
            with self.lock:
                r_P, t, ended, lost = self.r_P, self.t, self.ended, len(self.lost)
            distance = math.dist(r_P, target) if r_P is not None else math.nan
            if handle.is_cancel_requested:
                self._taken(self._request([], False, True))
                return self._end(handle, 'cancel', 'cancelled: the swarm holds where it is',
                                 distance)
            if goals and goals[-1].seq != goal.seq:
                return self._end(handle, 'abort', f'superseded by goal {goals[-1].seq}',
                                 distance)
            if ended:
                return self._end(handle, 'abort', 'the run ended before the goal was reached',
                                 distance)
            if self.sc.physics.n - lost < 3:
                return self._end(handle, 'abort', f'{lost} agents lost: fewer than 3 fly',
                                 distance)
            phase = pl.phase(t)
            feedback.phase, feedback.distance = phase, distance
            feedback.stop = 1 + sum(1 for s in pl.segments if s.t1 <= t)
            handle.publish_feedback(feedback)
            if set_down and phase == 'landed' and t >= pl.t_landed:
                return self._end(handle, 'succeed', '', distance, reached=distance < REACHED,
                                 set_down=True)
            if not set_down and t >= pl.t_end and distance < REACHED:
                return self._end(handle, 'succeed', '', distance, reached=True)
            if t > pl.t_end + SETTLE and not pl.set_down:
                return self._end(handle, 'abort', f'{distance:.2f} m from the goal {SETTLE:g} '
                                 's after the plan ended', distance)

    def _end(self, handle, how: str, reason: str, distance: float = math.nan,
             reached: bool = False, set_down: bool = False) -> Transport.Result:
        getattr(handle, {'abort': 'abort', 'cancel': 'canceled', 'succeed': 'succeed'}[how])()
        self.get_logger().info(f'goal ended: {reason or ("set down" if set_down else "reached")}'
                               f', {distance:.2f} m from where it was to end')
        return Transport.Result(reached=reached, set_down=set_down, reason=reason,
                                distance=distance)


def _serve(node: GroundStation) -> int:
    """Spin the node on threads of its own: a goal's follow-up waits while others are heard."""
    executor = MultiThreadedExecutor(num_threads=4, context=node.context)
    executor.add_node(node)
    try:
        executor.spin()
    finally:
        executor.shutdown()
    return 0


def run(args=None) -> int:
    """Serve the action until a signal ends the process (130)."""
    return run_node('ground_station', args, GroundStation, _serve)


def main(args=None) -> NoReturn:
    """Run the ground station (``ros2 run swarmlift_bringup ground_station``), then leave."""
    leave(run(args))


if __name__ == '__main__':
    main()
