"""Four-sigma checks of what was measured against what was configured, shared by the tests.

Four sigma: a check that fails once in some 16 000 runs by chance, not once a week of CI.
"""

import math

import numpy as np

Z = 4.0


def binomial_bounds(p: float, trials: int, z: float = Z) -> tuple[float, float]:
    """Return the z-sigma interval of the count of events of probability p in ``trials``."""
    mean, sd = p * trials, math.sqrt(trials * p * (1 - p))
    return mean - z * sd, mean + z * sd


def assert_white_noise(samples: np.ndarray, sigma: float, z: float = Z) -> None:
    """Assert that samples have mean 0 and standard deviation sigma, each within z sigma.

    The sample deviation's own spread is sigma / sqrt(2 N) for N normal samples.
    """
    count = samples.size
    assert abs(samples.mean()) < z * sigma / math.sqrt(count), (samples.mean(), sigma, count)
    assert abs(samples.std() / sigma - 1) < z / math.sqrt(2 * count), (samples.std(), sigma)
