"""Bag size benchmark: what each topic, and each part of the 3D scene, costs a recorded bag.

    scripts/bench_bag_size [--scenario case1_obstacle] [--duration S]

Records one lock-step mission with the default (zstd) bag and one with ``--no-compress``, and
prints, per topic: messages, MB per sim minute as CDR, and as zstd when that topic is
compressed alone (level 3, as the bag's chunks); then the scene's markers by namespace (their
CDR bytes, each marker serialized alone); and the two bag files' MB per sim minute.
"""

import argparse
import collections
import pathlib
import subprocess
import tempfile

import zstandard
from _mission import ROOT, machine

from swarmlift_sandbox import isolation


def record(scenario: str, duration: float, run_dir: pathlib.Path, *extra: str) -> pathlib.Path:
    cmd = [str(ROOT / 'scripts' / 'run_mission'), scenario, '--duration', str(duration),
           '--run-dir', str(run_dir), '--quiet', *extra]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stdout[-2000:] + res.stderr[-2000:])
    return run_dir / 'run.mcap'


def per_topic(bag: pathlib.Path) -> tuple[dict, dict]:
    """({topic group: [messages, CDR bytes, zstd bytes]}, {marker namespace: CDR bytes})."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray
    data = collections.defaultdict(bytearray)
    counts = collections.Counter()
    namespaces = collections.Counter()
    with open(bag, 'rb') as f:
        for _, channel, message in make_reader(f).iter_messages():
            topic = channel.topic
            group = f'/agent_*/{topic.rsplit("/", 1)[1]}' if topic.startswith('/agent_') \
                else topic
            data[group] += message.data
            counts[group] += 1
            if topic == '/swarm/markers':
                for marker in deserialize_message(message.data, MarkerArray).markers:
                    namespaces[marker.ns] += len(serialize_message(marker))
    zstd = zstandard.ZstdCompressor(level=3)
    return ({g: [counts[g], len(b), len(zstd.compress(bytes(b)))] for g, b in data.items()},
            dict(namespaces))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='case1_obstacle')
    ap.add_argument('--duration', type=float, default=30.0)
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    minutes = args.duration / 60
    print(f'machine: {machine()}; {args.scenario}, {args.duration:g} s sim, lock-step')
    with tempfile.TemporaryDirectory() as tmp:
        packed = record(args.scenario, args.duration, pathlib.Path(tmp) / 'zstd')
        plain = record(args.scenario, args.duration, pathlib.Path(tmp) / 'none',
                       '--no-compress')
        topics, namespaces = per_topic(plain)
        print('| topic | messages | MB per sim minute (CDR) | MB per sim minute (zstd alone) |')
        print('|---|---|---|---|')
        for group, (n, raw, z) in sorted(topics.items(), key=lambda kv: -kv[1][2]):
            print(f'| {group} | {n} | {raw / 1e6 / minutes:.2f} | {z / 1e6 / minutes:.2f} |')
        total = sum(namespaces.values())
        print('\n| scene namespace | share of /swarm/markers (CDR) |')
        print('|---|---|')
        for ns, size in sorted(namespaces.items(), key=lambda kv: -kv[1]):
            print(f'| {ns} | {100 * size / total:.0f} % |')
        print(f'\nbag files: {packed.stat().st_size / 1e6 / minutes:.1f} MB per sim minute with '
              f'zstd (the default), {plain.stat().st_size / 1e6 / minutes:.1f} with '
              '--no-compress')


if __name__ == '__main__':
    main()
