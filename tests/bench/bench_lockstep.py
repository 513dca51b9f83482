"""Lock-step benchmark: the real-time factor of the distributed system at 100 Hz control for
n agents, next to the bare middleware ceiling measured in the same run (a hub that sends one
state-sized AgentState to each of n processes and waits for all n replies), and the RSS of the
agent processes.

    scripts/bench_lockstep [--sizes 7 15 30] [--duration S]
"""

import argparse
import json
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

from _mission import ROOT, launcher, nominal_with

from swarmlift import isolation
from swarmlift.procs import ProcessGroup  # noqa: E402


def ceiling(n, rounds=600):
    """Rounds per second of hub -> n echo processes -> hub, state-sized messages."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from payload_msgs.msg import AgentCommand, AgentState, NeighbourState
    from swarmlift import qos
    with ProcessGroup() as procs:
        for k in range(1, n + 1):
            procs.start(f'echo_{k}', [sys.executable, str(ROOT / 'tests/helpers/echo_agent.py'),
                                      str(k)])
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node('hub', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got = set()
        pubs = [node.create_publisher(AgentState, f'/agent_{k}/state', qos.STATE)
                for k in range(1, n + 1)]
        for k in range(1, n + 1):
            node.create_subscription(AgentCommand, f'/agent_{k}/cmd',
                                     lambda m: got.add((m.agent_id, m.tick)), qos.COMMAND)
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() == 0 for p in pubs) or any(
                node.count_publishers(f'/agent_{k}/cmd') == 0 for k in range(1, n + 1)):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('echo processes did not appear')
        template = AgentState()
        template.neighbours = [NeighbourState(), NeighbourState()]
        t0 = None
        for tick in range(rounds + 50):
            if tick == 50:
                t0 = time.perf_counter()
            for k, p in enumerate(pubs, 1):
                template.tick, template.agent_id = tick, k
                p.publish(template)
            while sum(1 for k in range(1, n + 1) if (k, tick) in got) < n:
                ex.spin_once(timeout_sec=1.0)
        rate = rounds / (time.perf_counter() - t0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return rate


def rss_mb(pid):
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS'):
            return int(line.split()[1]) / 1024
    return float('nan')


def system(n, duration, clock_rate=100.0):
    """Run the nominal mission with n agents; return (rtf, max agent RSS MB, final error)."""
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        cmd = launcher(nominal_with(tmp, n), duration, run_dir, '--no-record', '--clock-rate',
                       str(clock_rate))
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        rss = []
        while proc.poll() is None:
            time.sleep(1.0)
            try:
                pids = json.loads((run_dir / 'pids.json').read_text())
                rss += [rss_mb(p) for name, p in pids.items() if name.startswith('agent_')]
            except (OSError, ValueError):
                pass
        out = proc.stdout.read()
        if proc.returncode != 0:
            raise RuntimeError(out)
        s = json.loads((run_dir / 'summary.json').read_text())['summary']
        return s['real_time_factor'], max(rss) if rss else float('nan'), \
            s['final_position_error']


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 15, 30])
    ap.add_argument('--duration', type=float, default=20.0, help='sim s per system run')
    ap.add_argument('--full', action='store_true', help='n = 30 runs the whole 150 s mission')
    args = ap.parse_args()
    isolation.ensure_isolated()
    cpu = next((ln.split(':', 1)[1].strip() for ln in
                pathlib.Path('/proc/cpuinfo').read_text().splitlines()
                if ln.startswith('model name')), platform.processor())
    import os
    print(f'machine: {cpu}, {os.cpu_count()} cores; python {platform.python_version()}; '
          f'Fast DDS UDPv4 on loopback; control 100 Hz; system runs {args.duration} s sim')
    print('| n | middleware ceiling (rounds/s) | system ticks/s, /clock 100 Hz | share of '
          'ceiling | system ticks/s, /clock 10 Hz | share of ceiling | max agent RSS (MB) |')
    print('|---|---|---|---|---|---|---|')
    for n in args.sizes:
        c = ceiling(n)
        dur = 150.0 if (args.full and n == max(args.sizes)) else args.duration
        rtf, rss, err = system(n, args.duration)
        rtf10, rss10, err10 = system(n, dur, clock_rate=10.0)
        extra = f' (150 s mission at 10 Hz clock: final error {err10:.2f} m)' \
            if dur == 150.0 else ''
        print(f'| {n} | {c:.0f} | {100 * rtf:.0f} | {100 * rtf / c:.2f} | {100 * rtf10:.0f} | '
              f'{100 * rtf10 / c:.2f} | {max(rss, rss10):.0f} |{extra}', flush=True)


if __name__ == '__main__':
    main()
