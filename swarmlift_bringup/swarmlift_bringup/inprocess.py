"""The in-process reference run: the physics core and n controller objects stepped in one
Python loop, no ROS. A lock-step distributed run must reproduce it to round-off.

    python -m swarmlift_bringup.inprocess SCENARIO [--out run.npz] [--duration S] [--quiet]
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time
from dataclasses import dataclass

import numpy as np

from swarmlift import metrics, trajectory
from swarmlift.controller import AgentController
from swarmlift.files import folder_problem, make_folder
from swarmlift.scenario import (
    FailureKind,
    FailureSchedule,
    Scenario,
    ScenarioError,
    check_duration,
)
from swarmlift.trajectory import TrajectoryLog, first_live
from swarmlift.world import World
from swarmlift_ros.scenarios import load


@dataclass
class RunResult:
    traj: dict
    summary: metrics.Summary
    wall_time: float


def make_controllers(sc: Scenario) -> list[AgentController]:
    return [AgentController(sc.control, sc.mission, sc.control_period)
            for _ in range(sc.physics.n)]


def run(sc: Scenario, duration: float | None = None, progress=None) -> RunResult:
    """Run the scenario; ``progress(t, world)`` is called once per sim second."""
    problem = check_duration(duration)
    if problem:
        raise ValueError(problem)
    world = World(sc)
    st = world.view
    ctrls = make_controllers(sc)
    n = sc.physics.n
    ticks = sc.ticks if duration is None else sc.ticks_in(duration)
    every = sc.every(sc.output_rate)
    per_second = sc.every(1.0)
    log = TrajectoryLog()
    failures = FailureSchedule(sc.failures)
    u = np.zeros((n, 3))
    nowhere = np.full(3, np.nan)
    wall0 = time.perf_counter()
    while True:  # ticks 0..ticks: the last one only to record the agents' p there
        t = world.t
        for ev in failures.due(t):  # scheduled loss of control (and restarts)
            k = ev.agent - 1
            if ev.kind is FailureKind.LOSE:
                world.lost[k] = True
            else:
                world.lost[k] = False
                ctrls[k] = AgentController(sc.control, sc.mission, sc.control_period)
        seen = world.sense()
        for k in range(n):
            if world.lost[k]:
                u[k] = 0.0
                continue
            u[k] = ctrls[k].update(t, st.r_a[k], st.v_a[k], st.r_a[seen.neighbours[k]],
                                   sc.obstacles[seen.obstacles[k]])
        if world.tick % every == 0:  # the world and the agents' p of the same tick
            log.add(world, first_live(world.lost, [c.centre for c in ctrls], nowhere))
        if world.tick == ticks:
            break
        world.step(u)
        if progress is not None and world.tick % per_second == 0:
            progress(world.t, world)
    wall = time.perf_counter() - wall0
    traj = log.arrays()
    sim_time = ticks * sc.control_period
    rtf = sim_time / wall if wall > 0 else math.nan
    return RunResult(traj, metrics.summarize_run(sc, traj, 0, rtf), wall)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[0])
    ap.add_argument('scenario', nargs='?', default='case1_obstacle',
                    help='scenario file or shipped name (default: case1_obstacle)')
    ap.add_argument('--out', help='write the trajectories (10 Hz) to this .npz file')
    ap.add_argument('--duration', type=float, help='override the mission duration, s')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    args = ap.parse_args(argv)
    try:
        sc = load(args.scenario)
    except ScenarioError as exc:
        print(f'simulate: error: {exc}', file=sys.stderr)
        return 2
    problem = check_duration(args.duration, '--duration')
    if not problem and args.out:   # before the run, not after it
        problem = folder_problem(pathlib.Path(args.out).absolute().parent)
        problem = problem and f'--out {args.out}: {problem}'
    if problem:
        print(f'simulate: error: {problem}', file=sys.stderr)
        return 2
    dur = sc.duration if args.duration is None else args.duration
    wall0 = time.perf_counter()

    def progress(t, world):
        if args.quiet or (round(t) % 10 and t < dur - 1e-6):
            return
        lost = world.lost
        err = np.linalg.norm(world.view.r_P - sc.mission.goal)
        rtf = t / max(time.perf_counter() - wall0, 1e-9)
        print(f'[{sc.name}] t = {t:6.1f} / {dur:.0f} s  rtf {rtf:6.1f}  payload error '
              f'{err:6.2f} m  agents live {int((~lost).sum())}/{len(lost)}', flush=True)

    res = run(sc, dur, progress)
    print(f'--- run summary: {sc.name} (in-process) ---')
    for line in res.summary.lines():
        print(line)
    if args.out:
        trajectory.save(make_folder(args.out), res.traj, sc)
        print(f'trajectories written to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
