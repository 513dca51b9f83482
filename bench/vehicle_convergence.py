"""The multirotor against the point mass: the payload's largest difference as the loops get fast.

    scripts/bench_vehicle [--scenario case1_obstacle] [--duration 150]

Flies the scenario in-process with the paper's point masses, then with multirotor vehicles
whose attitude time constant tau shrinks (motors tau / 4, rate bound and thrust out of the
way), then with the default vehicle and the shipped 'realistic' settings' vehicle alone, and
prints the largest distance between the payload's paths, over the whole run and over its
first ``--early`` s, with each run's final error and obstacle clearance. A point-mass run at half
the physics step shows how much the scenario itself amplifies a small difference.
"""

import argparse
import time

import numpy as np
from _mission import machine

from swarmlift import inprocess
from swarmlift.scenario import with_changes
from swarmlift_ros.scenarios import read_scenario_raw

FAST = {'vehicle.max_body_rate': 100.0, 'vehicle.thrust_to_weight': 10.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='case1_obstacle')
    ap.add_argument('--duration', type=float, default=150.0, help='sim s of every run')
    ap.add_argument('--taus', type=float, nargs='+', default=[0.15, 0.05, 0.02, 0.005, 0.002])
    ap.add_argument('--early', type=float, default=30.0, help='sim s of the early window')
    args = ap.parse_args()
    raw = read_scenario_raw(args.scenario)
    print(f'machine: {machine()}; {args.scenario}, {args.duration:g} s in-process')
    ref = inprocess.run(with_changes(raw, {}), duration=args.duration)
    rows = [(f'multirotor, tau {tau * 1e3:g} ms, motors {tau / 4 * 1e3:g} ms, no limits',
             {'vehicle.model': 'multirotor', 'vehicle.attitude_time_constant': tau,
              'vehicle.motor_time_constant': max(tau / 4, 2.5e-4), **FAST})
            for tau in args.taus]
    rows.append(('multirotor, defaults (tau 150 ms, motors 30 ms, 220 deg/s, T/W 2)',
                 {'vehicle.model': 'multirotor'}))
    rows.append(('point mass, physics step halved', {'sim.physics_dt': 1.25e-4}))
    print(f'| vehicle | largest payload difference (m) | the same, first {args.early:g} s (m) '
          '| final error (m) | min obstacle distance, payload (m) | wall (s) |')
    print('|---|---|---|---|---|---|')
    s = ref.summary
    print(f'| point mass (the paper) | 0 | 0 | {s.final_position_error:.3f} | '
          f'{s.min_obstacle_to_payload:.2f} | {ref.wall_time:.1f} |')
    early = ref.traj['t'] <= args.early
    for name, changes in rows:
        t0 = time.perf_counter()
        run = inprocess.run(with_changes(raw, changes), duration=args.duration)
        diff = np.linalg.norm(run.traj['r_P'] - ref.traj['r_P'], axis=1)
        s = run.summary
        print(f'| {name} | {diff.max():.2e} | {diff[early].max():.2e} | '
              f'{s.final_position_error:.3f} | {s.min_obstacle_to_payload:.2f} | '
              f'{time.perf_counter() - t0:.1f} |', flush=True)


if __name__ == '__main__':
    main()
