"""Physics benchmark: fixed-step Stepper vs scipy solve_ivp RK45 (rtol 1e-6, the paper's ode45)
on the same equations, same start, same horizon, measured in the same run.

    scripts/bench_physics [--horizon S] [--sizes 7 30 100] [--vehicles point_mass multirotor]

Prints, per vehicle model and swarm size n (t_n = 2): sim-seconds per wall-second of each, their
ratio, the end-state difference between them, and (for the first n) each one's error against
DOP853 at rtol 1e-10. The multirotor's vehicles are the scenario defaults (swarmlift.multirotor).
"""

import argparse
import time

import numpy as np
from _mission import machine
from scipy.integrate import solve_ivp

from swarmlift.physics import Model, Stepper
from swarmlift.physics_params import VEHICLES, PhysicsParams, VehicleParams


def start_state(model):
    """Hover with a disturbance: every agent pushed sideways, the payload moving."""
    x = model.hover_state()
    st = model.layout.view(x)
    rng = np.random.default_rng(0)
    st.v_a[:] += rng.normal(scale=0.3, size=st.v_a.shape)
    st.v_P[:] = [0.2, -0.1, 0.05]
    st.w[:] = [0.02, -0.01, 0.05]
    return x


def positions(model, x):
    st = model.layout.view(x)
    return np.concatenate([st.r_P, st.r_a.ravel()])


def bench(n, horizon, reference, vehicle):
    p = PhysicsParams(n=n, t_n=2)
    model = Model(p, VehicleParams(model=vehicle))
    u = model.hover_input()
    stepper = Stepper(model)
    x0 = start_state(model)
    stepper.advance(x0.copy(), u)  # compile / warm up
    periods = int(round(horizon / stepper.control_period))
    best = np.inf
    for _ in range(3):
        x = x0.copy()
        t0 = time.perf_counter()
        stepper.advance(x, u, periods=periods)
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    sol = solve_ivp(lambda t, y: model.rhs(t, y, u), (0, horizon), x0, method='RK45',
                    rtol=1e-6, atol=1e-9, t_eval=[horizon])
    rk_wall = time.perf_counter() - t0
    rk = sol.y[:, -1]
    row = {'n': n, 'fixed_rtf': horizon / best, 'rk45_rtf': horizon / rk_wall,
           'ratio': rk_wall / best,
           'diff': np.abs(positions(model, x) - positions(model, rk)).max(),
           'rk45_evals': sol.nfev}
    if reference:
        ref = solve_ivp(lambda t, y: model.rhs(t, y, u), (0, horizon), x0, method='DOP853',
                        rtol=1e-10, atol=1e-10, t_eval=[horizon]).y[:, -1]
        pr = positions(model, ref)
        row['fixed_err'] = np.abs(positions(model, x) - pr).max()
        row['rk45_err'] = np.abs(positions(model, rk) - pr).max()
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--horizon', type=float, default=2.0, help='sim seconds per measurement')
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 30, 100])
    ap.add_argument('--vehicles', nargs='+', choices=VEHICLES, default=list(VEHICLES))
    args = ap.parse_args()
    print(f'machine: {machine()}; one core; horizon {args.horizon} s; '
          'dt 0.25 ms semi-implicit Euler vs RK45 rtol 1e-6 atol 1e-9')
    print('| vehicle | n | fixed-step sim-s/wall-s | RK45 sim-s/wall-s | speed-up '
          '| end-state diff (m) | fixed err vs DOP853 (m) | RK45 err vs DOP853 (m) |')
    print('|---|---|---|---|---|---|---|---|')
    for n in args.sizes:   # the vehicles of one size side by side, measured one after the other
        for vehicle in args.vehicles:
            r = bench(n, args.horizon, (n == args.sizes[0]), vehicle)
            fe = f'{r["fixed_err"]:.1e}' if 'fixed_err' in r else '-'
            re_ = f'{r["rk45_err"]:.1e}' if 'rk45_err' in r else '-'
            print(f'| {vehicle} | {n} | {r["fixed_rtf"]:.0f} | {r["rk45_rtf"]:.2f} | '
                  f'{r["ratio"]:.0f}x | {r["diff"]:.1e} | {fe} | {re_} |', flush=True)


if __name__ == '__main__':
    main()
