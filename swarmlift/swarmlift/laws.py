"""Control laws as plug-ins: what a law is given each tick, what it returns, and where it is found.

A law is one agent's: it is made once per agent (and again when the agent's process restarts)
from a ``LawSetup``, and each control tick it is given an ``Observation`` and returns u_k, the
force (N, world frame) its vehicle is to apply. It is given only what a real agent could
measure or be told; it never sees the payload's state. The agent node and the in-process runner
build the same Observation and call the same ``command``, so that a lock-step distributed run
equals the in-process run bit for bit for every law (docs/laws.md).

A law is named in the scenario (``law: paper``, ``law_params: {...}``) or with ``--law``:

- a built-in name (``paper``: the paper's law, swarmlift.controller; ``robust``:
  swarmlift.robust_law);
- a name an installed package registers in the entry point group ``swarmlift.laws``;
- ``package.module:Class``, or ``path/to/file.py:Class``, a user's own.

Never imports rclpy.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import math
import pathlib
import sys
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from swarmlift.controller import AgentController, ControlError, ControlParams, Mission

ENTRY_POINTS = 'swarmlift.laws'

Vec = tuple[float, float, float]


class LawError(ValueError):
    """A law that cannot be found or made; the message names it and what is known."""


class Observation(NamedTuple):
    """What an agent knows at one control tick: all a law is given, besides its setup."""

    t: float                                # s: the stamp of the state (when it was composed)
    position: Vec                           # m, world: its own position estimate
    velocity: Vec                           # m/s, world: its own velocity estimate
    neighbours: list[tuple[int, Vec, Vec]]  # (agent id, position, velocity), sensing radius
    obstacles: list[Vec]                    # m, world: obstacle points, detection radius
    now: float = math.nan                   # s: the sim time of the tick it answers (t, or
    #                                         later by the state link's latency)


@dataclass(frozen=True)
class LawSetup:
    """What an agent is told once, before it flies: who it is and what it is part of."""

    agent_id: int               # 1-based
    control: ControlParams      # the scenario's control section, its cable length and u_g
    mission: Mission            # goal, azimuth, elevation, swarm size, start time and centre
    control_period: float       # s
    anchor: Vec = (0.0, 0.0, 0.0)   # m, body frame: where its cable meets the payload
    params: dict = field(default_factory=dict)   # the scenario's law_params, for this law
    formation: tuple[Vec, ...] = ()  # m, body frame: every agent's anchor, agent 1 first


class Law:
    """The interface of a law: subclass it (or provide the same two members)."""

    # whether it takes goals at run time (swarmlift.goals): ``goal`` is then called with every
    # goal of the run, in order, before the first tick it is in force at
    accepts_goals = False

    def __init__(self, setup: LawSetup) -> None:
        self.setup = setup

    def update(self, obs: Observation) -> Vec:
        """Return u_k (N, world frame) for this tick."""
        raise NotImplementedError

    def goal(self, goal) -> None:
        """Take a goal given at run time (swarmlift.goals.Goal), in force from goal.tick on."""
        raise LawError(f'law {type(self).__name__} takes no goals at run time')

    @property
    def centre(self) -> Vec:
        """Return the agent's own estimate of the swarm centre p(t) (m); NaN if it has none."""
        return (math.nan, math.nan, math.nan)


class PaperLaw(Law):
    """The paper's law (swarmlift.controller): Eq. 40 with its fields, PID and p(t)."""

    def __init__(self, setup: LawSetup) -> None:
        super().__init__(setup)
        self._ctrl = AgentController(setup.control, setup.mission, setup.control_period)

    def update(self, obs: Observation) -> Vec:
        """Return Eq. 40's u_k from the observation."""
        return self._ctrl.update(obs.t, obs.position, obs.velocity,
                                 [p for _, p, _ in obs.neighbours], obs.obstacles)

    @property
    def centre(self) -> Vec:
        """Return p(t) of Eq. 65, as this agent integrates it."""
        return self._ctrl.centre


