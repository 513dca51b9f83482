"""Read and check scenario files: one loader and validator for every runner and node.

Scenario files: one loader and validator, shared by the in-process runner, the launcher and
the nodes' parameter files. A file is validated as a whole before anything runs; every error
names the field, the value and what is allowed. Never imports rclpy.

A scenario may start with ``extends: other.yaml`` (a path relative to it, or a shipped scenario
by name, ``extends: nominal``, when loaded through swarmlift_ros.scenarios): its mappings are
merged over those of the other file, key by key. This module reads files; the shipped
scenarios are found by name through the ament index (swarmlift_ros.scenarios).

The checks of a raw mapping are swarmlift.scenario_checks.
"""

from __future__ import annotations

import copy
import math
import pathlib
from dataclasses import dataclass, field

import numpy as np
import yaml

from swarmlift import goals as goals_mod
from swarmlift import laws
from swarmlift.controller import ControlError, ControlParams, Mission
from swarmlift.failures import Failure
from swarmlift.files import InputError, InvalidContent, missing_reason, read_text, yaml_problem
from swarmlift.links import EstimateParams, LinkParams
from swarmlift.physics_params import (
    GroundParams,
    PhysicsError,
    PhysicsParams,
    VehicleParams,
    check_rates,
    default_dt,
    ring_anchors,
)
from swarmlift.scenario_checks import validate


class ScenarioError(InvalidContent):
    """A scenario file is invalid. ``errors`` lists every problem found."""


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

    Plain YAML keeps the last value of a key given twice, silently.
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
    vehicle: VehicleParams = VehicleParams()   # the paper's point mass unless the file says
    estimate: EstimateParams = EstimateParams()   # the truth unless the file says
    links: LinkParams = LinkParams()              # perfect links unless the file says
    law: str = 'paper'                            # swarmlift.laws: a name or module:Class
    law_params: dict = field(default_factory=dict)   # the law's own settings
    ground: GroundParams | None = None            # world.ground; None: the paper's, none
    goals: tuple = ()                             # swarmlift.goals.Goal: the goals: list
    bounds: tuple = goals_mod.DEFAULT_BOUNDS      # world.bounds (min, max): where goals may go
    engine: str = 'lumped'                        # physics.engine: swarmlift.engines
    mujoco_cable: str = 'tendon'                  # physics.mujoco_cable: tendon | chain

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
             bases: tuple[pathlib.Path, ...] = (), what: str = 'scenario') -> dict:
    """Return the merged mapping of a scenario file and the files it extends.

    ``extends`` names a file relative to it, or one in one of ``bases`` by name
    (swarmlift_ros.scenarios passes the shipped scenarios). Campaign specs extend each other
    the same way (``what`` names the kind of file in the errors).
    """
    path = resolve(path, what)
    if path in _seen:
        raise ScenarioError(str(path), [f'extends: cycle through {path.name}'])
    try:
        loader = _UniqueKeyLoader(read_text(path, f'{what} file'))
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
        base = read_raw(_base_of(path, str(data['extends']), bases, what), _seen + (path,),
                        bases, what)
        data = _merge(base, {k: v for k, v in data.items() if k != 'extends'})
    return data


def _base_of(path: pathlib.Path, extends: str, bases: tuple[pathlib.Path, ...],
             what: str = 'scenario') -> pathlib.Path:
    beside = path.parent / extends
    if beside.is_file():
        return beside
    for folder in bases:
        for cand in (folder / extends, folder / f'{extends}.yaml'):
            if cand.is_file():
                return cand
    where = f'beside {path.name}' + (' or among ' + ', '.join(map(str, bases)) if bases else '')
    raise ScenarioError(str(path), [f'extends: {extends}: no such {what} {where}'])


def resolve(path: str | pathlib.Path, what: str = 'scenario') -> pathlib.Path:
    """Return an existing scenario file's path, or raise ScenarioError."""
    p = pathlib.Path(path)
    if not p.exists():   # a folder or a FIFO is read_text's to refuse, with what it is
        raise ScenarioError(str(path), [missing_reason(p, f'{what} file')])
    return p.resolve()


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


def with_law(sc: Scenario, law: str | None) -> Scenario:
    """Return ``sc`` flown with ``law`` (None: as it is); ScenarioError for an unknown law."""
    return with_flags(sc, law=law)


