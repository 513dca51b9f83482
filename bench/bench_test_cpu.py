"""Say what the suite's time is spent on: each test's CPU and wall time, run in one process.

    scripts/bench_test_cpu [-m 'slow and not alone'] [--top 25] [--out FILE.json]

Runs the tests the marker expression selects through ``./scripts/test`` in one process (no
xdist, so a test's time is its own) with this file as a pytest plugin, which reads the
machine's busy CPU time (/proc/stat, every process: the test's children, a mission's nodes)
before and after each test. It prints the tests by CPU seconds, the total, and the machine.
Two workers on two cores cannot end a phase before its CPU total over two: that bound, against
the phase's wall time on two workers, says whether the phase waits or computes. Run it on an
otherwise idle machine: whatever else runs is counted too.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

OUT_ENV = 'SWARMLIFT_TEST_CPU_OUT'   # where the plugin writes its rows (set by main)
ROOT = pathlib.Path(__file__).resolve().parent.parent

_rows: list[dict] = []


def busy_seconds() -> float:
    """Return the CPU seconds every core has been busy since boot (all but idle and iowait)."""
    with open('/proc/stat') as f:
        fields = [int(v) for v in f.readline().split()[1:9]]
    return (sum(fields) - fields[3] - fields[4]) / os.sysconf('SC_CLK_TCK')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Count the busy CPU and wall seconds of one test: its setup, call and teardown."""
    cpu, wall = busy_seconds(), time.monotonic()
    yield
    _rows.append({'test': item.nodeid, 'cpu': busy_seconds() - cpu,
                  'wall': time.monotonic() - wall})


def pytest_unconfigure(config):
    """Write the rows where main asked for them."""
    out = os.environ.get(OUT_ENV)
    if out:
        pathlib.Path(out).write_text(json.dumps(_rows, indent=1))


def main() -> int:
    """Run the selected tests with this plugin and print where their time went."""
    from _mission import machine
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('-m', dest='marks', default='slow and not alone',
                    help='the tests, as a pytest marker expression (default: %(default)r)')
    ap.add_argument('--top', type=int, default=25, help='how many tests to list')
    ap.add_argument('--out', type=pathlib.Path, default=pathlib.Path('test_cpu.json'),
                    help='the rows as JSON (default: %(default)s)')
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT / 'bench'), *filter(None, [os.environ.get('PYTHONPATH')])]),
        **{OUT_ENV: str(args.out.resolve())})
    args.out.unlink(missing_ok=True)
    t0 = time.monotonic()
    rc = subprocess.run([str(ROOT / 'scripts' / 'test'), '-m', args.marks, '-p',
                         'bench_test_cpu', '-p', 'no:cacheprovider', '-q'], cwd=ROOT,
                        env=env).returncode
    wall = time.monotonic() - t0
    if not args.out.is_file():
        print(f'bench_test_cpu: pytest wrote no rows (exit {rc})', file=sys.stderr)
        return 1
    rows = sorted(json.loads(args.out.read_text()), key=lambda r: -r['cpu'])
    print(f'\n{"cpu s":>7} {"wall s":>7}  test ({machine()})')
    for r in rows[:args.top]:
        print(f'{r["cpu"]:7.1f} {r["wall"]:7.1f}  {r["test"]}')
    cpu = sum(r['cpu'] for r in rows)
    print(f'{cpu:7.1f} {sum(r["wall"] for r in rows):7.1f}  all {len(rows)} tests '
          f'(pytest exit {rc}, {wall:.0f} s in all); two workers need at least '
          f'{cpu / 2:.0f} s')
    return rc


if __name__ == '__main__':
    sys.exit(main())
