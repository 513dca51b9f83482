"""The sensing model: what each agent's own sensors report. One function of the world state,
used by the in-process runner and the sim node alike. Never imports rclpy.

An agent senses its own position and velocity, the positions and velocities of the other
agents within ``sensing_radius`` (3D distance), and the obstacle points within
``detection_radius`` of itself. A failed agent is still a body in the world: others see it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Sensed(NamedTuple):
    neighbours: list[np.ndarray]   # per agent: indices (0-based) of the agents it sees
    obstacles: list[np.ndarray]    # per agent: indices of the obstacle points it detects


def sense(r_a: np.ndarray, obstacles: np.ndarray, sensing_radius: float,
          detection_radius: float) -> Sensed:
    """Who sees whom. ``r_a`` (n, 3) agent positions, m; ``obstacles`` (m, 3) points, m."""
    n = r_a.shape[0]
    d = np.linalg.norm(r_a[:, None, :] - r_a[None, :, :], axis=2)
    seen = (d <= sensing_radius) & ~np.eye(n, dtype=bool)
    neighbours = [np.flatnonzero(row) for row in seen]
    if obstacles.size:
        do = np.linalg.norm(r_a[:, None, :] - obstacles[None, :, :], axis=2)
        det = do <= detection_radius
        obst = [np.flatnonzero(row) for row in det]
    else:
        obst = [np.zeros(0, dtype=int) for _ in range(n)]
    return Sensed(neighbours, obst)
