"""The payload's attitude in the paper's terms, and rotations as quaternions. Pure (no rclpy).

The commanded orientation is the normal n' of the anchor plane (Eq. 42): azimuth psi and
elevation theta of the body z axis.
"""

from __future__ import annotations

import math

import numpy as np


def normal_of(azimuth: float, elevation: float) -> np.ndarray:
    """N' of Eq. 42: the unit vector at ``azimuth`` and ``elevation`` (rad)."""
    c = math.cos(elevation)
    return np.array([c * math.cos(azimuth), c * math.sin(azimuth), math.sin(elevation)])


def angles(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the azimuth and elevation (rad) of the body z axis of R.

    R is (..., 3, 3), body to world; floats for a single R.
    """
    bz = R[..., :, 2]
    az = np.arctan2(bz[..., 1], bz[..., 0])
    el = np.arctan2(bz[..., 2], np.hypot(bz[..., 0], bz[..., 1]))
    if np.ndim(az) == 0:
        return float(az), float(el)
    return az, el


def rotation_to_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s,
                0.25 * s)
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = [0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    return q[0], q[1], q[2], (R[k, j] - R[j, k]) / s


def quaternion_to_rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Return the rotation matrix of the unit quaternion (x, y, z, w)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
