"""Step the simulated world of one scenario, one control period at a time.

The world holds the physics state, the lost agents and the sensing. The in-process runner and the
sim node both step this same object, so the distributed run and the reference run integrate
identically, on whichever engine the scenario names (swarmlift.engines). Never imports rclpy.
"""

from __future__ import annotations

import numpy as np

from swarmlift import engines
from swarmlift.links import Estimator, Links, Outgoing
from swarmlift.scenario import Scenario
from swarmlift.sensing import Sensed, sense


class World:
    """The world of one scenario: physics state, lost agents, sensing."""

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.engine = engines.make(sc)
        self.x = self.engine.initial_state()   # the engine's state: read it, never write it
        self.view = self.engine.layout.view(self.x)
        self.tick = 0
        self.lost = np.zeros(sc.physics.n, dtype=bool)   # read it; lose and recover write it
        self.lost_since = np.full(sc.physics.n, np.nan)   # sim s each lost agent was lost at
        self.applied = np.zeros((sc.physics.n, 3))        # the input of the last step
        self._since_set = False
        self.tensions = self.engine.tensions(self.x)
        n, period = sc.physics.n, sc.control_period
        self.estimator = Estimator(sc.estimate, n, period) if sc.estimate.on else None
        self.links = Links(sc.links, n, period, self.engine.hover_input()) if sc.links.on \
            else None
        self._out: tuple[Outgoing, np.ndarray | None] | None = None
        self._compose()

    @property
    def n(self) -> int:
        """Return the number of agents."""
        return self.sc.physics.n

    @property
    def t(self) -> float:
        """Sim time of the current tick, s."""
        return self.tick * self.sc.control_period

    def lose(self, k: int) -> None:
        """Declare agent k (0-based) lost: its vehicle gets no control from its next step."""
        self.lost[k] = True

    def recover(self, k: int) -> None:
        """Take agent k (0-based) live again: its commands steer its vehicle once more."""
        self.lost[k] = False

    def thrust_forces(self) -> np.ndarray | None:
        """Return each multirotor's thrust force (n, 3) N, T b3; None for point masses."""
        return self.engine.vehicle_forces(self.x)

    def outgoing(self) -> tuple[Outgoing, np.ndarray | None]:
        """Return what the agents are sent at this tick, and who gets it (None: every one)."""
        if self._out is None:   # truth, at once: no estimates, no links
            st = self.view
            return Outgoing(self.tick, st.r_a, st.v_a, self.sense()), None
        return self._out

    def _compose(self) -> None:
        """Draw this tick's estimates and link events, whoever asks for them later."""
        if self.estimator is None and self.links is None:
            return
        st = self.view
        r, v = (st.r_a.copy(), st.v_a.copy()) if self.estimator is None else \
            self.estimator.estimate(st.r_a, st.v_a)
        measured = self.estimator.measure(st.r_a, r) if self.sc.estimate.measured else None
        out = Outgoing(self.tick, r, v, self.sense(), measured)
        self._out = (out, None) if self.links is None else self.links.deliver(out)

    def sense(self) -> Sensed:
        """Return what every agent senses now."""
        return sense(self.view.r_a, self.sc.obstacles, self.sc.sensing_radius,
                     self.sc.detection_radius)

    def step(self, u: np.ndarray, sent: np.ndarray | None = None) -> None:
        """Advance one control period with the commands u (n, 3) held.

        ``sent`` says which agents sent their u[k] this tick (None: every live one); with links
        the vehicles apply what reached them (swarmlift.links). A lost agent's vehicle gets no
        control: it holds the input it last had for the scenario's ``lost_hold`` s (its
        failsafe), then zero.
        """
        if self.links is not None:
            u = self.links.commands(self.tick, u, ~self.lost if sent is None else sent)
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
        self.engine.advance(self.x, u, self.sc.wind_force(self.t))
        self.tensions = self.engine.last_tensions
        self.tick += 1
        self._compose()
