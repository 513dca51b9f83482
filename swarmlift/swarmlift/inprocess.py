"""Run the in-process reference run: the physics core and n controllers in one loop.

The n controller objects are stepped in one Python loop, no ROS. A lock-step distributed run must
reproduce it to round-off.

``scripts/simulate`` (swarmlift_bringup.simulate) runs it from the command line.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmlift import laws, metrics
from swarmlift.failures import FailureKind, FailureSchedule
from swarmlift.scenario import Scenario
from swarmlift.scenario_checks import check_duration
from swarmlift.trajectory import TrajectoryLog, first_live
from swarmlift.world import World


@dataclass
class RunResult:
    """The trajectory, summary and wall time of one in-process run."""

    traj: dict
    summary: metrics.Summary
    wall_time: float


def make_law(sc: Scenario, k: int) -> laws.Law:
    """Return a fresh law of the scenario for agent k (0-based), as its process makes it.

    It is given the scenario's goals at once: a law applies each at its own tick, as an agent
    applies the goals /mission/goals brings it.
    """
    law = laws.make(sc.law, laws.setup_of(sc, k))
    for g in sc.goals:
        law.goal(g)
    return law


def make_controllers(sc: Scenario) -> list[laws.Law]:
    """Return one fresh law per agent of the scenario."""
    return [make_law(sc, k) for k in range(sc.physics.n)]


def observations(out, sc: Scenario, stamp: float, now: float) -> Callable[[int], laws.Observation]:
    """Return agent k's observation of this tick, as the agent node decodes it from its state.

    The agents' estimates and the obstacle points are made plain floats once a tick.
    """
    seen = out.seen
    r = [tuple(p) for p in out.r.tolist()]
    v = [tuple(p) for p in out.v.tolist()]
    points = [tuple(p) for p in sc.obstacles.tolist()]
    measured = None if out.measured is None else out.measured.tolist()

    def of(k: int) -> laws.Observation:
        nb = seen.neighbours[k]
        at = [r[j] for j in nb] if measured is None else [tuple(measured[k][j]) for j in nb]
        return laws.Observation(stamp, r[k], v[k],
                                [(int(j) + 1, p, v[j]) for j, p in zip(nb, at, strict=True)],
                                [points[i] for i in seen.obstacles[k]], now)
    return of


def run(sc: Scenario, duration: float | None = None, progress=None) -> RunResult:
    """Run the scenario; ``progress(t, world)`` is called once per sim second, and at the end."""
    problem = check_duration(duration)
    if problem:
        raise ValueError(problem)
    world = World(sc)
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
                world.lose(k)
            else:
                world.recover(k)
                ctrls[k] = make_law(sc, k)
        out, got = world.outgoing()
        observe = observations(out, sc, out.tick * sc.control_period,
                               world.tick * sc.control_period)
        for k in range(n):
            if world.lost[k]:
                u[k] = 0.0
                continue
            if got is not None and not got[k]:   # no state: no law, the last command held
                continue
            force, failed = laws.command(ctrls[k], observe(k))
            if failed is not None:   # as the distributed run: no answer, so the agent is lost
                world.lose(k)
                u[k] = 0.0
                continue
            u[k] = force
        if world.tick % every == 0:  # the world and the agents' p of the same tick
            log.add(world, first_live(world.lost, [c.centre for c in ctrls], nowhere))
        if world.tick == ticks:
            break
        world.step(u, None if got is None else got & ~world.lost)
        if progress is not None and (world.tick % per_second == 0 or world.tick == ticks):
            progress(world.t, world)
    wall = time.perf_counter() - wall0
    traj = log.arrays()
    sim_time = ticks * sc.control_period
    rtf = sim_time / wall if wall > 0 else math.nan
    return RunResult(traj, metrics.summarize_run(sc, traj, 0, rtf), wall)
