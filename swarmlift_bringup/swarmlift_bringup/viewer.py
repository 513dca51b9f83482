"""The live viewer: a running mission (or a replay) served over the Foxglove WebSocket protocol,
so that Foxglove or Lichtblick connects to ``ws://localhost:PORT`` while every ROS process
stays inside its network namespace.

Two processes, joined by a Unix socket (a file: it reaches across network namespaces, and
nothing else does):

- the **server** (``serve``), started by ``run_mission --foxglove`` or ``replay --foxglove``
  before they isolate themselves, so it stays on the machine's own loopback. It is no ROS
  process (it does not import rclpy): a foxglove-sdk WebSocket server on 127.0.0.1 only, which
  advertises each topic the relay forwards (CDR, with its ros2msg schema, as a bag has it) and
  logs every message it is given. It ends when the relay hangs up, on SIGINT/SIGTERM, or when
  the process that started it is gone.
- the **relay** (``relay``), a ROS node inside the mission's namespace, started by the
  launcher: it subscribes raw to the observer topics (best effort, so that the sim never waits
  for it; not the per-tick agent topics) and writes each message to the socket.

Frames on the socket: ``<B I`` (kind, length), then the body; kind 0 advertises a channel
(JSON: id, topic, type, schema), kind 1 is a message (``<I q``: channel id, log time ns, then
the CDR bytes). Log time is the message's own stamp where its type has one (as in the bags).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time

SOCKET_ENV = 'SWARMLIFT_VIEWER_SOCKET'
PID_ENV = 'SWARMLIFT_VIEWER_PID'
DEFAULT_PORT = 8765   # Foxglove's default for a WebSocket connection
SERVER_EXIT = 5.0     # wall s the server has to end once its relay is gone
ADVERTISE, MESSAGE = 0, 1
_FRAME = struct.Struct('<BI')
_MSG = struct.Struct('<Iq')
READY_TIMEOUT = 20.0   # wall s for the server to listen before its starter gives up
# what the relay forwards (the bag's observer topics; the per-tick agent topics stay out)
TOPICS = {
    '/swarm/markers': 'visualization_msgs/msg/MarkerArray',
    '/payload/state': 'payload_msgs/msg/PayloadState',
    '/sim/events': 'payload_msgs/msg/SimEvent',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/mission': 'payload_msgs/msg/Mission',
    '/clock': 'rosgraph_msgs/msg/Clock',
}


class ViewerError(RuntimeError):
    """The viewer's server could not start (a port in use, foxglove-sdk missing)."""


class _Stop(Exception):
    """SIGINT or SIGTERM to the server."""


def _stop(signum, frame):
    raise _Stop


class Forwarder:
    """The sending end of the socket: channels advertised, then messages (the relay's, or
    replay's own)."""

    def __init__(self, socket_path: str) -> None:
        self.conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self.conn.connect(socket_path)
        except OSError as exc:
            raise ViewerError(f'no viewer server at {socket_path}: {exc}') from None
        self.ids: dict[str, int] = {}
        self.sent = 0

    def _send(self, kind: int, body: bytes) -> None:
        self.conn.sendall(_FRAME.pack(kind, len(body)) + body)

    def advertise(self, topic: str, type_name: str, schema: str) -> int:
        cid = self.ids.setdefault(topic, len(self.ids))
        self._send(ADVERTISE, json.dumps({'id': cid, 'topic': topic, 'type': type_name,
                                          'schema': schema}).encode())
        return cid

    def send(self, cid: int, log_ns: int, data: bytes) -> None:
        self._send(MESSAGE, _MSG.pack(cid, log_ns) + data)
        self.sent += 1

    def close(self) -> None:
        self.conn.close()


# --- the server (no rclpy) ----------------------------------------------------------------------

def start_server(port: int) -> subprocess.Popen:
    """Start the server on 127.0.0.1:``port`` before the caller isolates itself; returns once
    it listens, with its socket's path in ``os.environ[SOCKET_ENV]`` (for the relay, which the
    caller starts inside the namespace). ViewerError if it does not come up."""
    folder = pathlib.Path(tempfile.mkdtemp(prefix='swarmlift-viewer-'))
    path = folder / 'relay.sock'
    proc = subprocess.Popen([sys.executable, '-m', 'swarmlift_bringup.viewer', 'serve',
                             '--socket', str(path), '--port', str(port),
                             '--parent', str(os.getpid())])
    deadline = time.monotonic() + READY_TIMEOUT
    while not path.exists():
        if proc.poll() is not None:
            raise ViewerError(f'the Foxglove server did not start (exit {proc.returncode}; '
                              'see above)')
        if time.monotonic() > deadline:
            proc.kill()
            raise ViewerError(f'the Foxglove server did not listen within {READY_TIMEOUT:g} s')
        time.sleep(0.05)
    os.environ[SOCKET_ENV] = str(path)
    os.environ[PID_ENV] = str(proc.pid)
    return proc


