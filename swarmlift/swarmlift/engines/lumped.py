"""The paper's lumped-mass model (swarmlift.physics), the default engine, as it always ran."""

from __future__ import annotations

import numpy as np

from swarmlift.physics import Model, Stepper


class Engine:
    """Rigid payload, cables of lumped masses that go slack, point-mass or multirotor agents."""

    name = 'lumped'

    def __init__(self, sc) -> None:
        self.model = Model(sc.physics, sc.vehicle, sc.ground,
                           (sc.payload_radius, sc.payload_length))
        self.stepper = Stepper(self.model, sc.physics_dt, sc.control_period)
        self.layout = self.model.layout
        self.multirotor = self.model.multirotor
        self._mission = sc.mission

    def initial_state(self) -> np.ndarray:
        """Return the state at the mission's start: landed for a lift-off, else hovering."""
        ms = self._mission
        return self.model.landed_state(ms.start_centre) if ms.lift_off \
            else self.model.hover_state(ms.start_centre)

    def advance(self, x: np.ndarray, u: np.ndarray, f_ext: np.ndarray) -> None:
        """Integrate x in place over one control period with u and f_ext held."""
        self.stepper.advance(x, u, f_ext)

    @property
    def last_tensions(self) -> np.ndarray:
        """Segment tensions at the start of the last physics step (n, t_n + 1) N."""
        return self.stepper.last_tensions

    def tensions(self, x: np.ndarray) -> np.ndarray:
        """Return the segment tensions of state x (n, t_n + 1) N."""
        return self.model.tensions(x)

    def node_positions(self, x: np.ndarray) -> np.ndarray:
        """Return anchor, cable elements and agent of every cable (n, t_n + 2, 3) m."""
        return self.model.node_positions(x)

    def vehicle_forces(self, x: np.ndarray) -> np.ndarray | None:
        """Return each multirotor's thrust force (n, 3) N; None for point masses."""
        return self.model.vehicle_forces(x)

    def hover_input(self) -> np.ndarray:
        """Return the input that holds every agent at hover (n, 3) N."""
        return self.model.hover_input()
