"""Model what each agent's own sensors report.

One function of the world state, used by the in-process runner and the sim node alike.
Never imports rclpy.

An agent senses its own position and velocity, the positions and velocities of the other
agents within ``sensing_radius`` (3D distance), and the obstacle points within
``detection_radius`` of itself. A failed agent is still a body in the world: others see it.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np


class Sensed(NamedTuple):
    """Who each agent sees: its neighbours and the obstacle points it detects."""

    neighbours: list[list[int]]    # per agent: indices (0-based) of the agents it sees
    obstacles: list[list[int]]     # per agent: indices of the obstacle points it detects


@numba.njit(cache=True)
def _within(r_a, points, radius, skip_self, idx, count):  # pragma: no cover - compiled
    """idx[k, :count[k]]: the points within ``radius`` of agent k, in index order."""
    for k in range(r_a.shape[0]):
        c = 0
        for j in range(points.shape[0]):
            if skip_self and j == k:
                continue
            dx = r_a[k, 0] - points[j, 0]
            dy = r_a[k, 1] - points[j, 1]
            dz = r_a[k, 2] - points[j, 2]
            if np.sqrt(dx * dx + dy * dy + dz * dz) <= radius:
                idx[k, c] = j
                c += 1
        count[k] = c


def _rows(r_a: np.ndarray, points: np.ndarray, radius: float, skip_self: bool) -> list:
    n = r_a.shape[0]
    idx = np.empty((n, points.shape[0]), dtype=np.int64)
    count = np.empty(n, dtype=np.int64)
    _within(r_a, points, float(radius), skip_self, idx, count)
    return [row[:c] for row, c in zip(idx.tolist(), count.tolist(), strict=True)]


def sense(r_a: np.ndarray, obstacles: np.ndarray, sensing_radius: float,
          detection_radius: float) -> Sensed:
    """Who sees whom. ``r_a`` (n, 3) agent positions, m; ``obstacles`` (m, 3) points, m.

    Compiled (the sim runs it every control tick on its critical path); the rule is the
    3D distance ``<=`` the radius, checked against a plain numpy version in the tests.
    """
    r_a = np.ascontiguousarray(r_a, dtype=np.float64)
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
    return Sensed(_rows(r_a, r_a, sensing_radius, True),
                  _rows(r_a, obstacles, detection_radius, False))
