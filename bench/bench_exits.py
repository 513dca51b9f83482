"""How the processes of a mission end: short missions one after another, each process's CPU
from its start to its end (every thread, sampled from /proc every SAMPLE s while it runs), and
how many agents burned more than SPIN s of CPU in all: an agent of a 1 s nominal mission
needs well under one (the Fast DDS participant deletion that spun until the agent's exit
deadline, swarmlift_ros.process.leave, cost 5). With ``--compare-tree`` the missions of
another checkout alternate with this one's, in the same namespace.

    scripts/bench_exits [--runs 60] [--duration 1] [--no-record] [--compare-tree OTHER_CHECKOUT]
"""

import argparse
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from _mission import ROOT, launcher, machine, nominal_with, proc_cpu

sys.path.insert(0, str(ROOT / 'tests'))
from workspace_env import without_workspace

from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import descendants

SAMPLE = 0.05   # wall s between two looks at /proc
SPIN = 2.0      # CPU s of one agent in a short mission that is not its work


def _sample(root: int, seen: dict) -> None:
    """Into ``seen`` (pid -> (name, CPU s)): every live descendant of ``root`` now (guards left
    out), by the name it had when first seen."""
    for pid in descendants(root):
        if pid not in seen:
            try:
                words = pathlib.Path(f'/proc/{pid}/cmdline').read_bytes().decode(
                    errors='replace').split('\0')
            except OSError:
                continue
            if 'swarmlift_sandbox.guard' in words or not words[0]:
                continue
            name = next((w[len('__ns:=/'):] for w in words if w.startswith('__ns:=/agent_')),
                        next((w.split('.')[-1] for w in words
                              if w.startswith(('sim_node.', 'swarmlift_bringup.'))), words[0]))
            seen[pid] = (name, 0.0)
        cpu = proc_cpu([pid])
        seen[pid] = (seen[pid][0], max(cpu, seen[pid][1]))


def mission(duration: float, tree: pathlib.Path | None = None, record: bool = True) -> dict:
    """One nominal mission of ``duration`` s (recorded, as run_mission does, unless not
    ``record``): its exit code, wall s, and each agent's CPU."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = launcher(nominal_with(tmp, 7), duration, pathlib.Path(tmp) / 'run',
                       *(() if record else ('--no-record',)))
        env = None
        if tree is not None:
            cmd = [str(tree / 'scripts' / 'run_mission'), *cmd[3:]]
            env = without_workspace(ROOT, ROOT / '.venv', tree / '.venv')
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=env)
        seen: dict = {}
        while proc.poll() is None:
            _sample(proc.pid, seen)
            time.sleep(SAMPLE)
        agents = [cpu for name, cpu in seen.values() if name.startswith('agent_')]
        return dict(code=proc.returncode, wall=time.monotonic() - t0, agents=agents)


def report(label: str, runs: list[dict]) -> str:
    agents = [c for r in runs for c in r['agents']]
    spun = [c for c in agents if c > SPIN]
    walls = [r['wall'] for r in runs]
    return (f'| {label} | {len(runs)} | {sum(r["code"] != 0 for r in runs)} | '
            f'{statistics.median(agents):.2f} | {max(agents):.2f} | {len(spun)} of '
            f'{len(agents)} | {statistics.median(walls):.1f} | {max(walls):.1f} |')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=60)
    ap.add_argument('--duration', type=float, default=1.0, help='sim s per mission')
    ap.add_argument('--no-record', action='store_true', help='missions without a recorder')
    ap.add_argument('--compare-tree', type=pathlib.Path, metavar='CHECKOUT',
                    help='alternate with the missions of this other checkout')
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    print(f'machine: {machine()}; {args.runs} nominal missions of {args.duration:g} s (n = 7, '
          f'{"no recorder" if args.no_record else "recorded"}) per checkout, alternating')
    trees = {'this checkout': None}
    if args.compare_tree:
        trees[str(args.compare_tree)] = args.compare_tree
    runs = {label: [] for label in trees}
    for i in range(args.runs):
        for label, tree in trees.items():
            runs[label].append(mission(args.duration, tree, not args.no_record))
        if (i + 1) % 10 == 0:
            print(f'bench_exits: {i + 1}/{args.runs} missions', file=sys.stderr, flush=True)
    print(f'| checkout | missions | exit code not 0 | agent CPU, median (s) | agent CPU, max (s) '
          f'| agents over {SPIN:g} s of CPU | mission wall, median (s) | mission wall, max (s) |')
    print('|---|---|---|---|---|---|---|---|')
    for label, got in runs.items():
        print(report(label, got))


if __name__ == '__main__':
    main()
