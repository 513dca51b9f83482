"""The two physics engines flown side by side: the cross-check table of docs/engines.md.

    scripts/engine_crosscheck [--cases nominal case1_obstacle ...] [--duration S] [--skip-trends]

Flies every case in-process with the same law and the same draws on the lumped engine (the
reference), on MuJoCo with its tendons and on MuJoCo with its chain of the lumped cable (and on
the lumped engine at half its step: how much the case itself amplifies a tiny difference), and
prints per case and engine: final error, azimuth and elevation, the payload's largest rate,
the largest distance between its path and the reference's (and when), the largest anchor
tension, and the rms of the tension's difference after the first second. Then the trends
that say where a difference comes from: the tendon's gap as the lumped cable gets stiffer
(elastic against inextensible), as MuJoCo's step gets shorter, and the rigid quadrotor's gap
to the lumped multirotor as the motors get faster (four lagged rotors against one lagged
collective thrust with instant torques; a rotor that saturates, where the lumped vehicle bounds
thrust and torques apart, at T/W 2), and the chain against the lumped cable in case 3 with
and without the cable's dampers (MuJoCo damps a slack segment too).
"""

import argparse
import time

import numpy as np
from _mission import machine

from swarmlift import inprocess
from swarmlift.scenario import with_changes
from swarmlift_ros.scenarios import read_scenario_raw

CASES = ('nominal', 'case1_obstacle', 'case2_wind', 'case3_failure', 'realistic',
         'nominal+multirotor')
# the lumped engine at half its step is the yardstick: how much the case itself amplifies a
# difference far smaller than the engines'
ENGINES = (('lumped', {}), ('lumped, step halved', {'sim.physics_dt': 1.25e-4}),
           ('mujoco tendon', {'physics.engine': 'mujoco'}),
           ('mujoco chain', {'physics.engine': 'mujoco', 'physics.mujoco_cable': 'chain'}))
SAMPLE = {'sim.output_rate': 100.0}


def scenario_of(case: str, changes: dict):
    """Return the case ('name' or 'name+multirotor') with the changes, sampled at 100 Hz."""
    name, _, vehicle = case.partition('+')
    more = {'vehicle.model': vehicle} if vehicle else {}
    return with_changes(read_scenario_raw(name), {**SAMPLE, **more, **changes})


def gaps(traj: dict, ref: dict) -> tuple[float, float, float]:
    """Return the largest path distance (m), its time (s) and the tension rms after 1 s (N)."""
    d = np.linalg.norm(traj['r_P'] - ref['r_P'], axis=1)
    later = ref['t'] >= 1.0
    rms = float(np.sqrt(np.mean((traj['tensions'][later] - ref['tensions'][later]) ** 2)))
    return float(d.max()), float(ref['t'][d.argmax()]), rms


def cases_table(cases, duration) -> None:
    """Print the case table: every case on every engine."""
    print('| case | engine | final error (m) | azimuth (deg) | elevation (deg) | largest rate '
          '(rad/s) | largest path gap to lumped (m, at s) | peak tension (N) | tension rms gap '
          '(N) | wall (s) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for case in cases:
        ref = None
        for engine, changes in ENGINES:
            t0 = time.perf_counter()
            run = inprocess.run(scenario_of(case, changes), duration=duration)
            s, traj = run.summary, run.traj
            if ref is None:
                ref, gap = traj, '0'
                rms = '0'
            else:
                d, at, r = gaps(traj, ref)
                gap, rms = f'{d:.2e} ({at:.0f})', f'{r:.3f}'
            print(f'| {case} | {engine} | {s.final_position_error:.3f} | '
                  f'{s.final_azimuth_deg:.2f} | {s.final_elevation_deg:.2f} | '
                  f'{s.max_angular_rate:.3f} | {gap} | {traj["tensions"].max():.1f} | {rms} | '
                  f'{time.perf_counter() - t0:.0f} |', flush=True)


def trend(title: str, rows, duration: float) -> None:
    """Print one trend: each row's (reference, other) pair of changes and their gap."""
    print(f'\n{title}\n')
    print('| setting | largest path gap (m) | tension rms gap (N) |')
    print('|---|---|---|')
    for label, case, ref_changes, changes in rows:
        ref = inprocess.run(scenario_of(case, ref_changes), duration=duration).traj
        other = inprocess.run(scenario_of(case, changes), duration=duration).traj
        d, _, rms = gaps(other, ref)
        print(f'| {label} | {d:.2e} | {rms:.4f} |', flush=True)


def trends(duration: float) -> None:
    """Print the trends that attribute the differences."""
    mj = {'physics.engine': 'mujoco'}
    stiff = [(f'lumped k_t x{f}, step {0.25 / s:g} ms; tendon at 1 ms', 'nominal',
              {'physics.k_t': 10073.0 * f, 'sim.physics_dt': 2.5e-4 / s}, mj)
             for f, s in ((1, 1), (4, 2), (16, 4))]
    trend(f'Elastic against inextensible cables: the tendon against stiffer lumped cables '
          f'(nominal, {duration:g} s)', stiff, duration)
    steps = [(f'tendon at {dt * 1e3:g} ms', 'nominal', {}, {**mj, 'sim.physics_dt': dt})
             for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)]
    steps += [(f'chain at {dt * 1e3:g} ms, lumped at {dt * 1e3:g} ms', 'nominal',
               {'sim.physics_dt': dt}, {**mj, 'physics.mujoco_cable': 'chain',
                                        'sim.physics_dt': dt}) for dt in (5e-4, 2.5e-4, 1.25e-4)]
    trend(f'The time step (nominal, {duration:g} s; the lumped engine at 0.25 ms unless said)',
          steps, duration)
    chain = {**mj, 'physics.mujoco_cable': 'chain'}
    motors = [(f'motors {tau * 1e3:g} ms, T/W {ttw:g}', 'nominal+multirotor',
               {'vehicle.motor_time_constant': tau, 'vehicle.thrust_to_weight': ttw},
               {**chain, 'vehicle.motor_time_constant': tau, 'vehicle.thrust_to_weight': ttw})
              for tau, ttw in ((0.03, 2), (0.01, 2), (0.003, 2), (0.001, 2), (0.001, 10))]
    trend(f'Rigid quadrotor on four lagged rotors against the lumped multirotor, both on the '
          f"lumped cable (MuJoCo's chain; nominal, {duration:g} s)", motors, duration)
    slack = [(f'b_t {b:g} N s/m', 'case3_failure', {'physics.b_t': b}, {**chain, 'physics.b_t': b})
             for b in (0.1, 0.0)]
    trend(f"The chain's dampers act slack too (MuJoCo's tendon damping), the lumped ones only "
          f'taut: case 3, {duration:g} s, the chain against the lumped engine', slack,
          duration)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', nargs='+', default=list(CASES),
                    help='shipped scenarios, name+multirotor for its multirotor run')
    ap.add_argument('--duration', type=float, help="sim s of every case (default: each case's)")
    ap.add_argument('--trend-duration', type=float, default=20.0,
                    help='sim s of every trend run (default 20)')
    ap.add_argument('--skip-trends', action='store_true')
    args = ap.parse_args()
    print(f'machine: {machine()}; in-process runs, the same law and draws on every engine\n')
    cases_table(args.cases, args.duration)
    if not args.skip_trends:
        trends(args.trend_duration)


if __name__ == '__main__':
    main()
