"""Read and check scenario files: one loader and validator for every runner and node.

Scenario files: one loader and validator, shared by the in-process runner, the launcher and
the nodes' parameter files. A file is validated as a whole before anything runs; every error
names the field, the value and what is allowed. Never imports rclpy.

A scenario may start with ``extends: other.yaml`` (a path relative to it, or a shipped scenario
by name, ``extends: nominal``, when loaded through swarmlift_ros.scenarios): its mappings are
merged over those of the other file, key by key. This module reads files; the shipped
scenarios are found by name through the ament index (swarmlift_ros.scenarios).
"""

from __future__ import annotations

import copy
import math
import pathlib
from dataclasses import dataclass

import numpy as np
import yaml

from swarmlift.controller import ControlError, ControlParams, Mission
from swarmlift.failures import Failure
from swarmlift.files import InputError, InvalidContent, read_text, yaml_problem
from swarmlift.physics_params import PhysicsError, PhysicsParams, check_rates, ring_anchors


class ScenarioError(InvalidContent):
    """A scenario file is invalid. ``errors`` lists every problem found."""


# section -> field -> (kind, *bounds). Kinds: 'pos' a finite number > 0, 'nonneg' >= 0,
# ('range', lo, hi) in [lo, hi], ('int', lo) an integer >= lo, 'vec3' three finite numbers
# ('vec3pos' each > 0, 'vec3nonneg' each >= 0), 'points' a list of vec3, 'wind' the mapping of
# WIND_KEYS. 'failures' is checked on its own (validate).
SCHEMA: dict[str, dict[str, tuple]] = {
    'physics': {
        'n': ('int', 3), 't_n': ('int', 1), 'm_P': ('pos',), 'inertia': ('vec3pos',),
        'm': ('pos',), 'm_t': ('pos',), 'l_free': ('pos',), 'k_t': ('pos',),
        'b_t': ('nonneg',), 'c_agent': ('nonneg',), 'c_payload': ('nonneg',), 'g': ('nonneg',),
        'anchor_radius': ('pos',),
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
    },
    'world': {'obstacles': ('points',), 'wind': ('wind',)},
    'payload_shape': {'radius': ('pos',), 'length': ('pos',)},
    'sim': {'control_period': ('pos',), 'physics_dt': ('pos',), 'output_rate': ('pos',),
            'loss_timeout': ('pos',), 'lost_hold': ('nonneg',)},
    'failures': {},
}
WIND_KEYS = {'amplitude': 'nonneg', 'frequency': 'nonneg', 'direction': 'vec3',
             'start': 'nonneg', 'end': 'nonneg'}
TOP_LEVEL = set(SCHEMA) | {'name', 'description', 'extends'}


@dataclass(frozen=True)
class Wind:
    """F = A sin(2 pi f (t - start)) d for start <= t <= end, on the payload CoM, N."""

    amplitude: float
    frequency: float
    direction: np.ndarray
    start: float
    end: float

    def force(self, t: float) -> np.ndarray:
        """Return the wind force on the payload at sim time t, N."""
        if not self.start <= t <= self.end or self.amplitude == 0:
            return np.zeros(3)
        return self.amplitude * math.sin(2 * math.pi * self.frequency * (t - self.start)) * \
            self.direction


class _UniqueKeyLoader(yaml.SafeLoader):
    """Load YAML safely, refusing a key given twice in one mapping.

    YAML's safe loader, but a key given twice in one mapping is an error (plain YAML keeps
    the last value silently).
    """


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: the base constructor says so
            break
        line = key_node.start_mark.line + 1
        if first is not None:
            raise ScenarioError(str(loader.name), [
                f'{key}: given twice in one mapping (lines {first} and {line})'])
        seen[key] = line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _unique_mapping)


