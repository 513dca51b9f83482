"""Recorder benchmark: throughput and loss of the recorder during lock-step missions.

    scripts/bench_recorder [--sizes 7 30] [--duration S] [--compression none zstd] [--load]
                           [--repeat K]
    scripts/bench_recorder --restarts K [--sizes 7] [--load] [--beside M]

For each n, with and without zstd: messages recorded per wall second, MB per sim minute, the
recorder's CPU per message (its own last line: time.process_time over messages written), and
loss: how many of the messages the sim and agents sent (one state and one command per agent
and tick, one /payload/state per tick, /clock at 10 Hz) are missing from the bag. With
``--load`` every row is measured again with the machine busy: two CPU hogs (busy loops)
started in this benchmark's own session, so the scheduler does not shield the mission.

With ``--restarts K``: a mission flies at 1.5 times real time, recorded, and its recorder is
SIGKILLed and started again through the launcher K times, as scripts/chaos does; for each
restart, the wall s until the launcher says the new bag has the sim, and the CPU s the new
recorder used by then. ``--beside M`` flies M more missions of the same n in the same
session meanwhile (the chaos test's two at a time is ``--beside 1``).
"""

import argparse
import contextlib
import json
import os
import pathlib
import re
import signal
import subprocess
import tempfile
import time

from _mission import cpu_hogs, launcher, machine, nominal_with, proc_cpu

from swarmlift_sandbox import isolation


def run(n, duration, zstd):
    from mcap.reader import make_reader
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        cmd = launcher(nominal_with(tmp, n), duration, run_dir, '--clock-rate', '10',
                       *([] if zstd else ['--no-compress']))
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(res.stdout[-2000:] + res.stderr[-2000:])
        summary = json.loads((run_dir / 'summary.json').read_text())['summary']
        bag = run_dir / 'run.mcap'
        with open(bag, 'rb') as f:
            stats = make_reader(f).get_summary()
        counts = {stats.channels[c].topic: k
                  for c, k in stats.statistics.channel_message_counts.items()}
        ticks = int(round(duration * 100))
        expected = {'/payload/state': ticks + 1, '/clock': ticks // 10 + 1}
        for k in range(1, n + 1):
            expected[f'/agent_{k}/state'] = ticks + 1   # every tick and the final one
            expected[f'/agent_{k}/cmd'] = ticks + 1     # every one answered
        short = {t: want - counts.get(t, 0) for t, want in expected.items()
                 if counts.get(t, 0) < want}
        if short:
            print(f'n = {n}, zstd {zstd}: missing per topic {short}; ticks missing: '
                  f'{missing_ticks(bag, short, ticks)}', flush=True)
        missing = sum(short.values())
        total = sum(counts.values())
        wall = duration / summary['real_time_factor']
        found = re.search(r'\((\d+) us per message\)', (run_dir / 'recorder.log').read_text())
        cpu = int(found.group(1)) if found else float('nan')
        return total / wall, bag.stat().st_size / 1e6 / (duration / 60), missing, \
            sum(expected.values()), cpu


def missing_ticks(bag: pathlib.Path, topics, ticks: int) -> dict[str, str]:
    """Which ticks (stamp x 100) of each short topic are not in the bag, as ranges."""
    from mcap.reader import make_reader

    from swarmlift_ros.msgtypes import leading_stamp
    seen = {t: set() for t in topics}
    with open(bag, 'rb') as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(topics)):
            seen[channel.topic].add(round(leading_stamp(message.data) * 100))
    out = {}
    for topic, got in seen.items():
        step = 10 if topic == '/clock' else 1
        gone = [k for k in range(0, ticks + 1, step) if k not in got]
        ranges, start = [], None
        for i, k in enumerate(gone):
            start = k if start is None else start
            if i + 1 == len(gone) or gone[i + 1] != k + step:
                ranges.append(f'{start}' if start == k else f'{start}-{k}')
                start = None
        out[topic] = ','.join(ranges)
    return out


