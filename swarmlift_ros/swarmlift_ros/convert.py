"""Message conversion: numpy arrays <-> payload_msgs / std messages. The one home for it.

Floats go through float64 fields unchanged, so a distributed run sees exactly the numbers an
in-process run uses.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Quaternion, TransformStamped, Vector3

from payload_msgs.msg import AgentCommand, AgentState, NeighbourState, PayloadState
from payload_msgs.msg import Mission as MissionMsg
from swarmlift.attitude import rotation_to_quaternion
from swarmlift.controller import ControlError, Mission

FRAME = 'world'
# the payload's body frame, child of FRAME on /payload/transform: what a 3D view follows
PAYLOAD_FRAME = 'payload'


def message_class(type_name: str):
    """Return the Python class of a ROS message type ``pkg/msg/Type``.

    rosidl_runtime_py, which has ``get_message`` for this, is not among the PyPI wheels.
    """
    pkg, sub, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)


def to_time(t: float) -> Time:
    """Return the builtin_interfaces/Time of t s (nanoseconds rounded)."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=int(sec), nanosec=nsec)


def from_time(stamp: Time) -> float:
    """Return the seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def point(v) -> Point:
    """Return a geometry_msgs/Point of a 3-vector."""
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def xyz(m) -> np.ndarray:
    """Return the 3-vector of a Point or Vector3."""
    return np.array([m.x, m.y, m.z])


# --- agent state and command ----------------------------------------------------------------

class AgentStates:
    """The n AgentState messages of every tick, filled into message objects made once.

    The sim sends n of these per control tick; building them afresh each tick costs about ten
    times as much. Each agent's NeighbourState is made once and shared by every message that
    lists it (publish serializes at once, so sharing is safe).
    """

    def __init__(self, n: int, obstacles: np.ndarray, run: int = 0) -> None:
        self.msgs = [AgentState(agent_id=k + 1) for k in range(n)]
        for m in self.msgs:
            m.header.frame_id = FRAME
            m.seal.run = run
        self._nb = [NeighbourState(agent_id=j + 1) for j in range(n)]
        self._ob = [point(o) for o in np.asarray(obstacles, dtype=float).reshape(-1, 3)]
        # the index lists last put into each message: a list is only set (and checked by
        # the message's setter) when it changes
        self._nb_of: list[list[int] | None] = [None] * n
        self._ob_of: list[list[int] | None] = [None] * n
        self.goals = 0   # the run-time goals in force, what every message says

    def fill(self, tick: int, t: float, r_a: np.ndarray, v_a: np.ndarray,
             neighbours: list[list[int]], obstacles: list[list[int]],
             measured: np.ndarray | None = None):
        """Fill and yield the AgentState of every agent for one tick, agent 1 first.

        The messages of one tick, agent 1 first: ``neighbours[k]``, ``obstacles[k]`` index
        lists (swarmlift.sensing.Sensed). A generator: each message is filled as it is asked
        for, so the sim sends the first before it fills the others. ``measured`` (n, n, 3):
        where each agent measures the others (swarmlift.links.Outgoing); the shared neighbour
        messages then take agent k's values just before its message is yielded, so each must
        be serialized before the next is asked for.
        """
        seen = None if measured is None else measured.tolist()
        stamp = to_time(t)
        tick = int(tick)
        r, v = r_a.tolist(), v_a.tolist()
        for j, nb in enumerate(self._nb):
            nb.position.x, nb.position.y, nb.position.z = r[j]
            nb.velocity.x, nb.velocity.y, nb.velocity.z = v[j]
        for k, m in enumerate(self.msgs):
            m.header.stamp = stamp
            m.tick = tick
            m.goals = self.goals
            m.position.x, m.position.y, m.position.z = r[k]
            m.velocity.x, m.velocity.y, m.velocity.z = v[k]
            nb, ob = neighbours[k], obstacles[k]
            if seen is not None:
                for j in nb:
                    q = self._nb[j].position
                    q.x, q.y, q.z = seen[k][j]
            if nb != self._nb_of[k]:
                m.neighbours = [self._nb[j] for j in nb]
                self._nb_of[k] = nb
            if ob != self._ob_of[k]:
                m.obstacles = [self._ob[i] for i in ob]
                self._ob_of[k] = ob
            yield m


def agent_state_values(msg: AgentState):
    """Return what the law takes of an AgentState, as plain floats.

    (t, r, v, neighbour positions, obstacle points): r and v 3-tuples, the others lists of
    3-tuples (what AgentController.update takes).
    """
    p, q = msg.position, msg.velocity
    nb = [(m.position.x, m.position.y, m.position.z) for m in msg.neighbours]
    ob = [(o.x, o.y, o.z) for o in msg.obstacles]
    return from_time(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z), nb, ob


def agent_command(agent_id: int, tick: int, stamp: Time, u, centre=(0.0, 0.0, 0.0),
                  out: AgentCommand | None = None) -> AgentCommand:
    """Return the command answering ``tick``; fill ``out`` when given (an agent reuses one)."""
    msg = AgentCommand() if out is None else out
    msg.header.stamp = stamp
    if msg.header.frame_id != FRAME:
        msg.header.frame_id = FRAME
    msg.tick = int(tick)
    msg.agent_id = int(agent_id)
    f, c = msg.force, msg.centre
    f.x, f.y, f.z = float(u[0]), float(u[1]), float(u[2])
    c.x, c.y, c.z = float(centre[0]), float(centre[1]), float(centre[2])
    return msg


# --- payload, mission -------------------------------------------------------------------------

def payload_values(r_P, R, mission: Mission | None = None) -> tuple:
    """Return what a PayloadState says beyond the raw state: attitude, angles, goal distance.

    The attitude as a quaternion (x, y, z, w), the azimuth and elevation of the body z axis, and
    with the mission the distance from the goal and the commanded azimuth and elevation (0
    without): the one home of these for ``payload_state`` and swarmlift_ros.wire's encoder.
    """
    bz = R[:, 2]
    azimuth = float(math.atan2(bz[1], bz[0]))
    elevation = float(math.atan2(bz[2], math.hypot(bz[0], bz[1])))
    goal = az_target = el_target = 0.0
    if mission is not None:
        goal = float(np.linalg.norm(np.asarray(r_P) - np.asarray(mission.target)))
        az_target, el_target = float(mission.azimuth), float(mission.elevation)
    return (tuple(float(q) for q in rotation_to_quaternion(R)), azimuth, elevation, goal,
            az_target, el_target)


def vehicle_values(vehicles) -> tuple[list[tuple[float, ...]], list[float]]:
    """Return each vehicle's attitude quaternion (x, y, z, w) and thrust (N); none: ([], []).

    ``vehicles`` is (R_v (n, 3, 3), thrust (n,)) of the multirotor model, or None.
    """
    if vehicles is None:
        return [], []
    R_v, thrust = vehicles
    return ([tuple(float(c) for c in rotation_to_quaternion(R)) for R in R_v],
            [float(v) for v in thrust])


def payload_state(tick: int, t: float, r_P, v_P, R, w, tensions_at_anchor,
                  mission: Mission | None = None, vehicles=None) -> PayloadState:
    """Return the payload's state message.

    With the mission, its distance from the goal and the commanded azimuth and elevation beside the
    actual ones (what a plot compares).
    """
    msg = PayloadState()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = FRAME
    msg.tick = int(tick)
    msg.pose.position = point(r_P)
    (qx, qy, qz, qw), msg.azimuth, msg.elevation, msg.goal_distance, msg.azimuth_target, \
        msg.elevation_target = payload_values(r_P, R, mission)
    msg.pose.orientation.x, msg.pose.orientation.y = qx, qy
    msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
    msg.twist.linear = _vec(v_P)
    msg.twist.angular = _vec(w)
    msg.cable_tensions = [float(v) for v in tensions_at_anchor]
    quats, msg.vehicle_thrusts = vehicle_values(vehicles)
    msg.vehicle_attitudes = [Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]) for q in quats]
    return msg


def payload_transform(t: float, r_P, R) -> TransformStamped:
    """Return the payload's pose at sim time t as the transform FRAME -> PAYLOAD_FRAME."""
    msg = TransformStamped(child_frame_id=PAYLOAD_FRAME)
    msg.header.stamp = to_time(t)
    msg.header.frame_id = FRAME
    msg.transform.translation = _vec(r_P)
    x, y, z, w = rotation_to_quaternion(R)
    msg.transform.rotation = Quaternion(x=x, y=y, z=z, w=w)
    return msg


