"""Lock-step benchmark: the real-time factor of the distributed system at 100 Hz control for
n agents, next to the floor of the machine measured in the same run, and the RSS of the agent
processes.

The floor is the best round trip Python has on this machine (a raw wait-set
ping-pong): a hub sends one state-sized AgentState as bytes to each of
n echo processes and waits for all n replies, every side waiting with swarmlift_ros.waitset and
no executor. The system runs with its default tick path ('fast': the same wait, and
swarmlift_ros.wire's codec) and with the typed fallback ('--tick-path typed': rclpy's executor
and serialization), so the shares say what the system adds to the floor: physics, sensing, the
law, the checks, the seals, /mission and /clock. Both run under SCHED_OTHER, the default; the
fast path also runs with ``--scheduling batch`` (SCHED_BATCH, swarmlift_ros.process.
set_scheduling), and the floor under both policies; the shares are of the faster, SCHED_BATCH
floor. ``--scheduling-cost`` compares the two policies idle and under load.
On two cores one measurement moves by 10-20 % from run to run, and the machine's speed drifts
over minutes, so floor and system runs alternate ``--repeats`` times: each system run is
divided by the floor measured just before it, and the share is the median of those ratios
(with their range); the rates are medians. The floor runs as many rounds as the system runs
ticks (short windows scattered far more).

    scripts/bench_lockstep [--sizes 7 15 30] [--duration S] [--repeats R] [--full]
                           [--compare-tree OTHER_CHECKOUT] [--auth-cost] [--stages]
                           [--scheduling-cost] [--cpu]

``--cpu`` measures what a round and a tick cost the whole machine: the CPU of every process
of the floor (the hub, all its threads, and the n echoes) per round, and of the system's sim
and agents (all their threads, the middleware's too, from /proc) per tick over the middle of
a mission, with how many of the two cores each keeps busy. Where both keep the cores busy,
the share of the floor the system can reach is the floor's CPU per round over the system's
per tick.

``--stages`` measures where the time goes instead: one run per n and tick path with
SWARMLIFT_TICK_PROFILE=1 (swarmlift_ros.tickprofile), the CPU of each stage per tick.

``--auth-cost`` measures only what the seals of swarmlift_sandbox.auth cost: the system sealed (the
default) and unsealed (--no-auth), alternating.

With ``--compare-tree`` every repeat also runs the system (its defaults) of another checkout
(with its own scripts/setup done), right after this one's, in the same namespace: a before and
after of a change in one run, as the median of the per-repeat ratios this / other.
"""

import argparse
import pathlib
import statistics
import sys
import tempfile
import time

from _lockstep_floor import measured_floor, seal_costs, wait_costs
from _lockstep_runs import profiled, system, system_cpu
from _mission import cpu_hogs, machine, nominal_with

from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import isolation