@contextlib.contextmanager
def missions(count: int, n: int, tmp: str, record: bool):
    """``count`` missions of n agents at 1.5 times real time while the block runs; yield the
    run folders (their launchers SIGINTed and waited for at the end)."""
    pathlib.Path(tmp).mkdir(exist_ok=True)
    runs = [pathlib.Path(tmp) / f'run{i}' for i in range(count)]
    procs = [subprocess.Popen(launcher(nominal_with(tmp, n), 600.0, run, '--max-speed', '1.5',
                                       *([] if record else ['--no-record'])),
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
             for run in runs]
    try:
        yield runs
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def until(pred, timeout: float) -> bool:
    """Poll ``pred`` every 20 ms for at most ``timeout`` s; return whether it came true."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def restarts(n: int, count: int, loaded: bool, beside: int):
    """Time ``count`` SIGKILL-and-restarts of a mission's recorder (its doc, ``--restarts``)."""
    from swarmlift_sandbox.runfolder import RunFolder
    with tempfile.TemporaryDirectory() as tmp, cpu_hogs(2 if loaded else 0), \
            missions(beside, n, tmp + '/beside', record=False) if beside else \
            contextlib.nullcontext(), missions(1, n, tmp, record=True) as (run,):
        folder = RunFolder(run)
        if not until(lambda: folder.status().get('sim_time', 0.0) > 2.0, 120):
            raise RuntimeError(f'the mission did not fly: {run}')
        out, pid = [], (folder.pids() or {})['recorder']
        for _ in range(count):
            os.killpg(pid, signal.SIGKILL)
            pid, t0 = None, time.monotonic()
            while pid is None:   # asked again while the launcher has not seen the kill yet
                reply = folder.request_start('recorder')
                if not until(reply.exists, 30):
                    raise RuntimeError('the launcher did not answer the start request')
                answer = json.loads(reply.read_text())
                if not answer['ok'] and time.monotonic() > t0 + 10:
                    raise RuntimeError(f'the launcher started no recorder: {answer["message"]}')
                pid = answer['pid']
            reached = until(lambda pid=pid: folder.recorder_reach(pid) >= 0, 60)
            wall, cpu = time.monotonic() - t0, proc_cpu([pid])
            out.append((wall if reached else float('inf'), cpu))
            time.sleep(2.0)   # its bag grows before the next kill
        return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 30])
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--compression', nargs='+', choices=['none', 'zstd'],
                    default=['none', 'zstd'])
    ap.add_argument('--load', action='store_true', help='also with two CPU hogs running')
    ap.add_argument('--repeat', type=int, default=1, help='measure every row this many times')
    ap.add_argument('--restarts', type=int, default=0,
                    help='time this many SIGKILL-and-restarts of the recorder instead')
    ap.add_argument('--beside', type=int, default=0,
                    help='with --restarts: missions flown beside the measured one')
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    if args.restarts:
        print(f'machine: {machine()}; the recorder of a mission at 1.5x real time SIGKILLed and '
              f'started again {args.restarts} times, {args.beside} missions beside')
        print('| n | machine | wall s to the sim (each restart) | its CPU s by then |')
        print('|---|---|---|---|')
        for n in args.sizes:
            for loaded in (False, True) if args.load else (False,):
                got = restarts(n, args.restarts, loaded, args.beside)
                print(f'| {n} | {"2 CPU hogs" if loaded else "idle"} | '
                      f'{" ".join(f"{w:.1f}" for w, _ in got)} | '
                      f'{" ".join(f"{c:.2f}" for _, c in got)} |', flush=True)
        return
    print(f'machine: {machine()}; lock-step missions of {args.duration} s sim')
    print('| n | compression | machine | messages/s recorded | MB per sim minute | '
          'recorder CPU per message (us) | messages lost |')
    print('|---|---|---|---|---|---|---|')
    for n in args.sizes:
        for zstd in [c == 'zstd' for c in args.compression]:
            for loaded in [x for x in ((False, True) if args.load else (False,))
                           for _ in range(args.repeat)]:
                with cpu_hogs(2 if loaded else 0):
                    rate, mb, missing, expected, cpu = run(n, args.duration, zstd)
                print(f'| {n} | {"zstd" if zstd else "none"} | '
                      f'{"2 CPU hogs" if loaded else "idle"} | {rate:.0f} | {mb:.1f} | '
                      f'{cpu:.0f} | {missing} of {expected} |', flush=True)


if __name__ == '__main__':
    main()
