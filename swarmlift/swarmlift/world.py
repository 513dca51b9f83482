"""The simulated world of one scenario: physics state, lost agents, sensing, one control period
at a time. The in-process runner and the sim node both step this same object, so the
distributed run and the reference run integrate identically. Never imports rclpy.
"""

from __future__ import annotations

import numpy as np

from swarmlift.metrics import TRAJECTORY_KEYS
from swarmlift.physics import Model, Stepper
from swarmlift.scenario import Scenario
from swarmlift.sensing import Sensed, sense


class World:
    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.model = Model(sc.physics)
        self.stepper = Stepper(self.model, sc.physics_dt, sc.control_period)
        self.x = self.model.hover_state(sc.mission.start_centre)
        self.view = self.model.layout.view(self.x)
        self.tick = 0
        self.lost = np.zeros(sc.physics.n, dtype=bool)
        self.tensions = self.model.tensions(self.x)

    @property
    def n(self) -> int:
        return self.sc.physics.n

    @property
    def t(self) -> float:
        """Sim time of the current tick, s."""
        return self.tick * self.sc.control_period

    def sense(self) -> Sensed:
        return sense(self.view.r_a, self.sc.obstacles, self.sc.sensing_radius,
                     self.sc.detection_radius)

    def step(self, u: np.ndarray) -> None:
        """One control period with u (n, 3) held; a lost agent's input is zero (no control)."""
        if self.lost.any():
            u = np.where(self.lost[:, None], 0.0, u)
        self.stepper.advance(self.x, u, self.sc.wind_force(self.t))
        self.tensions = self.stepper.last_tensions
        self.tick += 1


class Recorder:
    """Trajectory samples in the layout of swarmlift.metrics.

    ``add`` keeps copies of the raw state (the sim calls it between the last answer of a tick
    and the next states, on its critical path); ``arrays`` derives the named parts."""

    def __init__(self) -> None:
        self._model = None
        self._t: list[float] = []
        self._x: list[np.ndarray] = []
        self._p: list[np.ndarray] = []
        self._tensions: list[np.ndarray] = []
        self._lost: list[np.ndarray] = []

    def add(self, world: World, p) -> None:
        self._model = world.model
        self._t.append(world.t)
        self._x.append(world.x.copy())
        self._p.append(np.array(p, dtype=float))
        self._tensions.append(world.tensions[:, 0].copy())
        self._lost.append(world.lost.copy())

    def arrays(self) -> dict:
        rows: dict[str, list] = {k: [] for k in TRAJECTORY_KEYS}
        for x in self._x:
            st = self._model.layout.view(x)
            for k in ('r_P', 'R', 'w', 'r_a'):
                rows[k].append(getattr(st, k))
            rows['nodes'].append(self._model.node_positions(x))
        rows.update(t=self._t, p=self._p, tensions=self._tensions, lost=self._lost)
        return {k: np.asarray(v) for k, v in rows.items()}
