"""replay: publish a bag's serialized messages again, with their recorded timing and QoS.

    scripts/replay BAG [--rate R] [--topics /a /b] [--loop] [--clock] [--wait S]
                       [--wait-for-subscribers N] [--run-dir DIR] [--foxglove [PORT]]

Messages go out as recorded (raw CDR, ``publish(bytes)``), spaced by their log-time gaps
divided by R. ``/clock`` is republished only with ``--clock`` (then other nodes can run on the
bag's sim time). Before the first message it waits up to ``--wait`` s for a subscriber; with
``--wait-for-subscribers N`` it waits until every topic's publisher has matched N subscribers
(a volatile subscriber gets nothing published before its match), and fails if they are not
there within ``--wait`` s.

Its namespace can be joined: with ``--run-dir DIR`` it writes DIR/env.json as a launcher does,
so that ``scripts/record --join DIR`` records the replay (start the recorder, then the replay
with ``--wait-for-subscribers 1``). With ``--foxglove [PORT]`` it also serves what it publishes
over the Foxglove WebSocket protocol on ws://127.0.0.1:PORT (swarmlift_viewer.viewer), at the
same pace.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from swarmlift.exitcodes import ExitCode
from swarmlift_bags.bag import (
    DamagedBag,
    bag_path,
    open_reader,
    parse_qos,
    reading,
    require_finished,
)
from swarmlift_ros.convert import message_class
from swarmlift_ros.process import settle_after_signal
from swarmlift_sandbox import isolation
from swarmlift_sandbox.isolation import (
    IsolationError,
    ensure_isolated,
    is_isolated,
    require_isolated,
)
from swarmlift_sandbox.runfolder import RunFolder
from swarmlift_viewer import viewer

MATCH_SETTLE = 0.5   # wall s after every subscriber matched, before the first message


def qos_of(profiles: list[dict]) -> QoSProfile:
    """Return the QoS profile of a recorded channel's offered profiles."""
    p = profiles[0] if profiles else {}
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if p.get('history') == 'keep_all' else
        HistoryPolicy.KEEP_LAST, depth=max(int(p.get('depth', 10)), 10),
        reliability=ReliabilityPolicy.BEST_EFFORT if p.get('reliability') == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if p.get('durability') ==
        'transient_local' else DurabilityPolicy.VOLATILE)


def wait_for_subscribers(node, pubs: dict, n: int, timeout: float) -> list[str]:
    """Wait until every publisher matched n subscribers; return the topics still short.

    Wait until every publisher matched n subscribers (n = 0: until any has one, at most
    ``timeout`` s, never an error). Returns the topics still short of n.
    """
    deadline = time.monotonic() + timeout

    def short() -> list[str]:
        if n <= 0:
            return [] if any(p.get_subscription_count() for p in pubs.values()) else list(pubs)
        return sorted(t for t, p in pubs.items() if p.get_subscription_count() < n)

    while short() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    missing = short() if n > 0 else []
    if n > 0 and not missing:
        # the writer's side of a match comes first, and a reader drops what comes before
        # its own side matched: a moment more for it
        end = time.monotonic() + MATCH_SETTLE
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    return missing