def with_flags(sc: Scenario, law: str | None = None, engine: str | None = None,
               sets: tuple[str, ...] | list[str] = ()) -> Scenario:
    """Return ``sc`` with a command line's --law, --engine and --set KEY=VALUE applied.

    A VALUE is read as YAML (``--set links.state_latency=0.05``, ``--set 'failures=[{agent: 3,
    at: 12}]'``); the result is validated as a file with those values would be.
    """
    changes: dict = {}
    if law:
        changes['law'] = law
    if engine:
        changes['physics.engine'] = engine
    for item in sets:
        key, eq, value = item.partition('=')
        if not eq or not key.strip():
            raise ScenarioError(sc.source, [f'--set {item!r}: must be KEY=VALUE (a dotted key '
                                            'of the scenario, a YAML value)'])
        try:
            changes[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ScenarioError(sc.source, [f'--set {item!r}: the value is not YAML '
                                            f'({yaml_problem(exc)})']) from None
    return sc if not changes else with_changes(sc.raw, changes, sc.source)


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


def goal_problems(goal: np.ndarray, obstacles: np.ndarray, repulsion: float) -> list[str]:
    """Return why a goal cannot be meant: at an obstacle point, or inside its repulsion range.

    The swarm cannot settle where the obstacle field (Eq. 45, range L_o) pushes it away.
    """
    out = []
    for i, point in enumerate(obstacles):
        d = float(np.linalg.norm(goal - point))
        if d < repulsion:
            out.append(f'mission.goal: {goal.tolist()} is {d:.2f} m from world.obstacles[{i}] '
                       f'{point.tolist()}, inside its repulsion range (control.L_o = '
                       f'{repulsion:g} m): the swarm cannot settle there; move the goal or the '
                       'obstacle')
    return out


def build(data: dict, source: str = '<scenario>') -> Scenario:
    """Build the Scenario of a validated raw mapping."""
    ph = dict(data.get('physics') or {})
    ct = dict(data.get('control') or {})
    ms = dict(data['mission'])
    world = data.get('world') or {}
    sim = data.get('sim') or {}
    shape = data.get('payload_shape') or {}
    try:
        vehicle = VehicleParams(**(data.get('vehicle') or {}))
        ground = None if world.get('ground') is None else GroundParams(**world['ground'])
        estimate = EstimateParams(**(data.get('estimate') or {}))
        links = LinkParams(**(data.get('links') or {}))
        links.delays(float(sim.get('control_period', 0.01)))
        radius = ph.pop('anchor_radius', 5.0)
        engine = str(ph.pop('engine', 'lumped'))
        cable = str(ph.pop('mujoco_cable', 'tendon'))
        n = ph.get('n', 7)
        physics = PhysicsParams(**ph, anchors=ring_anchors(n, radius))
        sensing = ct.pop('sensing_radius', 6.0)
        detection = ct.pop('detection_radius', 7.0)
        control = ControlParams(**ct, cable_length=physics.cable_length,
                                u_g=physics.u_hover)
        rest = math.nan if ground is None else \
            ground.height + 0.5 * float(shape.get('length', 10.0))
        waypoints = tuple((w['goal'], math.radians(w.get('azimuth_deg', 0.0)),
                           math.radians(w.get('elevation_deg', 90.0)))
                          for w in ms.get('waypoints') or [])
        lift_off = bool(ms.get('lift_off', False))
        start = ms.get('start', [0.0, 0.0, 0.0])
        if lift_off and ground is not None:   # resting on the ground at the start's x, y
            start = [start[0], start[1], rest]
        wait = bool(ms.get('wait_for_goals', False))
        mission = Mission(goal=ms.get('goal', start),
                          azimuth=math.radians(ms.get('azimuth_deg', 0.0)),
                          elevation=math.radians(ms.get('elevation_deg', 90.0)), n=physics.n,
                          start_time=0.0, start_centre=start, waypoints=waypoints,
                          lift_off=lift_off, set_down=bool(ms.get('set_down', False)),
                          rest_height=rest, wait=wait)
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
    goal_errors = goal_problems(mission.goal, obstacles, control.L_o)
    if goal_errors:
        raise ScenarioError(source, goal_errors)
    law = str(data.get('law', 'paper'))
    law_params = dict(data.get('law_params') or {})
    period = float(sim.get('control_period', 0.01))
    bounds = goals_mod.DEFAULT_BOUNDS if not world.get('bounds') else \
        (tuple(map(float, world['bounds']['min'])), tuple(map(float, world['bounds']['max'])))
    goals = goals_mod.of_scenario(data.get('goals'), period)
    errors = [f'goals[{i}]: {why}' for i, g in enumerate(goals)
              for why in goals_mod.problems(g.stops, g.set_down, g.cancel, bounds, rest)]
    if errors:
        raise ScenarioError(source, errors)
    if (mission.delivery or goals) and law == 'paper':
        raise ScenarioError(source, ["mission: waypoints, lift_off, set_down, wait_for_goals "
                                     "and goals are a delivery, which the paper's law does not "
                                     "fly (it takes one goal, from the air): use law: robust"])
    try:   # the law is found (and a user's module imported) here, before anything starts
        laws.resolve(law)
    except laws.LawError as exc:
        raise ScenarioError(source, [f'law: {exc}']) from None
    failures = tuple(Failure(int(f['agent']), float(f['at']),
                             None if f.get('restart_at') is None else float(f['restart_at']))
                     for f in (data.get('failures') or []))
    return Scenario(
        name=str(data.get('name', pathlib.Path(source).stem)), physics=physics,
        control=control, mission=mission, duration=float(ms['duration']),
        sensing_radius=float(sensing), detection_radius=float(detection),
        obstacles=obstacles, wind=wind, failures=failures,
        control_period=float(sim.get('control_period', 0.01)),
        physics_dt=float(sim.get('physics_dt', default_dt(engine, cable))),
        output_rate=float(sim.get('output_rate', 10.0)),
        loss_timeout=float(sim.get('loss_timeout', 0.5)),
        payload_radius=float(shape.get('radius', 5.0)),
        payload_length=float(shape.get('length', 10.0)), source=source, raw=data,
        lost_hold=float(sim.get('lost_hold', 0.0)), vehicle=vehicle, estimate=estimate,
        links=links, law=law, law_params=law_params, ground=ground, goals=goals,
        bounds=bounds, engine=engine, mujoco_cable=cable)
