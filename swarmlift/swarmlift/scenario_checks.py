"""Check a raw scenario mapping as a whole: each field's kind and range, failures, duration."""

from __future__ import annotations

import math

from swarmlift.physics_params import (
    GroundParams,
    PhysicsError,
    VehicleParams,
    check_rates,
    default_dt,
)

# section -> field -> (kind, *bounds). Kinds: 'pos' a finite number > 0, 'nonneg' >= 0,
# ('range', lo, hi) in [lo, hi], ('int', lo) an integer >= lo, 'vec3' three finite numbers
# ('vec3pos' each > 0, 'vec3nonneg' each >= 0), 'points' a list of vec3, 'wind' the mapping of
# WIND_KEYS, ('choice', *names) one of the names. 'failures' is checked on its own (validate).
SCHEMA: dict[str, dict[str, tuple]] = {
    'physics': {
        'n': ('int', 3), 't_n': ('int', 1), 'm_P': ('pos',), 'inertia': ('vec3pos',),
        'm': ('pos',), 'm_t': ('pos',), 'l_free': ('pos',), 'k_t': ('pos',),
        'b_t': ('nonneg',), 'c_agent': ('nonneg',), 'c_payload': ('nonneg',), 'g': ('nonneg',),
        'anchor_radius': ('pos',), 'engine': ('choice', 'lumped', 'mujoco'),
        'mujoco_cable': ('choice', 'tendon', 'chain'),
    },
    'control': {
        'C_S': ('vec3nonneg',), 'L_S': ('pos',), 'beta': ('nonneg',), 'Kp': ('vec3nonneg',),
        'Ki': ('vec3nonneg',), 'Kd': ('vec3nonneg',), 'C_R': ('nonneg',), 'L_R': ('pos',),
        'C_o': ('nonneg',), 'L_o': ('pos',), 'k_z': ('nonneg',),
        'integral_leak_time': ('nonneg',), 'sensing_radius': ('pos',),
        'detection_radius': ('pos',),
    },
    'mission': {
        'goal': ('vec3',), 'azimuth_deg': ('range', -360.0, 360.0),
        'elevation_deg': ('range', 1e-3, 90.0), 'duration': ('pos',), 'start': ('vec3',),
        'waypoints': ('waypoints',), 'lift_off': ('bool',), 'set_down': ('bool',),
        'wait_for_goals': ('bool',),
    },
    'world': {'obstacles': ('points',), 'wind': ('wind',), 'ground': ('ground',),
              'bounds': ('bounds',)},
    'payload_shape': {'radius': ('pos',), 'length': ('pos',)},
    'sim': {'control_period': ('pos',), 'physics_dt': ('pos',), 'output_rate': ('pos',),
            'loss_timeout': ('pos',), 'lost_hold': ('nonneg',)},
    'vehicle': {
        'model': ('choice', 'point_mass', 'multirotor'), 'inertia': ('vec3pos',),
        'arm_length': ('pos',), 'thrust_to_weight': ('range', 1.01, 100.0),
        'motor_time_constant': ('pos',), 'attitude_time_constant': ('pos',),
        'max_body_rate': ('pos',),
    },
    'estimate': {
        'position_noise': ('nonneg',), 'velocity_noise': ('nonneg',),
        'position_bias_walk': ('nonneg',), 'velocity_bias_walk': ('nonneg',),
        'neighbours': ('choice', 'broadcast', 'measured'), 'relative_noise': ('nonneg',),
        'seed': ('int', 0),
    },
    'links': {
        'state_latency': ('range', 0.0, 10.0), 'command_latency': ('range', 0.0, 10.0),
        'state_loss': ('range', 0.0, 0.99), 'command_loss': ('range', 0.0, 0.99),
        'seed': ('int', 0),
    },
    'failures': {},
    'goals': {},
}


WIND_KEYS = {'amplitude': 'nonneg', 'frequency': 'nonneg', 'direction': 'vec3',
             'start': 'nonneg', 'end': 'nonneg'}
MAX_WAYPOINTS = 8   # payload_msgs/Mission's MAX_WAYPOINTS
WAYPOINT_KEYS = {'goal': ('vec3',), 'azimuth_deg': ('range', -360.0, 360.0),
                 'elevation_deg': ('range', 1e-3, 90.0)}
