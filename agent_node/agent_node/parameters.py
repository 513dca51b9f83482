"""The agent node's ROS parameters: each one's default, range and description, and their values.

``declare_parameters`` declares them on the node; ``read_settings`` reads them once, checked
together, into an ``AgentSettings``.
"""

import json
import math
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from swarmlift import laws
from swarmlift.controller import PARAM_SCALARS, PARAM_VECTORS, ControlError, ControlParams
from swarmlift_ros import wire
from swarmlift_ros.process import SCHEDULING
from swarmlift_sandbox import auth


@dataclass(frozen=True)
class AgentSettings:
    """An agent node's parameters, read once and checked."""

    agent_id: int
    control_period: float       # s
    tick_path: str              # swarmlift_ros.wire's 'fast', or 'typed'
    scheduling: str             # swarmlift_ros.process.SCHEDULING
    sealer: object              # swarmlift_sandbox.auth.Sealer, or None: unsealed
    cmd_subscribers: int
    match_timeout: float        # wall s
    params: ControlParams       # the paper's gains, the cable length, u_g
    law: str                    # swarmlift.laws
    law_params: dict
    anchor: tuple               # m, body frame
    formation: tuple            # m, body frame: every agent's anchor, agent 1 first


def read_settings(node) -> AgentSettings:
    """Return the node's settings, or raise SystemExit with one line naming a bad value."""
    gp = node.get_parameter

    def refuse(text: str):
        raise SystemExit(f'agent_node: {text}')

    tick_path, scheduling = gp('tick_path').value, gp('scheduling').value
    if tick_path not in wire.CODECS:
        refuse(f"tick_path must be one of {', '.join(wire.CODECS)}, got {tick_path!r}")
    if scheduling not in SCHEDULING:
        refuse(f"scheduling must be one of {', '.join(SCHEDULING)}, got {scheduling!r}")
    try:
        sealer = auth.sealer_from(gp('auth_key_file').value)
        params = ControlParams(**{n: np.array(gp(n).value, dtype=float) for n in PARAM_VECTORS},
                               **{n: gp(n).value for n in PARAM_SCALARS})
        law_params = json.loads(gp('law_params').value or '{}')
        flat = [float(c) for c in gp('formation').value]
        flat = [] if len(flat) == 1 and math.isnan(flat[0]) else flat
        if len(flat) % 3 or not all(map(math.isfinite, flat)):
            raise ValueError(f'formation must hold 3 finite numbers an agent, got {flat}')
        formation = tuple(tuple(flat[i:i + 3]) for i in range(0, len(flat), 3))
        laws.resolve(gp('law').value)
    except (auth.AuthError, ControlError, laws.LawError, ValueError) as exc:
        refuse(str(exc))
    return AgentSettings(gp('agent_id').value, gp('control_period').value, tick_path,
                         scheduling, sealer, gp('cmd_subscribers').value,
                         gp('match_timeout').value, params, gp('law').value, law_params,
                         tuple(float(c) for c in gp('anchor').value), formation)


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
    node.declare_parameter('formation', [math.nan], ParameterDescriptor(
        description="m, body frame: every agent's anchor, agent 1 first, flat (3 n numbers); "
        "what a law is told of the formation (a lone NaN: not told)"))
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
