"""The agent node's ROS parameters: each one's default, range and description."""

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from swarmlift.controller import PARAM_SCALARS, PARAM_VECTORS, ControlParams


def declare_parameters(node) -> None:
    """Declare every parameter of an agent node on ``node``."""
    defaults = ControlParams(u_g=0.0)   # u_g itself has none: the system's (Eq. 56)
    node.declare_parameter('agent_id', 1, ParameterDescriptor(
        description='1-based index of this agent; must match the namespace agent_<k>',
        integer_range=[IntegerRange(from_value=1, to_value=10000, step=1)]))
    node.declare_parameter('control_period', 0.01, ParameterDescriptor(
        description='control period T_c, s',
        floating_point_range=[FloatingPointRange(from_value=1e-4, to_value=1.0)]))
    for name in PARAM_VECTORS:
        node.declare_parameter(name, [float(v) for v in getattr(defaults, name)],
                               ParameterDescriptor(description=f'{name} diagonal (Table 1)'))
    for name in PARAM_SCALARS:
        if name == 'u_g':   # NaN until given: the agent refuses to fly without it
            node.declare_parameter(name, math.nan, ParameterDescriptor(
                description='u_g, N: the weight this agent carries, (m_P / n + m + t_n m_t) g '
                '(Eq. 56); required (the scenario gives it)'))
            continue
        node.declare_parameter(name, float(getattr(defaults, name)),
                               ParameterDescriptor(description=f'{name} (Table 1 / Eq. 5)'))
    node.declare_parameter('law', 'paper', ParameterDescriptor(
        description="the agent's law (swarmlift.laws): a built-in or registered name, "
        'module:Class, or path/to/file.py:Class'))
    node.declare_parameter('law_params', '{}', ParameterDescriptor(
        description="the law's own settings, as JSON (the scenario's law_params)"))
    node.declare_parameter('anchor', [0.0, 0.0, 0.0], ParameterDescriptor(
        description="m, body frame: where this agent's cable meets the payload"))
    node.declare_parameter('cmd_subscribers', 1, ParameterDescriptor(
        description='readers of cmd (the sim, and a recorder if one records) that the '
        'publisher must have matched before the first command goes out: a volatile '
        'reader gets nothing sent before the writer matched it',
        integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]))
    node.declare_parameter('match_timeout', 10.0, ParameterDescriptor(
        description='wall s to wait for cmd_subscribers before answering anyway',
        floating_point_range=[FloatingPointRange(from_value=0.0, to_value=600.0)]))
    node.declare_parameter('auth_key_file', '', ParameterDescriptor(
        description="the run's key file (swarmlift_sandbox.auth; owner-only mode): states and "
        "the mission are taken only when sealed with it, commands are sealed with it. '' "
        'takes and sends unsealed messages'))
    node.declare_parameter('tick_path', 'fast', ParameterDescriptor(
        description="the per-tick topics: 'fast' (swarmlift_ros.wire's CDR codec and a wait "
        "set without an executor) or 'typed' (rclpy's serialization and executor)"))
    node.declare_parameter('scheduling', 'normal', ParameterDescriptor(
        description="the process's scheduling policy: 'normal' (SCHED_OTHER) or 'batch' "
        '(SCHED_BATCH: a woken thread does not preempt the one running; run_mission '
        '--scheduling batch, swarmlift_ros.process.set_scheduling)'))