# world.ground: every key optional (GroundParams has the defaults); null or absent: no ground
GROUND_KEYS = {'height': ('range', -1e4, 1e4), 'frequency': ('pos',),
               'damping_ratio': ('nonneg',), 'friction': ('nonneg',), 'slip_speed': ('pos',),
               'rim_points': ('int', 3)}


TOP_LEVEL = set(SCHEMA) | {'name', 'description', 'extends', 'law', 'law_params'}


# sim s at most of one mission: a day at the paper's 100 Hz is 8.6 million ticks and about a
# gigabyte of bag per agent; a longer one is a typo, not a mission
MAX_DURATION = 86400.0


def check_duration(value: float | None, what: str = 'duration') -> str | None:
    """Why a duration override (s) is unusable, or None (None: the scenario's own)."""
    if value is None:
        return None
    if not math.isfinite(value) or value <= 0:
        return f'{what} must be a finite number of seconds > 0, got {value!r}'
    if value > MAX_DURATION:
        return f'{what} must be at most {MAX_DURATION:g} s (a day of sim time), got {value!r}'
    return None


def check_positive(value: float, what: str) -> str | None:
    """Why a wall-time setting (s) is unusable, or None."""
    if not math.isfinite(value) or value <= 0:
        return f'{what} must be a finite number of seconds > 0, got {value!r}'
    return None


def _num(x) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x)


def _check(where: str, kind: tuple, value, errors: list[str]):
    k = kind[0]
    if k in ('pos', 'nonneg', 'range'):
        v = _num(value)
        if v is None or not math.isfinite(v):
            errors.append(f'{where}: must be a finite number, got {value!r}')
        elif k == 'pos' and v <= 0:
            errors.append(f'{where}: must be > 0, got {value!r}')
        elif k == 'nonneg' and v < 0:
            errors.append(f'{where}: must be >= 0, got {value!r}')
        elif k == 'range' and not kind[1] <= v <= kind[2]:
            errors.append(f'{where}: must be in [{kind[1]}, {kind[2]}], got {value!r}')
    elif k == 'int':
        if isinstance(value, bool) or not isinstance(value, int) or value < kind[1]:
            extra = ' (assumption 3 of the paper needs at least 3 agents)' if \
                where.endswith('.n') else ''
            errors.append(f'{where}: must be an integer >= {kind[1]}, got {value!r}{extra}')
    elif k.startswith('vec3'):
        ok = isinstance(value, (list, tuple)) and len(value) == 3 and \
            all(_num(c) is not None and math.isfinite(_num(c)) for c in value)
        if not ok:
            errors.append(f'{where}: must be a list of 3 finite numbers, got {value!r}')
        elif k == 'vec3pos' and min(value) <= 0:
            errors.append(f'{where}: every entry must be > 0, got {value!r}')
        elif k == 'vec3nonneg' and min(value) < 0:
            errors.append(f'{where}: every entry must be >= 0, got {value!r}')
    elif k == 'choice':
        if value not in kind[1:]:
            errors.append(f'{where}: must be one of {list(kind[1:])}, got {value!r}')
    elif k == 'points':
        if not isinstance(value, list):
            errors.append(f'{where}: must be a list of [x, y, z] points, got {value!r}')
        else:
            for i, pt in enumerate(value):
                _check(f'{where}[{i}]', ('vec3',), pt, errors)
    elif k == 'bool':
        if not isinstance(value, bool):
            errors.append(f'{where}: must be true or false, got {value!r}')
    elif k == 'waypoints':
        _waypoints(where, value, errors)
    elif k == 'bounds':
        if not isinstance(value, dict) or set(value) != {'min', 'max'}:
            errors.append(f'{where}: must be a mapping of min and max, each [x, y, z], got '
                          f'{value!r}')
            return
        _check(f'{where}.min', ('vec3',), value['min'], errors)
        _check(f'{where}.max', ('vec3',), value['max'], errors)
        lo, hi = value['min'], value['max']
        if not errors and any(a >= b for a, b in zip(lo, hi, strict=True)):
            errors.append(f'{where}: min {lo} must be below max {hi} on every axis')
    elif k == 'ground':
        if value is None:
            return
        if not isinstance(value, dict):
            errors.append(f'{where}: must be a mapping (every key optional), got {value!r}')
            return
        _fields(where, value, GROUND_KEYS, errors)
    elif k == 'wind':
        if value is None:
            return
        if not isinstance(value, dict):
            errors.append(f'{where}: must be a mapping, got {value!r}')
            return
        for key in value:
            if key not in WIND_KEYS:
                errors.append(f'{where}.{key}: unknown key (allowed: {sorted(WIND_KEYS)})')
        for key, kk in WIND_KEYS.items():
            if key not in value:
                errors.append(f'{where}.{key}: missing')
            else:
                _check(f'{where}.{key}', (kk,), value[key], errors)