def mission_msg(m: Mission) -> MissionMsg:
    """Return the Mission message of a mission."""
    msg = MissionMsg()
    msg.header.stamp = to_time(m.start_time)
    msg.header.frame_id = FRAME
    msg.goal = point(m.goal)
    msg.azimuth = float(m.azimuth)
    msg.elevation = float(m.elevation)
    msg.swarm_size = int(m.n)
    msg.start_time = to_time(m.start_time)
    msg.start_centre = point(m.start_centre)
    if len(m.waypoints) > MissionMsg.MAX_WAYPOINTS:
        raise ControlError(f'a mission message holds at most {MissionMsg.MAX_WAYPOINTS} '
                           f'waypoints, got {len(m.waypoints)}')
    rows = [[*map(float, q), float(az), float(el)] for q, az, el in m.waypoints]
    flat = [c for row in rows for c in row]
    msg.waypoint_count = len(rows)
    msg.waypoints = flat + [0.0] * (5 * MissionMsg.MAX_WAYPOINTS - len(flat))
    msg.lift_off, msg.set_down = bool(m.lift_off), bool(m.set_down)
    msg.rest_height = float(m.rest_height)
    msg.wait_for_goals = bool(m.wait)
    return msg


def mission_from_msg(msg: MissionMsg) -> Mission:
    """Return the mission of a Mission message; ControlError if it does not hold one."""
    if msg.waypoint_count > MissionMsg.MAX_WAYPOINTS:
        raise ControlError(f'waypoint_count {msg.waypoint_count} is more than '
                           f'{MissionMsg.MAX_WAYPOINTS}')
    w = [float(c) for c in msg.waypoints]
    return Mission(goal=xyz(msg.goal), azimuth=msg.azimuth, elevation=msg.elevation,
                   n=msg.swarm_size, start_time=from_time(msg.start_time),
                   start_centre=xyz(msg.start_centre),
                   waypoints=tuple((np.array(w[5 * i:5 * i + 3]), w[5 * i + 3], w[5 * i + 4])
                                   for i in range(msg.waypoint_count)),
                   lift_off=msg.lift_off, set_down=msg.set_down, rest_height=msg.rest_height,
                   wait=msg.wait_for_goals)