def cpu_budget(args):
    """The CPU of a floor round and of a system tick, alternating, as medians of repeats."""
    print('CPU of every thread of every process (/proc; the floor: the hub and the n echoes; '
          'the system: the sim and the n agents, and apart the launcher), per round or tick, '
          'in the middle of each run; cores busy = CPU / wall')
    print('| n | floor (rounds/s) | floor CPU per round (us) | floor cores busy | system, fast '
          'tick path (ticks/s) | system CPU per tick (us): sim + agents = all | cores busy | '
          'launcher per tick (us) | measured share | floor CPU / system CPU |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    ticks = int(round(args.duration / load_scenario('nominal').control_period))
    med = statistics.median
    for n in args.sizes:
        rows = []
        for i in range(args.repeats):
            f = {}
            measured_floor(n, ticks, cpu=f)
            s = system_cpu(n, args.duration)
            rows.append(dict(
                floor_rate=ticks / f['wall'], floor_us=1e6 * f['cpu'] / ticks,
                floor_busy=f['cpu'] / f['wall'], rate=s['ticks'] / s['wall'],
                sim_us=1e6 * s['sim'] / s['ticks'], agents_us=1e6 * s['agents'] / s['ticks'],
                busy=(s['sim'] + s['agents']) / s['wall'],
                launcher_us=1e6 * s['launcher'] / s['ticks']))
            r = rows[-1]
            print(f'bench_lockstep --cpu: n = {n}, repeat {i + 1}/{args.repeats}: floor '
                  f'{r["floor_rate"]:.0f} rounds/s at {r["floor_us"]:.0f} us, system '
                  f'{r["rate"]:.0f} ticks/s at {r["sim_us"] + r["agents_us"]:.0f} us',
                  file=sys.stderr, flush=True)

        def m(key, rows=rows):
            return med(r[key] for r in rows)
        every = [r['sim_us'] + r['agents_us'] for r in rows]
        shares = [r['rate'] / r['floor_rate'] for r in rows]
        bounds = [r['floor_us'] / (r['sim_us'] + r['agents_us']) for r in rows]
        print(f'| {n} | {m("floor_rate"):.0f} | {m("floor_us"):.0f} | {m("floor_busy"):.2f} | '
              f'{m("rate"):.0f} | {m("sim_us"):.0f} + {m("agents_us"):.0f} = {med(every):.0f} '
              f'| {m("busy"):.2f} | {m("launcher_us"):.0f} | {med(shares):.2f} '
              f'({min(shares):.2f}-{max(shares):.2f}) | {med(bounds):.2f} '
              f'({min(bounds):.2f}-{max(bounds):.2f}) |', flush=True)


def share(rates, base):
    """'median rate | median of the per-repeat ratios rate / floor (their range)'."""
    ratios = [r / q for r, q in zip(rates, base, strict=True)]
    return (f'{statistics.median(rates):.0f} | {statistics.median(ratios):.2f} '
            f'({min(ratios):.2f}-{max(ratios):.2f})')


def auth_cost(args):
    """Sealed against unsealed ticks/s, alternating, as the median of per-repeat ratios;
    then the seal's own cost per message, and what it makes per tick."""
    extra, check, hmac_us = seal_costs()
    print(f'per message (hot, in this process): a seal costs {extra:.1f} us, a check '
          f'{check:.1f} us (keyed BLAKE2b; an HMAC-SHA256 of the same bytes {hmac_us:.1f} us); '
          f'per tick the sim seals and checks n messages, an agent one each; '
          f'SWARMLIFT_TICK_PROFILE (--stages) shows them cold, in flight')
    print('| n | sealed (ticks/s) | unsealed --no-auth (ticks/s) | sealed / unsealed, median '
          'of repeats (range) | seal work on the tick path, (n + 1) x per-message cost |')
    print('|---|---|---|---|---|')
    for n in args.sizes:
        sealed, unsealed = [], []
        for _ in range(args.repeats):
            sealed.append(100 * system(n, args.duration)[0])
            unsealed.append(100 * system(n, args.duration, extra=('--no-auth',))[0])
        ratios = [a / b for a, b in zip(sealed, unsealed, strict=True)]
        tick_us = 1e6 / statistics.median(sealed)
        budget = (n + 1) * (extra + check)   # the sim's n, then one agent's, in series
        print(f'| {n} | {statistics.median(sealed):.0f} | {statistics.median(unsealed):.0f} | '
              f'{statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f}) | '
              f'{budget:.0f} us of a {tick_us:.0f} us tick ({100 * budget / tick_us:.1f} %) |',
              flush=True)


def scheduling_cost(args):
    """The fast tick path under SCHED_OTHER (the default) and SCHED_BATCH (--scheduling
    batch), alternating, on the idle machine and with two CPU hogs in this benchmark's own
    session: what the policy gives where the machine is the mission's, and what it costs where
    it is not."""
    print('| n | machine | --scheduling normal (ticks/s) | --scheduling batch (ticks/s) | '
          'batch / normal, median of repeats (range) |')
    print('|---|---|---|---|---|')
    for n in args.sizes:
        for hogs in (0, 2):
            rates = {'normal': [], 'batch': []}
            with cpu_hogs(hogs):
                for _ in range(args.repeats):
                    for policy, got in rates.items():
                        got.append(100 * system(n, args.duration,
                                                extra=('--scheduling', policy))[0])
            ratios = [b / a for a, b in zip(rates['normal'], rates['batch'], strict=True)]
            print(f'| {n} | {"2 CPU hogs" if hogs else "idle"} | '
                  f'{statistics.median(rates["normal"]):.0f} | '
                  f'{statistics.median(rates["batch"]):.0f} | {statistics.median(ratios):.2f} '
                  f'({min(ratios):.2f}-{max(ratios):.2f}) |', flush=True)


FEATURES = {   # each new model alone, on the nominal mission (docs/vehicles.md)
    'multirotor': 'vehicle: {model: multirotor}',
    'noise': 'estimate: {position_noise: 0.1, velocity_noise: 0.05, position_bias_walk: 0.02}',
    'links': 'links: {state_latency: 0.02, command_latency: 0.02, state_loss: 0.01, '
             'command_loss: 0.01}',
}


def stages_against(args):
    """The sim's and the mean agent's CPU per tick, this checkout against another (its
    defaults, alternating), then with each new model on."""
    print(f'CPU per tick of the sim and of the mean agent (their own tick threads), fast tick '
          f'path, this checkout / {args.compare_tree}, {args.repeats} alternating repeats: '
          'medians (range of the per-repeat ratios)')
    print('| n | sim, this (us) | sim, other (us) | sim ratio | agent, this (us) | '
          'agent, other (us) | agent ratio |')
    print('|---|---|---|---|---|---|---|')
    for n in args.sizes:
        rows = []
        for _ in range(args.repeats):
            mine = profiled(n, args.duration, 'fast', 'normal')
            theirs = profiled(n, args.duration, 'fast', 'normal', tree=args.compare_tree)
            rows.append([sum(mine[1].values()), sum(theirs[1].values()),
                         sum(mine[2].values()), sum(theirs[2].values())])
        sim = [a / b for a, b, _, _ in rows]
        agent = [c / d for _, _, c, d in rows]
        med = [statistics.median(col) for col in zip(*rows, strict=True)]
        print(f'| {n} | {med[0]:.0f} | {med[1]:.0f} | {statistics.median(sim):.3f} '
              f'({min(sim):.3f}-{max(sim):.3f}) | {med[2]:.0f} | {med[3]:.0f} | '
              f'{statistics.median(agent):.3f} ({min(agent):.3f}-{max(agent):.3f}) |',
              flush=True)
    print('\neach new model on, this checkout, against its defaults (same repeats):')
    print('| n | model | sim (us) | sim ratio | agent (us) | agent ratio |')
    print('|---|---|---|---|---|---|')
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            files = {}
            for name, text in FEATURES.items():
                files[name] = pathlib.Path(tmp) / f'{name}.yaml'
                files[name].write_text(f'extends: {nominal_with(tmp, n)}\nname: {name}\n{text}\n')
            for name, scen in files.items():
                rows = []
                for _ in range(args.repeats):
                    base = profiled(n, args.duration, 'fast', 'normal')
                    on = profiled(n, args.duration, 'fast', 'normal', scenario=scen)
                    rows.append([sum(on[1].values()), sum(base[1].values()),
                                 sum(on[2].values()), sum(base[2].values())])
                sim = statistics.median(a / b for a, b, _, _ in rows)
                agent = statistics.median(c / d for _, _, c, d in rows)
                print(f'| {n} | {name} | {statistics.median(r[0] for r in rows):.0f} | '
                      f'{sim:.3f} | {statistics.median(r[2] for r in rows):.0f} | '
                      f'{agent:.3f} |', flush=True)


def laws_cost(args):
    """The mean agent's CPU per tick by stage with the paper's law and the robust one,
    alternating, on the nominal mission (the target: robust at most twice the paper's)."""
    print('CPU per tick of the mean agent (its own tick thread), by stage, fast tick path, '
          f"the paper's law and the robust law alternating, {args.repeats} repeats: medians")
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            robust = pathlib.Path(tmp) / 'robust.yaml'
            robust.write_text(f'extends: {nominal_with(tmp, n)}\nname: robust\nlaw: robust\n')
            runs = {'paper': [], 'robust': []}
            for _ in range(args.repeats):
                runs['paper'].append(profiled(n, args.duration, 'fast', 'normal')[2])
                runs['robust'].append(profiled(n, args.duration, 'fast', 'normal',
                                               scenario=robust)[2])
        keys = sorted({k for rows in runs.values() for r in rows for k in r})
        print(f'\nn = {n}')
        print('| stage | paper (us) | robust (us) |')
        print('|---|---|---|')
        for k in keys:
            print(f'| {k} | ' + ' | '.join(
                f'{statistics.median(r.get(k, 0.0) for r in runs[law]):.1f}'
                for law in ('paper', 'robust')) + ' |')
        total = {law: [sum(r.values()) for r in runs[law]] for law in runs}
        ratios = [b / a for a, b in zip(total['paper'], total['robust'], strict=True)]
        print(f'| all | {statistics.median(total["paper"]):.1f} | '
              f'{statistics.median(total["robust"]):.1f} |')
        print(f'robust / paper, per repeat: median {statistics.median(ratios):.2f} '
              f'({min(ratios):.2f}-{max(ratios):.2f})', flush=True)


def stages(args):
    """Where a tick's CPU goes: each stage of the sim and of the mean agent, per tick."""
    if args.compare_tree:
        return stages_against(args)
    print("CPU time of each process's own thread per tick (time.thread_time: time spent "
          'descheduled is not counted), one profiled run per n and tick path '
          '(SWARMLIFT_TICK_PROFILE=1)')
    take, wait = wait_costs()
    print(f'TickWait in this process, nothing to take: a take costs {take:.1f} us of CPU, a '
          f'wait with a zero timeout {wait:.1f} us')
    for n in args.sizes:
        for path, scheduling in (('fast', 'normal'), ('fast', 'batch'), ('typed', 'normal')):
            rate, sim, agent, switches = profiled(n, args.duration, path, scheduling)
            print(f'\nn = {n}, {path} tick path, {scheduling} scheduling: {rate:.0f} ticks/s; '
                  f'per tick the sim {sum(sim.values()):.0f} us, each agent '
                  f'{sum(agent.values()):.0f} us (all agents {n * sum(agent.values()):.0f} us '
                  f'on two cores); context switches per tick (voluntary / involuntary): the '
                  f'sim {switches[0]}, an agent (mean) {switches[1]}')
            print('| process | ' + ' | '.join(f'{k} (us)' for k in sim) + ' |')
            print('|---|' + '---|' * len(sim))
            print('| sim | ' + ' | '.join(f'{v:.0f}' for v in sim.values()) + ' |')
            print('| process | ' + ' | '.join(f'{k} (us)' for k in agent) + ' |')
            print('|---|' + '---|' * len(agent))
            print('| agent (mean) | ' + ' | '.join(f'{v:.0f}' for v in agent.values()) + ' |',
                  flush=True)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 15, 30])
    ap.add_argument('--duration', type=float, default=20.0, help='sim s per system run')
    ap.add_argument('--repeats', type=int, default=5, help='alternating measurements per n')
    ap.add_argument('--full', action='store_true',
                    help='the largest n also runs the whole 150 s mission once')
    ap.add_argument('--compare-tree', type=pathlib.Path, metavar='CHECKOUT',
                    help='also run the system of this other checkout in every repeat')
    ap.add_argument('--laws', action='store_true',
                    help="the mean agent's CPU per tick by stage, the paper's law against "
                    'the robust one')
    ap.add_argument('--stages', action='store_true',
                    help='only where the time goes: one profiled system run per n and tick '
                    'path, the CPU of each stage of the sim and of the mean agent per tick')
    ap.add_argument('--scheduling-cost', action='store_true',
                    help='only what --scheduling batch gives and costs: the fast tick path '
                    'under both policies, alternating, idle and with two CPU hogs')
    ap.add_argument('--cpu', action='store_true',
                    help='only the CPU of a floor round and of a system tick (every thread of '
                    'every process), alternating, and how many cores each keeps busy')
    ap.add_argument('--auth-cost', action='store_true',
                    help='only the cost of the seals: sealed (the default) and unsealed '
                    '(--no-auth) system runs alternating, /clock 10 Hz')
    return ap


