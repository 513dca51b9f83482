"""Time the test suite of this checkout against another's, alternately, on this machine.

    scripts/bench_suite --compare-tree OTHER_CHECKOUT [--rounds 2] [--out DIR]

Each round runs the other checkout's ``./scripts/test``, then this one's, each between two runs
of the same pace probe: a 30 s nominal mission of this checkout, uncapped and unrecorded,
CPU-bound fixed work. The machine's pace moves within an hour (up to four times here), so each
pair is also compared at the pace of its probes (the mean of the two around each suite).
Each suite's output goes to DIR (default: a temporary folder). Both checkouts must be set up
(their ``scripts/test`` sets up when needed, which would count).
"""

from __future__ import annotations

import argparse
import pathlib
import re
import subprocess
import sys
import tempfile
import time

from _mission import ROOT, launcher, machine, nominal_with

PROBE_S = 30.0   # sim s of the pace probe's mission


def commit(tree: pathlib.Path) -> str:
    """Return the short commit of checkout ``tree``."""
    return subprocess.run(['git', '-C', str(tree), 'rev-parse', '--short', 'HEAD'],
                          capture_output=True, text=True).stdout.strip() or '?'


def probe(tmp: pathlib.Path) -> float:
    """Return the wall s of the pace probe's mission."""
    run_dir = tmp / f'probe-{time.monotonic_ns()}'
    t0 = time.monotonic()
    subprocess.run(launcher(nominal_with(str(tmp), 7), PROBE_S, run_dir, '--no-record'),
                   check=True, stdout=subprocess.DEVNULL)
    return time.monotonic() - t0


def suite(tree: pathlib.Path, log: pathlib.Path) -> tuple[float, int, str]:
    """Run ``tree``'s whole suite; return its wall s, exit code and what pytest counted."""
    t0 = time.monotonic()
    with open(log, 'w') as out:
        rc = subprocess.run([str(tree / 'scripts' / 'test')], cwd=tree, stdout=out,
                            stderr=subprocess.STDOUT).returncode
    wall = time.monotonic() - t0
    phases = re.findall(r'^=+ ((?:\d+ failed, )?\d+ passed)', log.read_text(), re.M)
    return wall, rc, ' + '.join(phases)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--compare-tree', type=pathlib.Path, required=True, metavar='CHECKOUT')
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--out', type=pathlib.Path, default=None)
    args = ap.parse_args()
    other = args.compare_tree.resolve()
    if not (other / 'scripts' / 'test').is_file():
        return f'bench_suite: {other} has no scripts/test'
    out = args.out or pathlib.Path(tempfile.mkdtemp(prefix='bench-suite-'))
    out.mkdir(parents=True, exist_ok=True)
    print(machine())
    print(f'this checkout {commit(ROOT)}, the other {commit(other)} ({other}); logs in {out}')
    print('round | tree | probes before, after | suite | suite / probe | exit | tests')
    for r in range(1, args.rounds + 1):
        per = {}
        for name, tree in (('other', other), ('this', ROOT)):
            before = probe(out)
            wall, rc, counts = suite(tree, out / f'round{r}-{name}.log')
            after = probe(out)
            p = (before + after) / 2
            per[name] = (wall, p)
            print(f'{r} | {commit(tree)} | {before:.1f} s, {after:.1f} s | {wall:.0f} s | '
                  f'{wall / p:.1f} | {rc} | {counts}', flush=True)
        (w_other, p_other), (w_this, p_this) = per['other'], per['this']
        paced = (w_this / p_this) / (w_other / p_other)
        print(f"round {r}: this / other {w_this / w_other:.2f}, at the probes' pace "
              f'{paced:.2f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
