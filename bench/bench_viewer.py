"""Viewer benchmark: what the scene and a connected Foxglove client cost the lock
step, alternating in one run.

    scripts/bench_viewer [--sizes 7] [--duration S] [--repeats R]

Per n, three recorded lock-step missions in turn, R times: the default (the scene on
/swarm/markers at 30 sim Hz, recorded); the same with ``--foxglove`` and a WebSocket client
(tests/helpers/foxglove_client.py, as the Foxglove app) subscribed to every channel for the
whole mission; and ``--marker-rate 0`` (no scene). Printed: median ticks/s of each, and the
medians (ranges) of the per-repeat ratios to the default, with the messages the client got.
Then the CPU of one scene frame (swarmlift_ros.scene, in this process) and its size.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile

from _mission import ROOT, launcher, machine, nominal_with

from swarmlift_sandbox import isolation

CLIENT = ROOT / 'tests' / 'helpers' / 'foxglove_client.py'
sys.path.insert(0, str(ROOT / 'tests'))
from helpers.foxglove_client import free_port  # noqa: E402


def run(n: int, duration: float, mode: str) -> tuple[float, int]:
    """(ticks/s, messages the client got) of one nominal mission with n agents."""
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        extra, client = [], None
        if mode == 'viewer':
            port = free_port()
            extra = ['--foxglove', str(port)]
            client = subprocess.Popen([sys.executable, str(CLIENT), str(port), '3600'],
                                      stdout=subprocess.PIPE, text=True)
        elif mode == 'no scene':
            extra = ['--marker-rate', '0']
        out = subprocess.run(launcher(nominal_with(tmp, n), duration, run_dir, *extra),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        got = 0
        if client is not None:   # it ends when the server goes away with the mission
            got = sum(json.loads(client.communicate(timeout=60)[0])['counts'].values())
        if out.returncode != 0:
            raise RuntimeError(out.stdout[-3000:])
        s = json.loads((run_dir / 'summary.json').read_text())['summary']
        return 100 * s['real_time_factor'], got


def frame_cost(n: int, frames: int = 300) -> tuple[float, int]:
    """(CPU ms, bytes) of one scene frame of the nominal mission with n agents."""
    import time

    import numpy as np

    from swarmlift.world import World
    from swarmlift_ros.scenarios import load_scenario
    from swarmlift_ros.scene import Scene
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(str(nominal_with(tmp, n)))
    w = World(sc)
    scene = Scene(sc, w.engine.tensions(w.x))
    for _ in range(100):
        w.step(np.tile([0.0, 0.0, 30.0], (n, 1)))
    st = w.view
    t0 = time.process_time()
    for i in range(frames):
        data = scene.frame(w.t + 0.03 * i, w.engine.node_positions(w.x), st.r_P, st.R, w.lost,
                           w.tensions, w.applied, np.zeros((n, 3)))
    return (time.process_time() - t0) / frames * 1e3, len(data)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7])
    ap.add_argument('--duration', type=float, default=20.0, help='sim s per run')
    ap.add_argument('--repeats', type=int, default=5)
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    print(f'machine: {machine()}; recorded lock-step nominal missions of {args.duration:g} s '
          f'sim, {args.repeats} alternating repeats')
    print('| n | default, scene 30 Hz (ticks/s) | + Foxglove client (ticks/s) | client / '
          'default (range) | messages to the client | no scene (ticks/s) | no scene / default '
          '(range) |')
    print('|---|---|---|---|---|---|---|')
    for n in args.sizes:
        rates = {m: [] for m in ('default', 'viewer', 'no scene')}
        got = []
        for _ in range(args.repeats):
            for mode in rates:
                rate, msgs = run(n, args.duration, mode)
                rates[mode].append(rate)
                if mode == 'viewer':
                    got.append(msgs)

        def ratio(mode, rates=rates):
            r = [a / b for a, b in zip(rates[mode], rates['default'], strict=True)]
            return f'{statistics.median(r):.3f} ({min(r):.2f}-{max(r):.2f})'
        med = {m: statistics.median(v) for m, v in rates.items()}
        print(f'| {n} | {med["default"]:.0f} | {med["viewer"]:.0f} | {ratio("viewer")} | '
              f'{statistics.median(got):.0f} | {med["no scene"]:.0f} | {ratio("no scene")} |',
              flush=True)
    for n in args.sizes:
        ms, size = frame_cost(n)
        print(f'scene frame, n = {n}: {ms:.2f} ms of CPU, {size} bytes')


if __name__ == '__main__':
    main()
