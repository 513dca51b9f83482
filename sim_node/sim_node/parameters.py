"""The sim node's ROS parameters: each one's default, range and description.

sim_node.settings checks their values together; ``ros2 param describe`` shows these.
"""

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

from sim_node.settings import Mode


def _range(text: str, lo: float = 0.0, hi: float = 1e9) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, floating_point_range=[
        FloatingPointRange(from_value=lo, to_value=hi)])


# name: (default, descriptor); read once into sim_node.settings.SimSettings
PARAMETERS = {
    'scenario': ('case1_obstacle', ParameterDescriptor(
        description='scenario file, or the name of a shipped scenario')),
    'mode': (Mode.LOCKSTEP.value, ParameterDescriptor(
        description='lockstep (deterministic, as fast as the agents answer) or realtime')),
    # no range on duration: a bad value is refused with a message, not a traceback
    'duration': (0.0, ParameterDescriptor(description='sim seconds to run; 0: the scenario')),
    'loss_timeout': (0.5, _range('wall s of silence before an agent is declared lost',
                                 0.01, 60.0)),
    'startup_timeout': (60.0, _range('wall s to wait for all agents at the start', 0.1,
                                     600.0)),
    'marker_rate': (30.0, _range('sim Hz of the 3D scene on /swarm/markers; 0: off', 0, 100)),
    'trail': (20.0, _range('sim s of the trails in the scene', 0, 3600)),
    'clock_rate': (10.0, _range(
        'Hz of /clock (sim time); at most the control rate. Every message wakes every node '
        'that uses sim time, so a lower rate runs a lock-step sim faster', 0.1, 1e4)),
    'payload_rate': (100.0, _range('Hz of /payload/state', 0.1, 1e4)),
    'diagnostics_rate': (1.0, _range('Hz (sim time) of /diagnostics', 0.01, 100)),
    'wait_for_recorder': (False, ParameterDescriptor(
        description='before tick 0, wait until a node named recorder subscribes to every '
        'swarm topic and the sim has matched it, so that the bag has the run from its first '
        'tick')),
    'wait_for_launcher': (False, ParameterDescriptor(
        description='before tick 0, wait until the launcher (node run_mission_monitor) reads '
        '/clock and the sim has matched it, so that what it schedules by sim time comes on '
        'time')),
    'max_force': (500.0, _range('N; larger commands are rejected')),
    'recorder_lead': (0.5, _range(
        'lock-step: sim s the sim may run ahead of the slowest recorder that reports its '
        'progress on /diagnostics; 0: never wait for recorders', 0.0, 1e6)),
    'recorder_timeout': (1.0, _range(
        'wall s of silence after which a recorder whose process ended (or that runs on '
        'another machine) is no longer waited for', 0.1, 60.0)),
    'recorder_wait': (20.0, _range(
        'wall s of silence a recorder whose process lives (stopped, starved) is waited for, '
        'so that its bag still gets every tick when it comes back', 0.1, 3600.0)),
    'recorder_stall': (10.0, _range(
        'wall s of waiting on a recorder whose bag does not move (it reports, but takes '
        'nothing) after which it is no longer waited for', 0.1, 3600.0)),
    'run_dir': ('', ParameterDescriptor(
        description='folder for events.jsonl, trajectory.npz and summary.json; empty: none')),
    'max_speed': (0.0, ParameterDescriptor(description=(
        'lock-step: at most this many sim s per wall s (2.0: twice real time), as a person '
        'watching or a script acting beside the mission needs; 0: as fast as the agents '
        'answer. The trajectory is the same at any pace'))),
    'tick_path': ('fast', ParameterDescriptor(
        description="the per-tick topics: 'fast' (swarmlift_ros.wire's CDR codec and a wait set "
        "without an executor) or 'typed' (rclpy's serialization and executor, the fallback)")),
    'auth_key_file': ('', ParameterDescriptor(
        description="the run's key file (swarmlift_sandbox.auth; owner-only mode): the states "
        'and the mission are sealed with it, commands are taken only when sealed with it; '
        "'' sends and takes unsealed messages")),
    'scheduling': ('normal', ParameterDescriptor(description=(
        "the process's scheduling policy: 'normal' (SCHED_OTHER) or 'batch' (SCHED_BATCH: a "
        'woken thread does not preempt the sim mid-tick; run_mission --scheduling batch, '
        'swarmlift_ros.process.set_scheduling)'))),
}