def check_duration(value: float | None, what: str = 'duration') -> str | None:
    """Why a duration override (s) is unusable, or None (None: the scenario's own)."""
    if value is None:
        return None
    if not math.isfinite(value) or value <= 0:
        return f'{what} must be a finite number of seconds > 0, got {value!r}'
    return None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: physics, control, mission, world and sim settings."""

    name: str
    physics: PhysicsParams
    control: ControlParams
    mission: Mission
    duration: float
    sensing_radius: float
    detection_radius: float
    obstacles: np.ndarray          # (m, 3)
    wind: Wind | None
    failures: tuple[Failure, ...]
    control_period: float
    physics_dt: float
    output_rate: float
    loss_timeout: float
    payload_radius: float
    payload_length: float
    source: str
    raw: dict
    # sim s a vehicle whose agent is lost (killed, or cut off) holds the last input it had
    # before it goes to zero: its failsafe (0: zero at once)
    lost_hold: float = 0.0

    @property
    def ticks(self) -> int:
        """Control ticks of the mission's duration."""
        return self.ticks_in(self.duration)

    def ticks_in(self, seconds: float) -> int:
        """Control ticks in ``seconds`` of sim time."""
        return int(round(seconds / self.control_period))

    def every(self, rate: float) -> int:
        """Control ticks between two samples or messages at ``rate`` Hz (at least 1)."""
        return max(1, int(round(1.0 / (rate * self.control_period))))

    @property
    def substeps(self) -> int:
        """Return the physics steps per control period."""
        return check_rates(self.physics_dt, self.control_period)

    def wind_force(self, t: float) -> np.ndarray:
        """Return the wind force on the payload at sim time t, N."""
        return np.zeros(3) if self.wind is None else self.wind.force(t)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) \
            else v
    return out


def read_raw(path: str | pathlib.Path, _seen: tuple = (),
             bases: tuple[pathlib.Path, ...] = ()) -> dict:
    """Return the merged mapping of a scenario file and the files it extends.

    The merged mapping of a scenario file. ``extends`` names a file relative to it, or a
    scenario in one of ``bases`` by name (swarmlift_ros.scenarios passes the shipped ones).
    """
    path = resolve(path)
    if path in _seen:
        raise ScenarioError(str(path), [f'extends: cycle through {path.name}'])
    try:
        loader = _UniqueKeyLoader(read_text(path, 'scenario file'))
        loader.name = str(path)
        try:
            data = loader.get_single_data()
        finally:
            loader.dispose()
    except InputError as exc:
        raise ScenarioError(str(path), [exc.reason]) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(str(path), [yaml_problem(exc)]) from None
    if not isinstance(data, dict):
        raise ScenarioError(str(path), ['the file must hold a mapping'])
    if 'extends' in data:
        base = read_raw(_base_of(path, str(data['extends']), bases), _seen + (path,), bases)
        data = _merge(base, {k: v for k, v in data.items() if k != 'extends'})
    return data


def _base_of(path: pathlib.Path, extends: str, bases: tuple[pathlib.Path, ...]) -> pathlib.Path:
    beside = path.parent / extends
    if beside.is_file():
        return beside
    for folder in bases:
        for cand in (folder / extends, folder / f'{extends}.yaml'):
            if cand.is_file():
                return cand
    where = f'beside {path.name}' + (' or among ' + ', '.join(map(str, bases)) if bases else '')
    raise ScenarioError(str(path), [f'extends: {extends}: no such scenario {where}'])


def resolve(path: str | pathlib.Path) -> pathlib.Path:
    """Return an existing scenario file's path, or raise ScenarioError."""
    p = pathlib.Path(path)
    if not p.exists():   # a folder or a FIFO is read_text's to refuse, with what it is
        raise ScenarioError(str(path), ['no such scenario file'])
    return p.resolve()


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
    elif k == 'points':
        if not isinstance(value, list):
            errors.append(f'{where}: must be a list of [x, y, z] points, got {value!r}')
        else:
            for i, pt in enumerate(value):
                _check(f'{where}[{i}]', ('vec3',), pt, errors)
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
        if section == 'failures':
            continue
        sec = data.get(section, {})
        if sec is None:
            sec = {}
        if not isinstance(sec, dict):
            errors.append(f'{section}: must be a mapping, got {sec!r}')
            continue
        for key, value in sec.items():
            if key not in fields:
                errors.append(f'{section}.{key}: unknown key (allowed: {sorted(fields)})')
            else:
                _check(f'{section}.{key}', fields[key], value, errors)
    for section, key in (('mission', 'goal'), ('mission', 'duration')):
        if key not in (data.get(section) or {}):
            errors.append(f'{section}.{key}: missing')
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
    if isinstance(sim, dict) and not errors:
        try:
            check_rates(sim.get('physics_dt', 2.5e-4), sim.get('control_period', 0.01))
        except PhysicsError as exc:
            errors.append(f'sim.physics_dt: {exc}')
    return errors


