"""Run one case of a campaign in-process, and judge it against the spec's success criteria."""

from __future__ import annotations

import math
import os
import time
import traceback

import numpy as np

from swarmlift.scenario import build
from swarmlift_experiments.campaign.spec import Spec, case_scenario

DIE_ON = 'SWARMLIFT_CAMPAIGN_DIE_ON'  # fault injection: case indexes whose worker dies


OBSTACLE_DISTANCES = ('min_obstacle_to_payload', 'min_obstacle_to_agents',
                      'min_obstacle_to_cables')


def clearance(get) -> float:
    """Return the smallest obstacle distance of a run, NaN when it had no obstacle.

    The distance is of the payload, agents and cables; ``get(field)`` reads the summary.
    """
    vals = [v for v in (get(f) for f in OBSTACLE_DISTANCES)
            if v is not None and not math.isnan(v)]
    return min(vals) if vals else math.nan


def verdicts(success: dict, s: dict, min_bz: float) -> dict:
    """Return each success criterion's verdict on a run's summary."""
    ok = {}
    for k, v in success.items():
        if k == 'never_flipped':
            ok[k] = (min_bz > 0.0) if v else True
        elif k == 'min_clearance':
            c = clearance(s.get)
            ok[k] = math.isnan(c) or c >= v
        elif k == 'settle_time':
            ok[k] = all(not math.isnan(s[f]) and s[f] <= v
                        for f in ('settle_time_position', 'settle_time_attitude'))
        else:
            ok[k] = not math.isnan(s[k]) and s[k] <= v
    return ok


FAILURE_MODES = ('flipped', 'obstacle_hit', 'cable_slack', 'saturated')
# a cable slack, or a vehicle at its largest thrust, in more than this share of the samples
# after the first second: a failure mode of the run, whether or not it succeeded
MODE_SHARE = 0.01


def failure_modes(traj: dict, s: dict, min_bz: float, t_max: float | None) -> dict:
    """Return what went wrong in a run: flipped, obstacle hit, a cable slack, thrust saturated.

    Also the shares of the samples (after the first second) with a live agent's cable slack
    and with a vehicle at its largest thrust (0 for point masses).
    """
    late = traj['t'] >= 1.0
    live = ~traj['lost'][late]
    slack = ((traj['tensions'][late] <= 0.0) & live).any(axis=1).mean() if late.any() else 0.0
    saturated = 0.0
    if t_max is not None and 'thrust' in traj and late.any():
        saturated = ((traj['thrust'][late] >= 0.999 * t_max) & live).any(axis=1).mean()
    c = clearance(s.get)
    return {'flipped': min_bz <= 0.0, 'obstacle_hit': not math.isnan(c) and c <= 0.0,
            'cable_slack': slack > MODE_SHARE, 'saturated': saturated > MODE_SHARE,
            'slack_share': float(slack), 'saturated_share': float(saturated)}


def run_case(spec: Spec, index: int) -> dict:
    """One case, as a row; never raises (an exception is the row's error)."""
    from swarmlift import inprocess
    if str(index) in os.environ.get(DIE_ON, '').split(','):
        os._exit(70)  # fault injection (tests): the worker process dies in this case
    row = {'index': index, 'error': None, 'worker_pid': os.getpid()}
    wall0 = time.perf_counter()
    try:
        d, data = case_scenario(spec, index)
        row.update({f'p.{k}': v for k, v in d.items()})
        sc = build(data, f'{spec.name}-{index}')
        res = inprocess.run(sc)
        s = res.summary.as_dict()
        row.update({f's.{k}': v for k, v in s.items()})
        # the payload's body z axis (third column of R) against the world's up
        min_bz = float(np.min(res.traj['R'][:, 2, 2]))
        row['s.min_body_z_up'] = min_bz
        ok = verdicts(spec.success_of(d), s, min_bz)
        row.update({f'ok.{k}': v for k, v in ok.items()})
        t_max = sc.vehicle.thrust_to_weight * sc.physics.u_hover if sc.vehicle.multirotor \
            else None
        row.update({f'fail.{k}': v for k, v in
                    failure_modes(res.traj, s, min_bz, t_max).items()})
        row['success'] = all(ok.values())
    except Exception as exc:  # noqa: BLE001 - a case that raises is a row with its error
        row['error'] = f'{type(exc).__name__}: {exc}'
        row['traceback'] = traceback.format_exc(limit=4)
        row['success'] = False
    row['wall_s'] = time.perf_counter() - wall0
    return row
