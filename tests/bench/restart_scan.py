"""How the outcome of an agent restart depends on when the new process rejoins (in-process).

    scripts/restart_scan [--times 40 41 42.4 43 44 44.9 46 48] [--leak TAU ...]

Agent 3 loses control at 20 s and comes back at each time; prints the payload error at 140 s
and 150 s and the tension agent 3's cable carries at the end (28 N is an equal share), for
each integral leak time tau (s; 0 = the paper's PID, no leak).
"""

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from swarmlift import scenario
from swarmlift_bringup import inprocess
from swarmlift_ros.scenarios import resolve


def one(args):
    restart_at, leak = args
    raw = scenario.read_raw(resolve('nominal'))
    raw['control']['integral_leak_time'] = leak
    raw['failures'] = [{'agent': 3, 'at': 20.0, 'restart_at': restart_at}]
    sc = scenario.build(raw)
    res = inprocess.run(sc)
    err = np.linalg.norm(res.traj['r_P'] - sc.mission.goal, axis=1)
    t = res.traj['t']
    return (leak, restart_at, err[np.searchsorted(t, 140.0)], err[-1],
            res.traj['tensions'][-1][2], res.summary)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--times', type=float, nargs='+',
                    default=[40.0, 41.0, 42.4, 43.0, 44.0, 44.9, 46.0, 48.0])
    ap.add_argument('--leak', type=float, nargs='+', default=[0.0],
                    help='integral leak times tau, s (0: none, the paper)')
    args = ap.parse_args()
    print('| leak tau (s) | rejoin at (s) | error at 140 s (m) | error at 150 s (m) | '
          'azimuth / elevation (deg) | agent 3 tension (N) |')
    print('|---|---|---|---|---|---|')
    with ProcessPoolExecutor(2) as pool:
        for leak, tr, e140, e150, ten, s in pool.map(
                one, [(t, leak) for leak in args.leak for t in args.times]):
            print(f'| {leak:g} | {tr:.1f} | {e140:.3f} | {e150:.3f} | {s.final_azimuth_deg:.2f} / '
                  f'{s.final_elevation_deg:.2f} | {ten:.1f} |', flush=True)


if __name__ == '__main__':
    main()