def set_key(data: dict, key: str, value) -> None:
    """Set the dotted ``key`` (``mission.azimuth_deg``) of a raw scenario mapping in place.

    A missing or empty section on the way becomes a mapping.
    """
    *parents, leaf = key.split('.')
    node = data
    for part in parents:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[leaf] = value


def with_changes(data: dict, changes: dict, source: str = '<scenario>') -> Scenario:
    """Return the scenario of a raw mapping with dotted keys changed, validated and built.

    Raises ScenarioError listing every error, as a file with those values would.
    """
    data = copy.deepcopy(data)
    for key, value in changes.items():
        set_key(data, key, value)
    errors = validate(data, source)
    if errors:
        raise ScenarioError(source, errors)
    return build(data, source)


def load(path: str | pathlib.Path, bases: tuple[pathlib.Path, ...] = ()) -> Scenario:
    """Read, merge, validate and build a scenario; raises ScenarioError listing every error."""
    src = resolve(path)
    data = read_raw(src, bases=bases)
    errors = validate(data, str(src))
    if errors:
        raise ScenarioError(str(src), errors)
    return build(data, str(src))


def build(data: dict, source: str = '<scenario>') -> Scenario:
    """Build the Scenario of a validated raw mapping."""
    ph = dict(data.get('physics') or {})
    ct = dict(data.get('control') or {})
    ms = dict(data['mission'])
    world = data.get('world') or {}
    sim = data.get('sim') or {}
    shape = data.get('payload_shape') or {}
    try:
        radius = ph.pop('anchor_radius', 5.0)
        n = ph.get('n', 7)
        physics = PhysicsParams(**ph, anchors=ring_anchors(n, radius))
        sensing = ct.pop('sensing_radius', 6.0)
        detection = ct.pop('detection_radius', 7.0)
        control = ControlParams(**ct, cable_length=physics.cable_length,
                                u_g=physics.u_hover)
        mission = Mission(goal=ms['goal'], azimuth=math.radians(ms.get('azimuth_deg', 0.0)),
                          elevation=math.radians(ms.get('elevation_deg', 90.0)), n=physics.n,
                          start_time=0.0, start_centre=ms.get('start', [0.0, 0.0, 0.0]))
    except (PhysicsError, ControlError, TypeError) as exc:
        raise ScenarioError(source, [str(exc)]) from None
    wind = None
    if world.get('wind'):
        w = world['wind']
        d = np.asarray(w['direction'], dtype=float)
        if np.linalg.norm(d) == 0:
            raise ScenarioError(source, ['world.wind.direction: must not be zero'])
        wind = Wind(float(w['amplitude']), float(w['frequency']), d / np.linalg.norm(d),
                    float(w['start']), float(w['end']))
    obstacles = np.asarray(world.get('obstacles') or [], dtype=float).reshape(-1, 3)
    failures = tuple(Failure(int(f['agent']), float(f['at']),
                             None if f.get('restart_at') is None else float(f['restart_at']))
                     for f in (data.get('failures') or []))
    return Scenario(
        name=str(data.get('name', pathlib.Path(source).stem)), physics=physics,
        control=control, mission=mission, duration=float(ms['duration']),
        sensing_radius=float(sensing), detection_radius=float(detection),
        obstacles=obstacles, wind=wind, failures=failures,
        control_period=float(sim.get('control_period', 0.01)),
        physics_dt=float(sim.get('physics_dt', 2.5e-4)),
        output_rate=float(sim.get('output_rate', 10.0)),
        loss_timeout=float(sim.get('loss_timeout', 0.5)),
        payload_radius=float(shape.get('radius', 5.0)),
        payload_length=float(shape.get('length', 10.0)), source=source, raw=data,
        lost_hold=float(sim.get('lost_hold', 0.0)))
