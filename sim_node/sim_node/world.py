"""The simulated world of one scenario: physics state, lost agents, sensing, one control period
at a time. The in-process runner and the sim node both step this same object, so the
distributed run and the reference run integrate identically. Never imports rclpy.
"""

from __future__ import annotations

import numpy as np

from sim_node.physics import Model, Stepper
from sim_node.sensing import Sensed, sense
from swarmlift.metrics import TRAJECTORY_KEYS
from swarmlift.scenario import Scenario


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
        u = np.where(self.lost[:, None], 0.0, u)
        self.stepper.advance(self.x, u, self.sc.wind_force(self.t))
        self.tensions = self.stepper.last_tensions
        self.tick += 1


class Recorder:
    """Trajectory samples in the layout of swarmlift.metrics."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {k: [] for k in TRAJECTORY_KEYS}

    def add(self, world: World, p: np.ndarray) -> None:
        st = world.view
        r = self.rows
        r['t'].append(world.t)
        r['r_P'].append(st.r_P.copy())
        r['R'].append(st.R.copy())
        r['w'].append(st.w.copy())
        r['r_a'].append(st.r_a.copy())
        r['nodes'].append(world.model.node_positions(world.x))
        r['p'].append(p.copy())
        r['tensions'].append(world.tensions[:, 0].copy())
        r['lost'].append(world.lost.copy())

    def arrays(self) -> dict:
        return {k: np.asarray(v) for k, v in self.rows.items()}
