"""Trajectories: the log both runners keep of a mission, and its ``.npz`` file. Pure (no rclpy).

A trajectory is a mapping of arrays sampled at times ``t`` (N,): ``r_P`` (N, 3) m, ``R``
(N, 3, 3) body to world, ``w`` (N, 3) rad/s body, ``r_a`` (N, n, 3) m, ``nodes``
(N, n, t_n + 2, 3) m (anchor, cable elements, agent), ``p`` (N, 3) m (the swarm centre p(t)
of the first live agent, Eq. 65; NaN where none is known), ``tensions`` (N, n) N at the
anchors, ``lost`` (N, n) bool. swarmlift.metrics summarizes one.
"""

from __future__ import annotations

import pathlib
import zipfile

import numpy as np

from swarmlift.files import InputError, atomic_path, check_input

KEYS = ('t', 'r_P', 'R', 'w', 'r_a', 'nodes', 'p', 'tensions', 'lost')


def first_live(lost: np.ndarray, values, default):
    """Return values[k] of the first agent k that is not lost, else ``default``.

    The first live agent is the one whose p(t) a trajectory holds. ``values`` may be a sequence or
    a mapping of agent index to value (agents missing from it count as unknown).
    """
    for k in np.flatnonzero(~np.asarray(lost)):
        if not isinstance(values, dict) or int(k) in values:
            return values[int(k)]
    return default


class TrajectoryLog:
    """Keep the samples of a run in the trajectory layout.

    Taken by the in-process runner and the sim node alike.

    ``add`` keeps copies of the raw state (the sim calls it between the last answer of a tick
    and the next states, on its critical path); ``arrays`` derives the named parts.
    """

    def __init__(self) -> None:
        self._model = None
        self._t: list[float] = []
        self._x: list[np.ndarray] = []
        self._p: list[np.ndarray] = []
        self._tensions: list[np.ndarray] = []
        self._lost: list[np.ndarray] = []

    def add(self, world, p) -> None:
        """Keep the world's state at its tick and p of that tick."""
        self._model = world.engine
        self._t.append(world.t)
        self._x.append(world.x.copy())
        self._p.append(np.array(p, dtype=float))
        self._tensions.append(world.tensions[:, 0].copy())
        self._lost.append(world.lost.copy())

    def arrays(self) -> dict:
        """Return the samples as named arrays."""
        rows: dict[str, list] = {k: [] for k in KEYS}
        for x in self._x:
            st = self._model.layout.view(x)
            for k in ('r_P', 'R', 'w', 'r_a'):
                rows[k].append(getattr(st, k))
            rows['nodes'].append(self._model.node_positions(x))
        rows.update(t=self._t, p=self._p, tensions=self._tensions, lost=self._lost)
        out = {k: np.asarray(v) for k, v in rows.items()}
        if self._model is not None and self._model.multirotor:   # (N, n) N, each vehicle's
            out['thrust'] = np.asarray([self._model.layout.view(x).thrust for x in self._x])
        return out


def mission_info(sc) -> dict:
    """Return what a figure of a run of scenario ``sc`` names: goal, angles, obstacles, title.

    The same keys as ``load`` reads back from a file ``save`` wrote.
    """
    return {'goal': sc.mission.goal, 'azimuth': sc.mission.azimuth,
            'elevation': sc.mission.elevation, 'obstacles': sc.obstacles, 'title': sc.name}


def save(path: str | pathlib.Path, traj: dict, sc) -> None:
    """Write a trajectory and its mission as ``.npz``.

    The mission is the goal, commanded angles, obstacles and scenario name; ``sc`` is the
    swarmlift.scenario.Scenario it ran.
    """
    with atomic_path(path) as tmp, open(tmp, 'wb') as f:   # a file object: no '.npz' added
        np.savez_compressed(f, **traj, goal=sc.mission.goal, azimuth=sc.mission.azimuth,
                            elevation=sc.mission.elevation, obstacles=sc.obstacles,
                            scenario=sc.name)


def load(path: str | pathlib.Path) -> tuple[dict, dict]:
    """Return the trajectory and the mission info of a file that ``save`` wrote.

    The mission info holds goal, azimuth, elevation, obstacles and title. A file that is no
    such trajectory raises InputError naming what is wrong.
    """
    what = 'trajectory (.npz)'
    st = check_input(path, what, limit=1 << 40)
    if st.st_size == 0:
        raise InputError(path, f'an empty file, not a {what}')
    with open(path, 'rb') as f:
        if f.read(4) != b'PK\x03\x04':
            raise InputError(path, f'not a {what}: it is no zip archive (a file '
                             'scripts/simulate --out or the sim wrote)')
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in (*KEYS[:-1], 'goal', 'azimuth', 'elevation', 'obstacles',
                                   'scenario') if k not in data.files]
            if missing:
                raise InputError(path, f'a .npz without {", ".join(missing)}: not a '
                                 f'{what} of swarmlift')
            traj = {k: data[k] for k in data.files if k in KEYS or k == 'thrust'}
            info = {'goal': data['goal'], 'azimuth': float(data['azimuth']),
                    'elevation': float(data['elevation']), 'obstacles': data['obstacles'],
                    'title': str(data['scenario'])}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(path, f'a damaged or truncated {what} ({exc})') from None
    return traj, info