def wait_server() -> None:
    """At the caller's end (its relay stopped): reap the server it started before isolating
    itself (it is still this process's child), SIGTERM and then SIGKILL it if it lingers."""
    pid = int(os.environ.pop(PID_ENV, 0) or 0)
    if not pid:
        return
    deadline = time.monotonic() + SERVER_EXIT
    for sig in (None, signal.SIGTERM, signal.SIGKILL):
        if sig is not None:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                return
            deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                return
            if done:
                return
            time.sleep(0.05)


def _read_exact(conn: socket.socket, n: int) -> bytes | None:
    buf = bytearray()
    while len(buf) < n:
        chunk = conn.recv(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)


def serve(socket_path: str, port: int, parent: int = 0) -> int:
    import foxglove
    from foxglove import Channel, Schema
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)
    try:
        server = foxglove.start_server(name='swarmlift', host='127.0.0.1', port=port)
    except Exception as exc:  # noqa: BLE001 - the SDK's error for a port in use
        print(f'viewer: error: cannot serve on 127.0.0.1:{port}: {exc}', file=sys.stderr)
        return 2
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(socket_path)
    listener.listen(1)
    print(f'viewer: Foxglove WebSocket server on ws://127.0.0.1:{port} (open it in Foxglove: '
          'Open connection, Foxglove WebSocket)', file=sys.stderr, flush=True)
    channels: dict[int, Channel] = {}
    forwarded = 0
    try:
        conn = None
        while conn is None:
            if parent and os.getppid() != parent:
                return 0   # whoever started it is gone before its relay came
            ready, _, _ = select.select([listener], [], [], 0.2)
            if ready:
                conn, _ = listener.accept()
        while conn is not None:
            head = _read_exact(conn, _FRAME.size)
            if head is None:
                break   # the relay hung up: the mission is over
            kind, length = _FRAME.unpack(head)
            body = _read_exact(conn, length)
            if body is None:
                break
            if kind == ADVERTISE:
                ad = json.loads(body)
                channels[ad['id']] = Channel(
                    ad['topic'], message_encoding='cdr',
                    schema=Schema(name=ad['type'], encoding='ros2msg',
                                  data=ad['schema'].encode()))
            elif kind == MESSAGE:
                cid, log_ns = _MSG.unpack_from(body)
                channel = channels.get(cid)
                if channel is not None:
                    channel.log(body[_MSG.size:], log_time=log_ns)
                    forwarded += 1
    except (_Stop, ConnectionResetError):
        pass
    finally:
        print(f'viewer: served {forwarded} messages on {len(channels)} topics', file=sys.stderr,
              flush=True)
        server.stop()
        listener.close()
        pathlib.Path(socket_path).unlink(missing_ok=True)
        try:
            pathlib.Path(socket_path).parent.rmdir()
        except OSError:
            pass
    return 0


# --- the relay (a ROS node, inside the namespace) -----------------------------------------------

def relay_argv(socket_path: str) -> list[str]:
    return [sys.executable, '-m', 'swarmlift_bringup.viewer', 'relay', '--socket', socket_path]


def relay(socket_path: str) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from swarmlift_bringup.bag import leading_stamp_ns, schema_text, stamp_offset
    from swarmlift_ros.convert import message_class
    from swarmlift_ros.isolation import require_isolated
    require_isolated('the viewer relay')
    try:
        out = Forwarder(socket_path)
    except ViewerError as exc:
        print(f'viewer relay: error: {exc}', file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node('viewer_relay')

    def forward(cid: int, offset: int | None, data: bytes) -> None:
        log_ns = leading_stamp_ns(data, offset) if offset is not None else 0
        out.send(cid, log_ns if log_ns > 0 else node.get_clock().now().nanoseconds, data)

    for topic, type_name in TOPICS.items():
        cid = out.advertise(topic, type_name, schema_text(type_name))
        latched = topic == '/mission'
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
            reliability=ReliabilityPolicy.RELIABLE if latched else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else
            DurabilityPolicy.VOLATILE)
        offset = stamp_offset(type_name)
        node.create_subscription(
            message_class(type_name), topic,
            lambda data, cid=cid, off=offset: forward(cid, off, data), qos, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError,
            ConnectionResetError):
        pass
    finally:
        print(f'viewer relay: forwarded {out.sent} messages', flush=True)
        out.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='viewer', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='what', required=True)
    s = sub.add_parser('serve', help='the Foxglove WebSocket server (no ROS)')
    s.add_argument('--socket', required=True)
    s.add_argument('--port', type=int, required=True)
    s.add_argument('--parent', type=int, default=0)
    r = sub.add_parser('relay', help='the relay node (inside the namespace)')
    r.add_argument('--socket', required=True)
    args = ap.parse_args(argv)
    if args.what == 'serve':
        return serve(args.socket, args.port, args.parent)
    return relay(args.socket)


if __name__ == '__main__':
    sys.exit(main())
