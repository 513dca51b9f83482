"""A mission's result as one object, made by the in-process runner or read from a file."""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from swarmlift import inprocess, metrics, trajectory
from swarmlift.scenario import Scenario, with_changes
from swarmlift_ros.scenarios import read_scenario_raw, resolve

# Bags (swarmlift_bags) and figures (matplotlib) are imported where they are used: load and
# simulate need the core alone, with no ROS and no workspace sourced.


def load(scenario: str | pathlib.Path, changes: dict | None = None) -> Scenario:
    """Return a scenario by shipped name or file, with dotted keys changed and validated.

    ``changes`` maps keys such as ``mission.azimuth_deg`` or ``physics.n`` to their values;
    a value the scenario refuses raises swarmlift.scenario.ScenarioError naming it.
    """
    path = resolve(scenario)
    return with_changes(read_scenario_raw(path), changes or {}, str(path))


@dataclass(frozen=True)
class MissionInfo:
    """What a run was asked to do, as its figures draw it."""

    goal: np.ndarray          # (3,) m, the payload's goal
    azimuth: float            # rad, commanded
    elevation: float          # rad, commanded
    obstacles: np.ndarray     # (m, 3) m, the obstacle points
    title: str                # the scenario's name

    @classmethod
    def of(cls, info: dict) -> 'MissionInfo':
        """Return the mission info of a swarmlift.trajectory mapping (mission_info, load)."""
        return cls(np.asarray(info['goal'], dtype=float), float(info['azimuth']),
                   float(info['elevation']), np.asarray(info['obstacles'], dtype=float),
                   str(info['title']))


@dataclass
class Run:
    """One mission: its scenario, its summary, and its trajectory as arrays.

    The arrays are sampled at the scenario's output rate (10 Hz): ``t`` (N,) s,
    ``payload_position`` (N, 3) m, ``payload_rotation`` (N, 3, 3) body to world,
    ``agent_positions`` (N, n, 3) m, ``tensions`` (N, n) N at the anchors, ``lost`` (N, n).
    ``trajectory`` holds every array of swarmlift.trajectory by its short name.
    """

    scenario: Scenario
    summary: metrics.Summary
    trajectory: dict
    mission: MissionInfo

    @property
    def t(self) -> np.ndarray:
        """Return the sample times, s."""
        return self.trajectory['t']

    @property
    def payload_position(self) -> np.ndarray:
        """Return the payload's centre of mass at each sample, m."""
        return self.trajectory['r_P']

    @property
    def payload_rotation(self) -> np.ndarray:
        """Return the payload's rotation (body to world) at each sample."""
        return self.trajectory['R']

    @property
    def agent_positions(self) -> np.ndarray:
        """Return every agent's position at each sample, m."""
        return self.trajectory['r_a']

    @property
    def tensions(self) -> np.ndarray:
        """Return every cable's tension at its anchor at each sample, N."""
        return self.trajectory['tensions']

    @property
    def lost(self) -> np.ndarray:
        """Return which agents were lost at each sample."""
        return self.trajectory['lost']

    def plot(self, out_dir: str | pathlib.Path) -> list[pathlib.Path]:
        """Write the paper's figures of this run as PNG files into ``out_dir``."""
        from swarmlift_plots.plots import write_figures
        m = self.mission
        return write_figures(self.trajectory, out_dir, m.goal, m.azimuth, m.elevation,
                             m.obstacles, m.title)

    def save(self, path: str | pathlib.Path) -> pathlib.Path:
        """Write the trajectory as the ``.npz`` that ``scripts/plot`` and ``read`` take."""
        trajectory.save(path, self.trajectory, self.scenario)
        return pathlib.Path(path)


def simulate(scenario: Scenario | str | pathlib.Path, duration: float | None = None) -> Run:
    """Fly a scenario (an object, a shipped name or a file) in-process, without ROS."""
    sc = scenario if isinstance(scenario, Scenario) else load(scenario)
    res = inprocess.run(sc, duration)
    return Run(sc, res.summary, res.traj, MissionInfo.of(trajectory.mission_info(sc)))


def read(path: str | pathlib.Path, scenario: Scenario | str | None = None) -> Run:
    """Read a recorded mission (a bag or its run folder) or a saved ``.npz`` as a Run.

    A bag carries its scenario, so ``scenario`` is refused for one (ValueError); a ``.npz``
    names it only, so its summary needs ``scenario`` when that name is not a shipped
    scenario's.
    """
    src = pathlib.Path(path)
    if src.suffix == '.npz':
        traj, info = trajectory.load(src)
        sc = scenario if isinstance(scenario, Scenario) else load(scenario or info['title'])
        return Run(sc, metrics.summarize_run(sc, traj), traj, MissionInfo.of(info))
    if scenario is not None:
        raise ValueError(f'{src}: a bag carries its own scenario; read it without one (the '
                         'scenario argument is for a .npz, which only names it)')
    from swarmlift_bags.bag import bag_path, reading
    from swarmlift_bags.summary import load_bag
    bag = bag_path(src)
    with reading(bag):
        traj, info = load_bag(bag)
    sc = info['scenario']
    summary = metrics.summarize_run(sc, traj, commands_rejected=info['rejected'],
                                    real_time_factor=info['rtf'])
    return Run(sc, summary, traj, MissionInfo.of(trajectory.mission_info(sc)))


def goto(goal, azimuth: float = 0.0, elevation: float = 90.0, waypoints=(),
         set_down: bool = False, run_dir: str | pathlib.Path | None = None,
         wait: bool = True) -> dict:
    """Give a running mission a goal through its Transport action (what scripts/goto does).

    ``goal`` (x, y, z) m; ``azimuth`` and ``elevation`` deg; ``waypoints`` rows of (x, y, z)
    or (x, y, z, azimuth, elevation); ``run_dir`` the mission's (default: the newest run).
    Returns the result: reached, set_down, reason and distance (m), as the ground station
    gives it; with ``wait`` False, once the goal is accepted ({'accepted': True}). The call
    joins the run's network in a process of its own, so that this one needs no ROS.
    """
    import json
    import subprocess
    import sys
    args = [sys.executable, '-m', 'swarmlift_bringup.goto', *map(str, goal), '--azimuth',
            str(azimuth), '--elevation', str(elevation)]
    for w in waypoints:
        args += ['--via', ','.join(map(str, w))]
    if set_down:
        args.append('--set-down')
    if run_dir is not None:
        args += ['--run', str(run_dir)]
    args.append('--json' if wait else '--no-wait')
    res = subprocess.run(args, capture_output=True, text=True)
    if not wait:
        return {'accepted': res.returncode == 0, 'reason': res.stderr.strip()}
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith('{')]
    if not lines:
        return {'reached': False, 'set_down': False, 'reason': res.stderr.strip(),
                'distance': None}
    return json.loads(lines[-1])
