"""The sensor model (swarmlift.sensing): who an agent sees, against a plain numpy rule."""

import numpy as np

from swarmlift.sensing import sense


def test_sensing_model():
    r = np.array([[0, 0, 0], [5, 0, 0], [0, 6.5, 0], [20, 0, 0]], dtype=float)
    obs = np.array([[6, 0, 3], [100, 0, 0]], dtype=float)
    seen = sense(r, obs, 6.0, 7.0)
    assert [list(x) for x in seen.neighbours] == [[1], [0], [], []]
    assert [list(x) for x in seen.obstacles] == [[0], [0], [], []]


def test_sensing_matches_a_plain_numpy_rule():
    """The compiled sensing equals the rule written out in numpy (3D distance <= radius,
    never oneself), for random swarms with and without obstacles."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        n, m = int(rng.integers(3, 35)), int(rng.integers(0, 4))
        r = rng.uniform(-10, 10, (n, 3))
        obs = rng.uniform(-10, 10, (m, 3))
        d = np.linalg.norm(r[:, None, :] - r[None, :, :], axis=2)
        want_nb = [np.flatnonzero(row) for row in (d <= 6.0) & ~np.eye(n, dtype=bool)]
        do = np.linalg.norm(r[:, None, :] - obs[None, :, :], axis=2).reshape(n, m)
        want_ob = [np.flatnonzero(row) for row in do <= 7.0]
        seen = sense(r, obs, 6.0, 7.0)
        assert seen.neighbours == [x.tolist() for x in want_nb]
        assert seen.obstacles == [x.tolist() for x in want_ob]
