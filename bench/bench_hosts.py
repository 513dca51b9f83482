"""Hosts benchmark: the swarm with every agent on an emulated host of its own
(``run_mission --hosts``: DDS over UDP on a bridge) against the same mission on one host (loopback
UDP), alternating; and what crosses each agent's link per control tick.

    scripts/bench_hosts [--sizes 7 15] [--duration S] [--repeats R]

Per n: the lock-step rate of both layouts (medians of the repeats, and the median of the
per-repeat ratios hosts / one host); then, from the hosts runs' link counters (links.jsonl:
the bridge port of each agent, sampled by the launcher twice a second with the sim time), the
bytes and packets per tick to each agent's host and from it once the mission flies (from sim
time 1 s to the end), next to the size of the agent's own state message at its largest (all
n - 1 others its neighbours) and at its smallest; and apart, what the link carried before
sim time 1 s (discovery, and the first second). An agent host that received any other agent's
state would carry at least one more state (the smallest is in the table) per tick.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile

from _mission import launcher, machine, nominal_with

from swarmlift_ros import wire
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import hosts, isolation
from swarmlift_sandbox.runfolder import RunFolder


def run(n, duration, *extra):
    """(ticks/s, run folder samples) of one nominal mission with n agents."""
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        out = subprocess.run(launcher(nominal_with(tmp, n), duration, run_dir, '--no-record',
                                      *extra), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        if out.returncode != 0:
            raise RuntimeError(out.stdout[-3000:])
        s = json.loads((run_dir / 'summary.json').read_text())['summary']
        return 100 * s['real_time_factor'], RunFolder(run_dir).read_links()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 15])
    ap.add_argument('--duration', type=float, default=10.0, help='sim s per run')
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    period = load_scenario('nominal').control_period
    print(f'machine: {machine()}; '
          f'nominal mission, {args.duration:g} s sim per run, {args.repeats} alternating repeats')
    rows, traffic = [], []
    for n in args.sizes:
        on_hosts, one_host, samples = [], [], []
        for _ in range(args.repeats):
            rate, links = run(n, args.duration, '--hosts')
            on_hosts.append(rate)
            samples.append(links)
            one_host.append(run(n, args.duration)[0])
        ratios = [a / b for a, b in zip(on_hosts, one_host, strict=True)]
        rows.append(f'| {n} | {statistics.median(one_host):.0f} | '
                    f'{statistics.median(on_hosts):.0f} | {statistics.median(ratios):.2f} '
                    f'({min(ratios):.2f}-{max(ratios):.2f}) |')
        flying = [hosts.per_tick(s, 1.0, args.duration, period) for s in samples]
        first = [s[0]['links'] for s in samples if s]
        per = [v for f in flying for v in f.values()]

        def mean(key, values=per):
            return statistics.mean(v[key] for v in values)
        before = statistics.mean(v['tx'] + v['rx'] for f in first for v in f.values())
        traffic.append(f'| {n} | {mean("tx"):.0f} | {max(v["tx"] for v in per):.0f} | '
                       f'{mean("tx_packets"):.2f} | {mean("rx"):.0f} | {mean("rx_packets"):.2f} '
                       f'| {wire.state_size(n - 1)} / {wire.state_size(0)} | {before / 1e3:.0f} |')
        print(f'n = {n} done', file=sys.stderr, flush=True)
    print('\n| n | one host, loopback UDP (ticks/s) | hosts, UDP (ticks/s) | hosts / one host, '
          'median of repeats (range) |')
    print('|---|---|---|---|')
    print('\n'.join(rows))
    print('\nper agent link and control tick, flying (sim time 1 s to the end):')
    print('| n | to the agent (bytes, mean) | to the agent (bytes, max) | to the agent '
          '(packets) | from the agent (bytes) | from the agent (packets) | own state CDR, '
          'largest / smallest (bytes) | before 1 s sim, both ways (kB) |')
    print('|---|---|---|---|---|---|---|---|')
    print('\n'.join(traffic))


if __name__ == '__main__':
    main()
