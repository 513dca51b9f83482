"""Physics benchmark: fixed-step Stepper vs scipy solve_ivp RK45 (rtol 1e-6, the paper's ode45)
on the same equations, same start, same horizon, measured in the same run; or, with --engines,
the engines (swarmlift.engines) against each other.

    scripts/bench_physics [--horizon S] [--sizes 7 30 100] [--vehicles point_mass multirotor]
    scripts/bench_physics --engines [--sizes 7 30] [--vehicles ...]

Prints, per vehicle model and swarm size n (t_n = 2): sim-seconds per wall-second of each, their
ratio, the end-state difference between them, and (for the first n) each one's error against
DOP853 at rtol 1e-10. The multirotor's vehicles are the scenario defaults (swarmlift.multirotor).

With --engines: per vehicle and n, the sim-seconds per wall-second of one control period after
another through the engine interface (what the World calls; no law), for the lumped engine and
MuJoCo with its tendons and with its chain, each at its default step; and where MuJoCo's time
goes: mj_step itself (the same steps with nothing between them), what Python does between
steps (the multirotors' flight controller), and the mirror of its state into the flat layout.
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


def engine_row(n, vehicle, engine, cable, horizon):
    """Return the sim-s per wall-s of an engine, and for MuJoCo the shares of its time."""
    from swarmlift import scenario
    from swarmlift.world import World
    from swarmlift_ros.scenarios import load_scenario
    base = load_scenario('nominal')
    sc = scenario.with_changes(base.raw, {'physics.n': n, 'vehicle.model': vehicle,
                                          'physics.engine': engine,
                                          'physics.mujoco_cable': cable}, base.source)
    w = World(sc)
    eng, u, f = w.engine, w.engine.hover_input(), np.zeros(3)
    periods = int(round(horizon / sc.control_period))
    for _ in range(5):   # compile, warm up
        eng.advance(w.x, u, f)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(periods):
            eng.advance(w.x, u, f)
        best = min(best, time.perf_counter() - t0)
    row = {'rtf': horizon / best, 'dt': sc.physics_dt}
    if engine == 'mujoco':
        import mujoco
        m, d = eng.model, eng.data
        steps = periods * eng.substeps
        t0 = time.perf_counter()
        if eng.multirotor:   # the same steps, split as the engine splits them, nothing between
            for _ in range(steps):
                mujoco.mj_step1(m, d)
                mujoco.mj_step2(m, d)
        else:
            for _ in range(periods):
                mujoco.mj_step(m, d, eng.substeps)
        bare = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(periods):
            eng._store(d, w.x)
        mirror = time.perf_counter() - t0
        row.update(step=bare / best, mirror=mirror / best,
                   python=max(0.0, 1.0 - (bare + mirror) / best),
                   us_per_step=1e6 * bare / steps)
    return row


def engines_table(args):
    """Print the engines' speeds, side by side per vehicle and n, measured in one run."""
    print(f'machine: {machine()}; one core; {args.horizon} s of hover per measurement, '
          'through the engine interface (no law)')
    print('| vehicle | n | engine | step | sim-s/wall-s | MuJoCo: mj_step | between steps '
          '| mirror | us per mj_step |')
    print('|---|---|---|---|---|---|---|---|---|')
    for vehicle in args.vehicles:
        for n in args.sizes:
            for engine, cable in (('lumped', 'tendon'), ('mujoco', 'tendon'),
                                  ('mujoco', 'chain')):
                r = engine_row(n, vehicle, engine, cable, args.horizon)
                name = 'lumped' if engine == 'lumped' else f'mujoco {cable}'
                shares = ' | '.join(f'{100 * r[k]:.0f} %' for k in ('step', 'python', 'mirror')) \
                    + f' | {r["us_per_step"]:.1f}' if 'step' in r else '- | - | - | -'
                print(f'| {vehicle} | {n} | {name} | {1e3 * r["dt"]:g} ms | {r["rtf"]:.0f} | '
                      f'{shares} |', flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--horizon', type=float, default=2.0, help='sim seconds per measurement')
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 30, 100])
    ap.add_argument('--vehicles', nargs='+', choices=VEHICLES, default=list(VEHICLES))
    ap.add_argument('--engines', action='store_true',
                    help='compare the physics engines instead (default sizes 7 30)')
    args = ap.parse_args()
    if args.engines:
        if args.sizes == [7, 30, 100]:
            args.sizes = [7, 30]
        return engines_table(args)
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