def main(argv: list[str] | None = None) -> int:
    """Publish a bag again with its timing and QoS; return the exit code."""
    ap = argparse.ArgumentParser(prog='replay', description=__doc__.splitlines()[0])
    ap.add_argument('--join', metavar='RUN_DIR', help='publish into the network namespace of '
                    'the running mission of this run folder (default: a namespace of its own)')
    ap.add_argument('bag')
    ap.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    ap.add_argument('--topics', nargs='+', help='only these topics')
    ap.add_argument('--loop', action='store_true', help='start over at the end')
    ap.add_argument('--clock', action='store_true', help='republish /clock too')
    ap.add_argument('--wait', type=float, default=3.0, help='s to wait for subscribers')
    ap.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                    help='start only once every topic has N matched subscribers (exit 1 if '
                    'not within --wait s)')
    ap.add_argument('--run-dir', metavar='DIR', help='write DIR/env.json, so that others '
                    "(scripts/record --join DIR) can join the replay's namespace")
    ap.add_argument('--foxglove', nargs='?', type=int, const=viewer.DEFAULT_PORT, metavar='PORT',
                    help='serve the replayed messages over the Foxglove WebSocket protocol on '
                    f'ws://127.0.0.1:PORT (default {viewer.DEFAULT_PORT})')
    args = ap.parse_args(argv)
    if not args.rate > 0:
        print('replay: error: --rate must be > 0', file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        args.bag = bag_path(args.bag)
        require_finished(args.bag)
    except (OSError, ValueError) as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.foxglove is not None and viewer.SOCKET_ENV not in os.environ:
        if args.join:
            print("replay: error: --foxglove and --join: the mission's own --foxglove shows "
                  'what is published into it', file=sys.stderr)
            return ExitCode.BAD_INPUT
        try:   # on the machine's loopback: before this process isolates itself
            viewer.start_server(args.foxglove)
        except viewer.ViewerError as exc:
            print(f'replay: error: --foxglove: {exc}', file=sys.stderr)
            return ExitCode.BAD_INPUT
    if not is_isolated():
        if args.join:
            try:
                RunFolder(args.join).join(sys.orig_argv)
            except IsolationError as exc:
                print(f'replay: error: {exc}', file=sys.stderr)
                return ExitCode.BAD_INPUT
        ensure_isolated()
    require_isolated('replay')
    try:
        with reading(args.bag):
            return _replay(args)
    except DamagedBag as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    finally:
        viewer.wait_server()


def _record_run(run: RunFolder, bag) -> None:
    """Write the replay's environment and PID into its run folder, so that others join it."""
    run.path.mkdir(parents=True, exist_ok=True)
    run.write_env({k: os.environ[k] for k in isolation.ROS_KEYS if k in os.environ} |
                  {'launcher_pid': os.getpid(), 'replay': str(bag),
                   'namespaces': isolation.namespaces()})
    run.write_pids({'replay': os.getpid()})


def _publishers(node, args, out) -> tuple[dict, dict] | None:
    """Create a publisher per replayed topic (and a live-view channel); None after an error."""
    with open(args.bag, 'rb') as f:
        summary = open_reader(f).get_summary()
    in_bag = {ch.topic for ch in summary.channels.values()}
    unknown = sorted(set(args.topics or ()) - in_bag)
    if unknown:
        print(f'replay: error: --topics: {", ".join(unknown)}: not in the bag (it has '
              f'{", ".join(sorted(in_bag))})', file=sys.stderr)
        return None
    pubs, channels = {}, {}
    for ch in summary.channels.values():
        if args.topics and ch.topic not in args.topics:
            continue
        if ch.topic == '/clock' and not args.clock:
            continue
        schema = summary.schemas[ch.schema_id]
        pubs[ch.topic] = node.create_publisher(
            message_class(schema.name), ch.topic,
            qos_of(parse_qos(ch.metadata.get('offered_qos_profiles', ''))))
        if out is not None:
            channels[ch.topic] = out.advertise(ch.topic, schema.name, schema.data.decode())
    return pubs, channels


def _play(args, pubs: dict, channels: dict, out, sent: list[int]) -> None:
    """Publish the bag once at its recorded pace over ``args.rate``; count into ``sent``."""
    with open(args.bag, 'rb') as f:
        reader = open_reader(f)
        t0 = wall0 = None
        for _, channel, message in reader.iter_messages(topics=list(pubs),
                                                        log_time_order=True):
            if t0 is None:
                t0, wall0 = message.log_time, time.monotonic()
            due = wall0 + (message.log_time - t0) * 1e-9 / args.rate
            # in slices: rclpy's handler of a SIGTERM only shuts the context down, so a long
            # gap (a slow --rate) slept whole would ignore it until its end
            while (delay := due - time.monotonic()) > 0:
                time.sleep(min(delay, 0.1))
                if not rclpy.ok():
                    raise KeyboardInterrupt
            try:
                pubs[channel.topic].publish(message.data)
                if out is not None:
                    out.send(channels[channel.topic], message.log_time, message.data)
            except Exception:   # rclpy's Ctrl-C: the context went away under the publish
                if rclpy.ok():
                    raise
                raise KeyboardInterrupt from None
            sent[0] += 1


def _replay(args) -> int:
    """Replay the bag (once, or in a loop) on publishers of its recorded QoS."""
    run = RunFolder(args.run_dir) if args.run_dir else None
    if run is not None:
        _record_run(run, args.bag)
    out = viewer.Forwarder(os.environ[viewer.SOCKET_ENV]) if args.foxglove is not None \
        else None
    rclpy.init()
    node = rclpy.create_node('replay')
    pubs: dict = {}
    sent = [0]
    try:
        made = _publishers(node, args, out)
        if made is None:
            return ExitCode.BAD_INPUT
        pubs, channels = made
        missing = wait_for_subscribers(node, pubs, args.wait_for_subscribers, args.wait)
        if missing:
            print(f'replay: error: after {args.wait:g} s, fewer than {args.wait_for_subscribers}'
                  f' subscribers matched on {", ".join(missing)}', file=sys.stderr)
            return ExitCode.FAILED
        print(f'replay: {args.bag}: {len(pubs)} topics at {args.rate:g} times the recorded '
              'pace', flush=True)
        _play(args, pubs, channels, out, sent)
        while args.loop:
            _play(args, pubs, channels, out, sent)
        # let reliable readers take the tail before the publishers go away
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'replay: published {sent[0]} messages on {len(pubs)} topics')
    except (KeyboardInterrupt, ExternalShutdownException):
        settle_after_signal(node.context)
        print(f'replay: interrupted after {sent[0]} messages', flush=True)
    finally:
        if out is not None:
            out.close()
            print(f'replay: {out.sent} messages to the live view ({out.dropped} dropped: the '
                  f'viewer was slow{"; it went away" if not out.alive and out.sent == 0 else ""})')
        if run is not None:
            run.write_pids({})
        node.destroy_node()
        rclpy.try_shutdown()
    return ExitCode.OK


if __name__ == '__main__':
    sys.exit(main())
