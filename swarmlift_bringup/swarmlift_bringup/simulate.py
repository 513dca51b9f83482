"""Run the in-process reference run of a scenario from the command line (no ROS).

scripts/simulate SCENARIO [--out run.npz] [--duration S] [--quiet]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from swarmlift import metrics, trajectory
from swarmlift.engines import ENGINES
from swarmlift.exitcodes import ExitCode
from swarmlift.files import folder_problem, make_folder, write_failed
from swarmlift.inprocess import run
from swarmlift.scenario import ScenarioError, with_flags
from swarmlift.scenario_checks import check_duration
from swarmlift_ros.scenarios import load_scenario

PROGRESS_EVERY = 5.0   # wall s between two progress lines


def main(argv: list[str] | None = None) -> int:
    """Run the in-process reference run of a scenario (``scripts/simulate``)."""
    ap = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[0])
    ap.add_argument('scenario', nargs='?', default='case1_obstacle',
                    help='scenario file or shipped name (default: case1_obstacle)')
    ap.add_argument('--out', help='write the trajectories (10 Hz) to this .npz file')
    ap.add_argument('--duration', type=float, help='override the mission duration, s')
    ap.add_argument('--law', help="every agent's law (swarmlift.laws: a name, module:Class or "
                    "file.py:Class; default: the scenario's)")
    ap.add_argument('--engine', choices=ENGINES, help="the physics engine (swarmlift.engines; "
                    "default: the scenario's physics.engine, lumped unless it says)")
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='change one scenario key (dotted, the value as YAML), e.g. '
                    "--set 'failures=[{agent: 3, at: 12}]'; may be given again")
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    args = ap.parse_args(argv)
    try:
        sc = with_flags(load_scenario(args.scenario), args.law, args.engine, args.set)
    except ScenarioError as exc:
        print(f'simulate: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    problem = check_duration(args.duration, '--duration')
    if not problem and args.out:   # before the run, not after it
        problem = folder_problem(pathlib.Path(args.out).absolute().parent)
        problem = problem and f'--out {args.out}: {problem}'
    if problem:
        print(f'simulate: error: {problem}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    dur = sc.duration if args.duration is None else args.duration
    wall0 = time.perf_counter()
    said = [wall0 - PROGRESS_EVERY]   # wall time of the last line: the first comes at once

    def progress(t, world):
        # by wall time, as run_mission's: a large swarm takes long per sim second
        now = time.perf_counter()
        if args.quiet or (now - said[0] < PROGRESS_EVERY and t < dur - 1e-6):
            return
        said[0] = now
        lost = world.lost
        err = np.linalg.norm(world.view.r_P - sc.mission.target)
        rtf = t / max(time.perf_counter() - wall0, 1e-9)
        print(f'[{sc.name}] t = {t:6.1f} / {dur:.0f} s  rtf {rtf:6.1f}  payload error '
              f'{err:6.2f} m  agents live {int((~lost).sum())}/{len(lost)}', flush=True)

    res = run(sc, dur, progress)
    print(f'--- run summary: {sc.name} (in-process) ---')
    for line in res.summary.lines():
        print(line)
    if sc.mission.delivery:
        for line in metrics.delivery(sc, res.traj).lines():
            print(line)
    if args.out:
        try:
            trajectory.save(make_folder(args.out), res.traj, sc)
        except OSError as exc:
            return write_failed('simulate', args.out, exc, ': no file written')
        print(f'trajectories written to {args.out}')
    return ExitCode.OK


if __name__ == '__main__':
    sys.exit(main())
