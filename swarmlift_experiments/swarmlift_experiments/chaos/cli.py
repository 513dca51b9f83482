"""The chaos command: run missions under random faults and check the invariants after each."""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import threading
import time

from swarmlift.exitcodes import ExitCode
from swarmlift.files import json_text, write_atomic
from swarmlift.scenario import ScenarioError
from swarmlift_experiments.chaos.check import invariants
from swarmlift_experiments.chaos.drive import Run
from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import isolation
from swarmlift_sandbox.prctl import become_subreaper


def main(argv: list[str] | None = None) -> int:
    """Run chaos missions and check every invariant after each; return 1 on a violation."""
    ap = argparse.ArgumentParser(prog='chaos', description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=10)
    ap.add_argument('--seed', type=int, default=1, help='seed of the first run (then +1 each)')
    ap.add_argument('--seeds', type=int, nargs='+', help='run exactly these seeds')
    ap.add_argument('--duration', type=float, default=30.0, help='sim s of each mission')
    ap.add_argument('--scenario', default='nominal',
                    help='a shipped scenario by name, or a scenario file')
    ap.add_argument('--max-speed', type=float, metavar='X',
                    help='fly each mission at most X times real time (faults come by sim time, '
                    'their outcomes take wall time: a capped pace gives every machine the same '
                    'room for them)')
    ap.add_argument('--jobs', type=int, default=1, metavar='J',
                    help='fly J missions at once (their leftovers are checked when all J end)')
    ap.add_argument('--load', action='store_true', help='two CPU hogs during every mission')
    ap.add_argument('--out', help='folder of the runs (default: a new temporary folder)')
    args = ap.parse_args(argv)
    if args.max_speed is not None and not args.max_speed > 0:
        print('chaos: error: --max-speed must be > 0', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.runs < 1 or not args.duration >= 10 or args.jobs < 1:
        print('chaos: error: --runs and --jobs must be >= 1 and --duration >= 10 s',
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.seeds and len(set(args.seeds)) != len(args.seeds):
        print('chaos: error: --seeds names a seed twice (each run has a folder by its seed)',
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:   # the faults are drawn for the scenario's swarm
        n = load_scenario(args.scenario).physics.n
    except ScenarioError as exc:
        print(f'chaos: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    # each run nests a namespace of its own inside this one
    isolation.ensure_isolated(shared=False)
    become_subreaper()
    out = pathlib.Path(args.out) if args.out else pathlib.Path(tempfile.mkdtemp(prefix='chaos-'))
    out.mkdir(parents=True, exist_ok=True)
    seeds = args.seeds or [args.seed + i for i in range(args.runs)]
    args.runs = len(seeds)
    results = []
    t0 = time.monotonic()
    for first in range(0, len(seeds), args.jobs):
        batch = _fly([Run(seed, n, args, out) for seed in seeds[first:first + args.jobs]])
        for i, (run, code, took) in enumerate(batch, start=first):
            _report(i, run, code, took, args.runs)
            results.append({'seed': run.seed, 'ending': run.ending, 'exit': code,
                            'done': run.done, 'violations': run.violations,
                            'stalls': run.stalls})
    _summarize(out, args, results, time.monotonic() - t0)
    return ExitCode.FAILED if any(r['violations'] for r in results) else ExitCode.OK


def _summarize(out: pathlib.Path, args: argparse.Namespace, results: list[dict],
               took: float) -> None:
    """Write chaos.json and print the totals, by kind of fault too."""
    faults = sum(len(r['done']) for r in results)
    violations = sum(len(r['violations']) for r in results)
    stalls = sum(r['stalls'] for r in results)
    kinds: dict[str, int] = {}
    for r in results:
        for d in r['done']:
            kinds[d['kind']] = kinds.get(d['kind'], 0) + 1
    summary = {'runs': args.runs, 'faults': faults, 'violations': violations, 'stalls': stalls,
               'kinds': kinds,
               'load': args.load, 'duration': args.duration, 'results': results}
    write_atomic(out / 'chaos.json', json_text(summary, indent=1))
    print(f'chaos: {args.runs} runs, {faults} faults injected, {violations} invariant '
          f'violations, {stalls} stalls (an agent silent > loss timeout with no fault), '
          f'{took:.0f} s; details in {out / "chaos.json"}')
    print('chaos: faults by kind: ' + ', '.join(f'{k} {v}' for k, v in sorted(kinds.items())))


def _fly(runs: list[Run]) -> list[tuple[Run, int | None, float]]:
    """Drive ``runs`` at once, then check their invariants; return (run, exit, wall s) each."""
    shm_before = set(os.listdir('/dev/shm'))
    codes: dict[int, int | None] = {}
    took: dict[int, float] = {}

    def drive(run: Run) -> None:
        started = time.monotonic()
        try:
            codes[run.seed] = run.drive()
        finally:
            took[run.seed] = time.monotonic() - started
    # (daemons: a Ctrl-C of the driver ends it, as it did between two runs flown one by one)
    threads = [threading.Thread(target=drive, args=(run,), name=f'chaos-{run.seed}',
                                daemon=True) for run in runs]
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(2 if runs[0].args.load else 0)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    invariants([(run, codes.get(run.seed)) for run in runs], shm_before)
    return [(run, codes.get(run.seed), took.get(run.seed, 0.0)) for run in runs]


def _report(i: int, run: Run, code: int | None, took: float, runs: int) -> None:
    verdict = 'ok' if not run.violations else 'VIOLATED: ' + '; '.join(run.violations)
    what = ', '.join(f'{d["t"]:.1f} s {d["kind"]} {d["target"]}'.rstrip() for d in run.done)
    stalled = f', {run.stalls} stalls' if run.stalls else ''
    print(f'chaos: run {i + 1}/{runs} seed {run.seed}: {len(run.done)} faults ({what}), '
          f'ending {run.ending}, exit {code}{stalled}, {took:.0f} s: {verdict}', flush=True)


if __name__ == '__main__':
    sys.exit(main())
