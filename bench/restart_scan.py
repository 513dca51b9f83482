"""How the outcome of an agent restart depends on when the new process rejoins (in-process).

    scripts/restart_scan [--times 40 41 42.4 ...] [--leak TAU ...] [--hold S ...]

Agent 3 loses control at 20 s and comes back at each time; prints how far the payload strays
from the same run without the loss (largest distance, while agent 3 is gone and for 20 s
after), the payload error at 140 s and 150 s and the tension
agent 3's cable carries at the end (28 N is an equal share), for each integral leak time tau
(s; 0 = the paper's PID, no leak) and each failsafe of the vehicle while its agent is gone
(``sim.lost_hold``: the last input held for S s, then zero; 0: zero at once).
"""

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from swarmlift import inprocess, scenario
from swarmlift_ros.scenarios import resolve


def one(args):
    restart_at, leak, hold = args
    raw = scenario.read_raw(resolve('nominal'))
    raw['control']['integral_leak_time'] = leak
    raw.setdefault('sim', {})['lost_hold'] = hold
    undisturbed = inprocess.run(scenario.build(raw)).traj['r_P']
    raw['failures'] = [{'agent': 3, 'at': 20.0, 'restart_at': restart_at}]
    sc = scenario.build(raw)
    res = inprocess.run(sc)
    err = np.linalg.norm(res.traj['r_P'] - sc.mission.goal, axis=1)
    t = res.traj['t']
    gone = (t >= 20.0) & (t <= restart_at + 20.0)
    strays = np.linalg.norm(res.traj['r_P'] - undisturbed, axis=1)
    return (leak, hold, restart_at, strays[gone].max(), err[np.searchsorted(t, 140.0)], err[-1],
            res.traj['tensions'][-1][2], res.summary)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--times', type=float, nargs='+',
                    default=[40.0, 41.0, 42.4, 43.0, 44.0, 44.9, 46.0, 48.0])
    ap.add_argument('--leak', type=float, nargs='+', default=[0.0],
                    help='integral leak times tau, s (0: none, the paper)')
    ap.add_argument('--hold', type=float, nargs='+', default=[0.0],
                    help="the lost vehicle's failsafe: s its last input is held (sim.lost_hold)")
    args = ap.parse_args()
    print('| leak tau (s) | failsafe hold (s) | rejoin at (s) | payload off the undisturbed '
          'run, largest (m) | error at 140 s (m) | error at 150 s (m) | azimuth / elevation '
          '(deg) | agent 3 tension (N) |')
    print('|---|---|---|---|---|---|---|---|')
    with ProcessPoolExecutor(2) as pool:
        for leak, hold, tr, peak, e140, e150, ten, s in pool.map(
                one, [(t, leak, hold) for leak in args.leak for hold in args.hold
                      for t in args.times]):
            print(f'| {leak:g} | {hold:g} | {tr:.1f} | {peak:.3f} | {e140:.3f} | {e150:.3f} | '
                  f'{s.final_azimuth_deg:.2f} / {s.final_elevation_deg:.2f} | {ten:.1f} |',
                  flush=True)


if __name__ == '__main__':
    main()