# the built-in laws; a module named is imported when its law is asked for (it imports this one)
BUILTIN: dict[str, type | str] = {'paper': PaperLaw, 'robust': 'swarmlift.robust_law:RobustLaw'}


def known() -> list[str]:
    """Return the names of the built-in laws and of those installed packages register."""
    try:
        registered = [ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINTS)]
    except Exception:  # noqa: BLE001 - a broken distribution's metadata: none from it
        registered = []
    return sorted(set(BUILTIN) | set(registered))


def resolve(spec: str) -> type:
    """Return the law class ``spec`` names, or raise LawError saying which are known."""
    spec = str(spec).strip()
    if spec in BUILTIN:
        law = BUILTIN[spec]
        if isinstance(law, str):
            module, _, name = law.partition(':')
            return getattr(importlib.import_module(module), name)
        return law
    if ':' not in spec:
        for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
            if ep.name == spec:
                return _checked(ep.load(), spec)
        raise LawError(f'unknown law {spec!r}: known are {", ".join(known())}, or give '
                       'module:Class or path/to/file.py:Class')
    where, _, name = spec.rpartition(':')
    try:
        if where.endswith('.py'):
            module = _from_file(pathlib.Path(where))
        else:
            module = importlib.import_module(where)
    except LawError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: whatever it raises
        raise LawError(f'law {spec!r}: cannot import {where} ({type(exc).__name__}: '
                       f'{exc})') from None
    if not hasattr(module, name):
        raise LawError(f'law {spec!r}: {where} has no {name}')
    return _checked(getattr(module, name), spec)


def _from_file(path: pathlib.Path):
    if not path.is_file():
        raise LawError(f'law file {path}: no such file')
    key = f'swarmlift_user_law_{abs(hash(str(path.resolve())))}'
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    spec.loader.exec_module(module)
    return module


def _checked(cls, spec: str) -> type:
    if not callable(cls) or not callable(getattr(cls, 'update', None)):
        raise LawError(f'law {spec!r}: not a law (a class with update(obs) and centre)')
    return cls


def make(spec: str, setup: LawSetup) -> Law:
    """Return a new law ``spec`` for the agent of ``setup``."""
    cls = resolve(spec)
    try:
        return cls(setup)
    except ControlError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's constructor: whatever it raises
        raise LawError(f'law {spec!r}: could not be made for agent {setup.agent_id} '
                       f'({type(exc).__name__}: {exc})') from None


def command(law: Law, obs: Observation) -> tuple[Vec | None, str | None]:
    """Return (u_k, None), or (None, why) when the law raised or gave no finite 3-vector.

    A ControlError (the paper's law refusing its inputs) is raised on: the caller drops the
    state. What a law's failure does, in both runs alike: its agent sends no command for
    that tick, and is declared lost (docs/laws.md).
    """
    try:
        u = law.update(obs)
    except ControlError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's law: whatever it raises
        return None, f'raised {type(exc).__name__}: {exc}'
    try:
        ux, uy, uz = (float(c) for c in u)
    except (TypeError, ValueError):
        return None, f'returned {u!r}, not 3 numbers'
    if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(uz)):
        return None, f'returned a force that is not finite: {[ux, uy, uz]}'
    return (ux, uy, uz), None


def setup_of(sc, k: int) -> LawSetup:
    """Return the LawSetup of agent k (0-based) of scenario ``sc``."""
    return LawSetup(agent_id=k + 1, control=sc.control, mission=sc.mission,
                    control_period=sc.control_period,
                    anchor=tuple(float(c) for c in np.asarray(sc.physics.anchors)[k]),
                    params=dict(sc.law_params), formation=formation_of(sc))


def formation_of(sc) -> tuple[Vec, ...]:
    """Return every agent's anchor (m, body frame) of scenario ``sc``, agent 1 first."""
    return tuple(tuple(float(c) for c in a) for a in np.asarray(sc.physics.anchors).tolist())