def _fields(where: str, mapping: dict, kinds: dict, errors: list[str]) -> None:
    """Add the errors of a mapping's fields: an unknown key, or a value not of its kind."""
    for key, value in mapping.items():
        if key not in kinds:
            errors.append(f'{where}.{key}: unknown key (allowed: {sorted(kinds)})')
        else:
            _check(f'{where}.{key}', kinds[key], value, errors)


def _waypoints(where: str, value, errors: list[str]) -> None:
    """Add the errors of a list of waypoints (mission.waypoints, a goal's)."""
    if not isinstance(value, list):
        errors.append(f'{where}: must be a list of {{goal, azimuth_deg, elevation_deg}}, '
                      f'got {value!r}')
        return
    if len(value) > MAX_WAYPOINTS:
        errors.append(f'{where}: at most {MAX_WAYPOINTS} (what the mission message holds), '
                      f'got {len(value)}')
    for i, w in enumerate(value):
        if not isinstance(w, dict) or 'goal' not in w:
            errors.append(f'{where}[{i}]: must be a mapping with a goal, got {w!r}')
            continue
        _fields(f'{where}[{i}]', w, WAYPOINT_KEYS, errors)


GOAL_KEYS = {'at': ('nonneg',), 'waypoints': ('waypoints',), 'goal': ('vec3',),
             'azimuth_deg': ('range', -360.0, 360.0), 'elevation_deg': ('range', 1e-3, 90.0),
             'set_down': ('bool',), 'cancel': ('bool',)}


def _goal_entries(entries) -> list[str]:
    """Return the errors of a scenario's ``goals:`` list (swarmlift.goals)."""
    if entries is None:
        return []
    if not isinstance(entries, list):
        return [f'goals: must be a list of {{at, goal, ...}} or {{at, cancel: true}}, got '
                f'{entries!r}']
    errors: list[str] = []
    for i, g in enumerate(entries):
        where = f'goals[{i}]'
        if not isinstance(g, dict) or 'at' not in g:
            errors.append(f'{where}: must be a mapping with at (s), got {g!r}')
            continue
        _fields(where, g, GOAL_KEYS, errors)
        if g.get('cancel') is True:
            extra = sorted(set(g) - {'at', 'cancel'})
            if extra:
                errors.append(f'{where}: a cancel takes no {", ".join(extra)}')
        elif 'goal' not in g:
            errors.append(f'{where}.goal: missing (or cancel: true)')
    return errors


def _overlapping_failures(fails: list) -> list[str]:
    """Return the overlaps among one agent's failure intervals, as errors.

    One agent's failure intervals [at, restart_at) must not overlap: while it is lost it
    cannot be lost again, and a later entry must not undo an earlier permanent loss.
    """
    spans: dict[int, list[tuple[float, float, int]]] = {}
    for i, f in enumerate(fails):
        if not isinstance(f, dict) or _num(f.get('at')) is None or \
                not isinstance(f.get('agent'), int):
            continue
        end = f.get('restart_at')
        end = math.inf if _num(end) is None else float(end)
        spans.setdefault(f['agent'], []).append((float(f['at']), end, i))
    errors = []
    for agent, items in sorted(spans.items()):
        items.sort()
        for (a0, a1, i), (b0, _, j) in zip(items, items[1:], strict=False):
            if b0 < a1:
                lost = 'for good' if math.isinf(a1) else f'until {a1}'
                errors.append(f'failures[{j}]: agent {agent} is already lost at {b0} '
                              f'(failures[{i}]: from {a0} {lost})')
    return errors


