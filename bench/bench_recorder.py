"""Recorder benchmark: throughput and loss of the recorder during lock-step missions.

    scripts/bench_recorder [--sizes 7 30] [--duration S] [--compression none zstd] [--load]
                           [--repeat K]

For each n, with and without zstd: messages recorded per wall second, MB per sim minute, the
recorder's CPU per message (its own last line: time.process_time over messages written), and
loss: how many of the messages the sim and agents sent (one state and one command per agent
and tick, one /payload/state per tick, /clock at 10 Hz) are missing from the bag. With
``--load`` every row is measured again with the machine busy: two CPU hogs (busy loops)
started in this benchmark's own session, so the scheduler does not shield the mission.
"""

import argparse
import json
import pathlib
import re
import subprocess
import tempfile

from _mission import cpu_hogs, launcher, machine, nominal_with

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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 30])
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--compression', nargs='+', choices=['none', 'zstd'],
                    default=['none', 'zstd'])
    ap.add_argument('--load', action='store_true', help='also with two CPU hogs running')
    ap.add_argument('--repeat', type=int, default=1, help='measure every row this many times')
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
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
