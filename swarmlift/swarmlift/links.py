"""What reaches an agent, and its vehicle: state estimates, and radio links that delay and drop.

Estimates: the position and velocity an agent has of itself are the truth plus white noise and
a slowly drifting bias (a random walk), per agent; its neighbours get the same estimate of it,
as each vehicle of a swarm broadcasts its own (GNSS) estimate.

Links: the state an agent gets at tick j is the one composed at tick j - d_s (its estimates,
neighbours and obstacles as they were then), or none, with probability ``state_loss``; the
command it sends at tick j reaches its vehicle at tick j + d_c, or never, with probability
``command_loss``. An agent that gets no state does not run its law and sends nothing; a
vehicle that gets no command holds the last one it got (at the start: the hover command).

Both draw from seeded streams of their own, the same numbers in the same order every tick
whoever reads them, so that the sim node and the in-process runner, stepping the same World,
see the same noise, delays and drops. Never imports rclpy.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from swarmlift.physics_params import PhysicsError

if TYPE_CHECKING:   # sensing compiles with numba: what reads a scenario must not import it
    from swarmlift.sensing import Sensed


@dataclass(frozen=True)
class EstimateParams:
    """The noise of every agent's estimate of its own state (scenario section ``estimate``)."""

    position_noise: float = 0.0       # m, standard deviation per axis, white
    velocity_noise: float = 0.0       # m/s
    position_bias_walk: float = 0.0   # m / sqrt(s): the bias's random walk
    velocity_bias_walk: float = 0.0   # m/s / sqrt(s)
    # where an agent's neighbours are: 'broadcast', each one's own estimate of itself; or
    # 'measured', by a relative sensor of the agent's (its own estimate plus the true offset,
    # with white noise of relative_noise m per axis): free of the neighbours' biases
    neighbours: str = 'broadcast'
    relative_noise: float = 0.0
    seed: int = 0

    @property
    def measured(self) -> bool:
        """Return whether the agents measure their neighbours' positions themselves."""
        return self.neighbours == 'measured'

    @property
    def on(self) -> bool:
        """Return whether any noise, or the relative sensor, is configured."""
        return self.measured or any((self.position_noise, self.velocity_noise,
                                     self.position_bias_walk, self.velocity_bias_walk))


@dataclass(frozen=True)
class LinkParams:
    """Each agent's radio link, both ways (scenario section ``links``)."""

    state_latency: float = 0.0   # s, a multiple of the control period
    command_latency: float = 0.0
    state_loss: float = 0.0      # probability that one state is lost, in [0, 1)
    command_loss: float = 0.0
    seed: int = 0

    @property
    def on(self) -> bool:
        """Return whether the links delay or drop anything."""
        return any((self.state_latency, self.command_latency, self.state_loss,
                    self.command_loss))

    def delays(self, period: float) -> tuple[int, int]:
        """Return the state and command latencies in control ticks; refuse a fraction of one."""
        out = []
        for name, value in (('state_latency', self.state_latency),
                            ('command_latency', self.command_latency)):
            ticks = round(value / period)
            if abs(ticks * period - value) > 1e-9 * max(1.0, value):
                raise PhysicsError(f'links.{name} ({value} s) must be a multiple of the control '
                                   f'period ({period} s)')
            out.append(int(ticks))
        return out[0], out[1]


class Outgoing(NamedTuple):
    """What the agents are sent at one tick: composed at tick ``tick`` (its stamp)."""

    tick: int
    r: np.ndarray          # (n, 3) m, every agent's estimate of its position
    v: np.ndarray          # (n, 3) m/s
    seen: 'Sensed'
    # (n, n, 3) m: [k, j] where agent k measures agent j (estimate.neighbours: measured);
    # None: each neighbour where its own estimate has it, r[j]
    measured: np.ndarray | None = None


class Estimator:
    """Every agent's estimate of its own state, one draw per tick."""

    def __init__(self, params: EstimateParams, n: int, period: float) -> None:
        self.p = params
        self.rng = np.random.default_rng([params.seed, 1])
        self.rel_rng = np.random.default_rng([params.seed, 3])   # the relative sensor's
        self.root_period = math.sqrt(period)
        self.bias_r = np.zeros((n, 3))
        self.bias_v = np.zeros((n, 3))

    def estimate(self, r: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the estimates (n, 3) of positions r and velocities v at the next tick."""
        p, rng = self.p, self.rng
        draws = rng.standard_normal((4,) + r.shape)   # always four: the stream stays aligned
        self.bias_r += p.position_bias_walk * self.root_period * draws[2]
        self.bias_v += p.velocity_bias_walk * self.root_period * draws[3]
        return (r + self.bias_r + p.position_noise * draws[0],
                v + self.bias_v + p.velocity_noise * draws[1])

    def measure(self, r: np.ndarray, r_hat: np.ndarray) -> np.ndarray:
        """Return (n, n, 3): where each agent k measures each agent j, r_hat[k] + r[j] - r[k].

        The noise comes from a stream of its own, so that turning the sensor on changes no
        other draw.
        """
        noise = self.p.relative_noise * self.rel_rng.standard_normal((r.shape[0],) + r.shape)
        return r_hat[:, None, :] + (r[None, :, :] - r[:, None, :]) + noise


class Links:
    """Every agent's link: the states it gets, and the commands its vehicle gets."""

    def __init__(self, params: LinkParams, n: int, period: float, hover: np.ndarray) -> None:
        self.p = params
        self.n = n
        self.state_delay, self.command_delay = params.delays(period)
        self.rng = np.random.default_rng([params.seed, 2])
        self.history: collections.deque = collections.deque(maxlen=self.state_delay + 1)
        # the commands in flight: slot j % (delay + 1) holds those due at tick j, and who sent
        # them (the delay is the same for every command, so one is due per agent and tick)
        slots = self.command_delay + 1
        self.in_flight = np.zeros((slots, n, 3))
        self.arriving = np.zeros((slots, n), dtype=bool)
        self.held = np.array(hover, dtype=float)   # (n, 3) what each vehicle applies

    def deliver(self, out: Outgoing) -> tuple[Outgoing, np.ndarray]:
        """Return the message due now (composed ``state_delay`` ticks ago) and who gets it."""
        self.history.append(out)
        got = self.rng.random(self.n) >= self.p.state_loss
        return self.history[0], got

    def commands(self, tick: int, u: np.ndarray, sent: np.ndarray) -> np.ndarray:
        """Return the command each vehicle applies over ``tick``; ``sent``: who sent u[k].

        Called once a tick, ticks in order.
        """
        kept = self.rng.random(self.n) >= self.p.command_loss
        slots = len(self.arriving)
        later = (tick + self.command_delay) % slots
        self.arriving[later] = sent & kept
        self.in_flight[later] = u
        now = tick % slots
        self.held[self.arriving[now]] = self.in_flight[now][self.arriving[now]]
        self.arriving[now] = False
        return self.held