def validate(data: dict, source: str = '<scenario>') -> list[str]:
    """Return every error of a raw scenario mapping, each naming the field."""
    errors: list[str] = []
    for key in data:
        if key not in TOP_LEVEL:
            errors.append(f'{key}: unknown section (allowed: {sorted(TOP_LEVEL)})')
    for section, fields in SCHEMA.items():
        if section in ('failures', 'goals'):   # lists, checked below
            continue
        sec = data.get(section, {})
        if sec is None:
            sec = {}
        if not isinstance(sec, dict):
            errors.append(f'{section}: must be a mapping, got {sec!r}')
            continue
        _fields(section, sec, fields, errors)
    if 'law' in data and not isinstance(data['law'], str):
        errors.append(f"law: must be a law's name, module:Class or file.py:Class, got "
                      f'{data["law"]!r}')
    if 'law_params' in data and not isinstance(data['law_params'] or {}, dict):
        errors.append(f'law_params: must be a mapping, got {data["law_params"]!r}')
    ms = data.get('mission') if isinstance(data.get('mission'), dict) else {}
    for key in ('goal', 'duration'):
        if key not in ms and not (key == 'goal' and ms.get('wait_for_goals') is True):
            errors.append(f'mission.{key}: missing')
    errors += _goal_entries(data.get('goals'))
    fails = data.get('failures', []) or []
    n = (data.get('physics') or {}).get('n', 7)
    if not isinstance(fails, list):
        errors.append(f'failures: must be a list, got {fails!r}')
        fails = []
    for i, f in enumerate(fails):
        if not isinstance(f, dict) or 'agent' not in f or 'at' not in f:
            errors.append(f'failures[{i}]: must be a mapping with agent and at, got {f!r}')
            continue
        for key in f:
            if key not in ('agent', 'at', 'restart_at'):
                errors.append(f'failures[{i}].{key}: unknown key (allowed: agent, at, '
                              'restart_at)')
        if not isinstance(f['agent'], int) or isinstance(n, int) and not 1 <= f['agent'] <= n:
            errors.append(f'failures[{i}].agent: must be an agent index in 1..{n}, got '
                          f'{f["agent"]!r}')
        _check(f'failures[{i}].at', ('nonneg',), f['at'], errors)
        if f.get('restart_at') is not None:
            _check(f'failures[{i}].restart_at', ('nonneg',), f['restart_at'], errors)
            if _num(f['restart_at']) is not None and _num(f['at']) is not None and \
                    f['restart_at'] <= f['at']:
                errors.append(f'failures[{i}].restart_at: must be after at ({f["at"]}), got '
                              f'{f["restart_at"]!r}')
    errors += _overlapping_failures(fails)
    sim = data.get('sim') or {}
    ph = data.get('physics') if isinstance(data.get('physics'), dict) else {}
    engine = ph.get('engine', 'lumped')
    dt = sim.get('physics_dt', default_dt(engine, ph.get('mujoco_cable', 'tendon'))) \
        if isinstance(sim, dict) else None
    if isinstance(sim, dict) and not errors:
        try:
            check_rates(dt, sim.get('control_period', 0.01))
        except PhysicsError as exc:
            errors.append(f'sim.physics_dt: {exc}')
    ground = (data.get('world') or {}).get('ground') if isinstance(data.get('world'), dict) \
        else None
    mission = data.get('mission') if isinstance(data.get('mission'), dict) else {}
    for key in ('lift_off', 'set_down'):
        if mission.get(key) is True and ground is None:
            errors.append(f'mission.{key}: lift_off and set_down need a ground (world.ground) '
                          'for the payload to rest on')
    if isinstance(ground, dict) and not errors and engine == 'lumped':   # MuJoCo's own contact
        try:
            GroundParams(**ground).check_step(dt)
        except PhysicsError as exc:
            errors.append(str(exc))
    vehicle = data.get('vehicle') or {}
    if isinstance(vehicle, dict) and vehicle.get('model') == 'multirotor' and not errors:
        try:
            VehicleParams(**vehicle).check_step(dt)
        except PhysicsError as exc:
            errors.append(str(exc))
    return errors
