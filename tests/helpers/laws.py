"""Laws of a user's own, for the plug-in tests: one that flies, two that fail at t = 1 s."""

import math

from swarmlift.laws import Law


class HoldStart(Law):
    """Hold the position it first observes, a PD on its own estimate, with u_g against gravity.

    Everything it uses is its own: the observation and its setup (u_g, its gains).
    """

    def __init__(self, setup) -> None:
        super().__init__(setup)
        self.kp = float(setup.params.get('kp', 4.0))
        self.kd = float(setup.params.get('kd', 6.0))
        self.target = None

    def update(self, obs):
        """Return the PD force toward the first observed position, and u_g up."""
        if self.target is None:
            self.target = obs.position
        u = [self.kp * (t - r) - self.kd * v
             for t, r, v in zip(self.target, obs.position, obs.velocity, strict=True)]
        u[2] += self.setup.control.u_g
        return tuple(u)


class Clock(HoldStart):
    """Fly as HoldStart; remember how old each state was when it came (now - t)."""

    ages: list = []

    def update(self, obs):
        """Note the state's age, then fly."""
        Clock.ages.append(round(obs.now - obs.t, 9))
        return super().update(obs)


class RaisesAfterOne(HoldStart):
    """Fly as HoldStart, then raise from t = 1 s on."""

    def update(self, obs):
        """Raise from 1 s on."""
        if obs.t >= 1.0:
            raise RuntimeError('this law gives up at 1 s')
        return super().update(obs)


class NaNAfterOne(HoldStart):
    """Fly as HoldStart, then return a force that is not finite from t = 1 s on."""

    def update(self, obs):
        """Return NaN from 1 s on."""
        return (math.nan, 0.0, 0.0) if obs.t >= 1.0 else super().update(obs)
