"""Campaign benchmark: cases per minute on Dask with 1 and 2 local workers, the scaling
efficiency, and the same campaign on a scheduler and 2 workers started as separate processes
(``dask scheduler``, ``dask worker``, on loopback in this benchmark's namespace).

    scripts/bench_campaign [--cases K] [--duration S]

Every configuration runs the same cases (the agent_failures spec's first K, each S sim s);
the rows must be identical across them (checked). Each rate counts the cases that arrive once
every worker has delivered its first one (so a worker's start, imports and loading of the
compiled physics are left out), up to the last.
"""

import argparse
import json
import math
import os
import pathlib
import signal
import socket
import subprocess
import sys
import tempfile
import time

import yaml
from _mission import machine

from swarmlift_experiments import campaign
from swarmlift_sandbox import isolation

ROOT = pathlib.Path(__file__).resolve().parents[1]
VOLATILE = {'wall_s', 'worker_pid', 's.real_time_factor', 'traceback', 'received_at'}


def rate(out: pathlib.Path) -> tuple[float, list[dict]]:
    """Cases per minute once every worker is warm (has delivered its first case: imports and
    the compiled physics loaded), and the rows without their machine-dependent fields."""
    rows = [json.loads(line) for line in (out / 'rows.jsonl').read_text().splitlines()]
    first = {}
    for r in rows:
        first[r['worker_pid']] = min(first.get(r['worker_pid'], math.inf), r['received_at'])
    warm = max(first.values())
    steady = [r['received_at'] for r in rows if r['received_at'] > warm]
    per_minute = len(steady) / (max(steady) - warm) * 60
    return per_minute, sorted(({k: v for k, v in r.items() if k not in VOLATILE} for r in rows),
                              key=lambda r: r['index'])


def run(spec: pathlib.Path, out: pathlib.Path, *where: str) -> None:
    res = subprocess.run([sys.executable, '-m', 'swarmlift_experiments.campaign', str(spec),
                          '--out', str(out), '--quiet', *where],
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stdout[-2000:] + res.stderr[-2000:])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', type=int, default=60)
    ap.add_argument('--duration', type=float, default=60.0)
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        spec = yaml.safe_load((ROOT / 'swarmlift_experiments/campaigns/'
                                      'agent_failures.yaml').read_text())
        spec.update(cases=args.cases, duration=args.duration)
        spec['vary']['failures']['at'] = {'uniform': [5.0, args.duration]}
        path = tmp / 'spec.yaml'
        path.write_text(yaml.safe_dump(spec))
        campaign.load_spec(path)
        results = {}
        for workers in (1, 2):
            run(path, tmp / f'local{workers}', '--workers', str(workers))
            results[f'local cluster, {workers} worker{"s" * (workers > 1)}'] = \
                rate(tmp / f'local{workers}')
        dask = str(pathlib.Path(sys.executable).parent / 'dask')
        with socket.socket() as s:
            s.bind(('127.0.0.1', 0))
            port = s.getsockname()[1]
        address = f'tcp://127.0.0.1:{port}'
        procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port',
                                   str(port), '--no-dashboard'], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)]
        try:
            procs += [subprocess.Popen([dask, 'worker', address, '--nthreads', '1',
                                        '--no-dashboard', '--host', '127.0.0.1'],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                       start_new_session=True) for _ in range(2)]
            time.sleep(5.0)
            run(path, tmp / 'separate', '--scheduler', address)
            results['dask scheduler + 2 dask workers, separate processes'] = \
                rate(tmp / 'separate')
        finally:
            for p in procs:
                p.send_signal(signal.SIGTERM)
            for p in procs:
                p.wait(timeout=30)
    rows = [r for _, r in results.values()]
    assert all(r == rows[0] for r in rows), 'the rows differ between configurations'
    one = results['local cluster, 1 worker'][0]
    print(f'machine: {machine()} ({len(os.sched_getaffinity(0))} usable); {args.cases} '
          f'cases of agent_failures, {args.duration:g} s sim each; rows identical in every '
          'configuration')
    print('| configuration | cases per minute | scaling efficiency (rate / (workers x rate of '
          '1)) |')
    print('|---|---|---|')
    for name, (r, _) in results.items():
        workers = 1 if '1 worker' in name else 2
        print(f'| {name} | {r:.1f} | {r / (workers * one):.2f} |')


if __name__ == '__main__':
    main()
