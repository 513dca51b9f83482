"""Step the simulated world of one scenario, one control period at a time.

The world holds the physics state, the lost agents and the sensing. The in-process runner and the
sim node both step this same object, so the distributed run and the reference run integrate
identically. Never imports rclpy.
"""

from __future__ import annotations

import numpy as np

from swarmlift.physics import Model, Stepper
from swarmlift.scenario import Scenario
from swarmlift.sensing import Sensed, sense


class World:
    """The world of one scenario: physics state, lost agents, sensing."""

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.model = Model(sc.physics, sc.vehicle)
        self.stepper = Stepper(self.model, sc.physics_dt, sc.control_period)
        self.x = self.model.hover_state(sc.mission.start_centre)
        self.view = self.model.layout.view(self.x)
        self.tick = 0
        self.lost = np.zeros(sc.physics.n, dtype=bool)
        self.lost_since = np.full(sc.physics.n, np.nan)   # sim s each lost agent was lost at
        self.applied = np.zeros((sc.physics.n, 3))        # the input of the last step
        self._since_set = False
        self.tensions = self.model.tensions(self.x)

    @property
    def n(self) -> int:
        """Return the number of agents."""
        return self.sc.physics.n

    @property
    def t(self) -> float:
        """Sim time of the current tick, s."""
        return self.tick * self.sc.control_period

    def thrust_forces(self) -> np.ndarray | None:
        """Return each multirotor's thrust force (n, 3) N, T b3; None for point masses."""
        st = self.view
        if st.R_v is None:
            return None
        return st.thrust[:, None] * st.R_v[:, :, 2]

    def sense(self) -> Sensed:
        """Return what every agent senses now."""
        return sense(self.view.r_a, self.sc.obstacles, self.sc.sensing_radius,
                     self.sc.detection_radius)

    def step(self, u: np.ndarray) -> None:
        """Advance one control period with the inputs u (n, 3) held.

        One control period with u (n, 3) held. A lost agent's vehicle gets no control: it
        holds the input it last had for the scenario's ``lost_hold`` s (its failsafe), then
        zero.
        """
        if self.lost.any():
            since = self.lost_since
            since[self.lost & np.isnan(since)] = self.t
            since[~self.lost] = np.nan
            keep = self.lost & (self.t - since < self.sc.lost_hold - 1e-9)
            u = np.where(self.lost[:, None], np.where(keep[:, None], self.applied, 0.0), u)
            self._since_set = True
        elif self._since_set:   # the last lost agent is back (no scan while all are live)
            self.lost_since[:] = np.nan
            self._since_set = False
        self.applied[:] = u
        self.stepper.advance(self.x, u, self.sc.wind_force(self.t))
        self.tensions = self.stepper.last_tensions
        self.tick += 1
