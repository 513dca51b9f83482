"""Make the nodes' parameter files from a scenario, for the launcher and the node scripts.

One home for the launcher and the node scripts (scripts/sim_node, scripts/agent_node). This
module does not import rclpy.
"""

from __future__ import annotations

import json
import math

from swarmlift.controller import PARAM_SCALARS, PARAM_VECTORS
from swarmlift.scenario import Scenario


def agent_params(sc: Scenario, k: int, cmd_subscribers: int = 1, auth_key_file: str = '',
                 tick_path: str = 'fast', scheduling: str = 'normal') -> dict:
    """Return the parameters of agent k (1-based): the law and the run's key file, no more.

    Nothing about the payload's state; the key file by its path ('': unsealed). Floats are
    written with repr, so they load back bit for bit.
    """
    c = sc.control
    prm = {'use_sim_time': True, 'agent_id': k, 'control_period': sc.control_period,
           'law': sc.law, 'law_params': json.dumps(sc.law_params, sort_keys=True),
           'anchor': [float(c) for c in sc.physics.anchors[k - 1]],
           'formation': [float(c) for a in sc.physics.anchors for c in a],
           'cmd_subscribers': cmd_subscribers, 'auth_key_file': str(auth_key_file),
           'tick_path': tick_path, 'scheduling': scheduling}
    prm.update({n: [float(v) for v in getattr(c, n)] for n in PARAM_VECTORS})
    prm.update({n: float(getattr(c, n)) for n in PARAM_SCALARS})
    return {f'/agent_{k}/agent': {'ros__parameters': prm}}


def sim_params(sc: Scenario, scenario_file: str, run_dir: str, mode: str, duration: float,
               clock_rate: float, payload_rate: float, record: bool,
               startup_timeout: float | None = None, auth_key_file: str = '',
               tick_path: str = 'fast', max_speed: float = 0.0,
               marker_rate: float = 30.0, scheduling: str = 'normal',
               wait_for_launcher: bool = False, recorder_wait: float = 20.0) -> dict:
    """Return the sim's parameters for a run of scenario ``sc``."""
    prm = {'scenario': str(scenario_file), 'mode': mode, 'duration': float(duration),
           'tick_path': tick_path, 'max_speed': float(max_speed), 'scheduling': scheduling,
           'marker_rate': float(marker_rate),
           'loss_timeout': sc.loss_timeout, 'run_dir': str(run_dir),
           'auth_key_file': str(auth_key_file),
           'clock_rate': float(clock_rate), 'payload_rate': float(payload_rate),
           'wait_for_recorder': bool(record), 'wait_for_launcher': bool(wait_for_launcher),
           'recorder_wait': float(recorder_wait)}
    if startup_timeout is not None:
        prm['startup_timeout'] = float(startup_timeout)
    return {'/sim': {'ros__parameters': prm}}


def speed_problem(speed: float | None, realtime: bool) -> str:
    """Return what is wrong with --max-speed ('' if nothing)."""
    if speed is None:
        return ''
    if not math.isfinite(speed) or speed <= 0:
        return f'--max-speed must be > 0 (sim s per wall s), got {speed!r}'
    if realtime:
        return '--max-speed paces a lock-step run; --realtime keeps pace with the wall clock'
    return ''


def rate_problems(sc: Scenario, rates: dict[str, float],
                  may_be_off: tuple[str, ...] = ('--marker-rate',)) -> list[str]:
    """Rates (flag: Hz) that are not in (0, control rate] (0 allowed for ``may_be_off``)."""
    top = 1.0 / sc.control_period
    return [f'{flag} must be {"0 (off) or " if flag in may_be_off else ""}in (0, {top:g}] Hz '
            f'(the control rate), got {rate!r}' for flag, rate in rates.items()
            if not math.isfinite(rate) or not 0 < rate <= top and not (
                flag in may_be_off and rate == 0)]
