"""Name the sim's observer topics and their types: what a bag records and a viewer serves.

Pure data (no rclpy), so the viewer's server, which is no ROS process, can read it too. The
per-tick agent topics are not here: they are per swarm size (``swarmlift_bags.recording``).
"""

OBSERVERS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/mission': 'payload_msgs/msg/Mission',
    '/mission/goals': 'payload_msgs/msg/MissionGoal',
    '/payload/state': 'payload_msgs/msg/PayloadState',
    '/swarm/markers': 'visualization_msgs/msg/MarkerArray',
    '/payload/transform': 'geometry_msgs/msg/TransformStamped',
    '/sim/events': 'payload_msgs/msg/SimEvent',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}

LATCHED = ('/mission', '/mission/goals')   # transient local: a late reader gets them
GOAL_REQUESTS = '/mission/goal_requests'   # the ground station's goals, before their tick
LAUNCHER_NODE = 'run_mission_monitor'   # the launcher's node, which the sim may wait for


class SimEventKind:
    """The kinds of payload_msgs/SimEvent, for readers of a bag that has no ROS to import.

    The message's own constants are these (tests/ros/test_wire.py checks it).
    """

    AGENT_LOST = 1
    AGENT_RECOVERED = 2
    COMMAND_REJECTED = 3
    MISSION_COMPLETE = 4
    GOAL = 5
    GOAL_REFUSED = 6