def rates(args):
    """The floor and the system's tick paths per n, alternating; the other checkout's too."""
    print('| n | floor: raw wait-set ping-pong, SCHED_BATCH (rounds/s) | the same, SCHED_OTHER '
          '(rounds/s) | system, fast tick path (ticks/s) | share of floor (range) | fast, '
          '--scheduling batch (ticks/s) | share of floor (range) | system, typed tick path '
          '(ticks/s) | share of floor (range) | max agent RSS (MB) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    ticks = int(round(args.duration / load_scenario('nominal').control_period))  # per system run
    compared = []
    for n in args.sizes:
        base, base_other, fast, batch, typed, rss, other = [], [], [], [], [], [], []
        for i in range(args.repeats):
            started = time.monotonic()
            base_other.append(measured_floor(n, ticks))
            base.append(measured_floor(n, ticks, scheduling='batch'))
            for got, path, scheduling in ((fast, 'fast', 'normal'), (batch, 'fast', 'batch'),
                                          (typed, 'typed', 'normal')):
                rtf, mem, _ = system(n, args.duration, extra=('--tick-path', path,
                                                              '--scheduling', scheduling))
                got.append(100 * rtf)
                rss.append(mem)
            if args.compare_tree:
                other.append(100 * system(n, args.duration, tree=args.compare_tree)[0])
            # progress on stderr (the table is stdout's): a repeat at n = 60 takes minutes
            print(f'bench_lockstep: n = {n}, repeat {i + 1}/{args.repeats} in '
                  f'{time.monotonic() - started:.0f} s: floor {base[-1]:.0f} / '
                  f'{base_other[-1]:.0f} rounds/s, fast {fast[-1]:.0f}, batch {batch[-1]:.0f}, '
                  f'typed {typed[-1]:.0f} ticks/s', file=sys.stderr, flush=True)
        print(f'| {n} | {statistics.median(base):.0f} | {statistics.median(base_other):.0f} | '
              f'{share(fast, base)} | '
              f'{share(batch, base)} | {share(typed, base)} | {max(rss):.0f} |', flush=True)
        if other:
            compared.append((n, fast, other))
    if compared:
        _compared(args.compare_tree, compared)


def _compared(tree, compared):
    print(f'\nthis checkout against {tree} (fast tick path, same repeats):')
    print('| n | this (ticks/s) | other (ticks/s) | this / other, median of repeats '
          '(range) |')
    print('|---|---|---|---|')
    for n, mine, theirs in compared:
        ratios = [a / b for a, b in zip(mine, theirs, strict=True)]
        print(f'| {n} | {statistics.median(mine):.0f} | {statistics.median(theirs):.0f} | '
              f'{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |')


def main():
    args = _parser().parse_args()
    isolation.ensure_isolated(shared=False)
    print(f'machine: {machine()}; '
          f'Fast DDS (loopback UDP); control 100 Hz; system runs '
          f'{args.duration} s sim; {args.repeats} alternating repeats: median rates, median '
          f'(range) of the per-repeat shares')
    for flag, mode in (('auth_cost', auth_cost), ('scheduling_cost', scheduling_cost),
                       ('laws', laws_cost), ('stages', stages), ('cpu', cpu_budget)):
        if getattr(args, flag):
            return mode(args)
    rates(args)
    if args.full:
        n = max(args.sizes)
        rtf, mem, err = system(n, 150.0)
        print(f'n = {n}, the whole 150 s nominal mission: {100 * rtf:.0f} ticks/s, final '
              f'position error {err:.2f} m, max agent RSS {mem:.0f} MB')


if __name__ == '__main__':
    main()
