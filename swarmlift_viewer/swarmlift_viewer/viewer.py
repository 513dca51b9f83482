"""Serve a running mission (or a replay) live over the Foxglove WebSocket protocol.

Foxglove or Lichtblick connects to ``ws://localhost:PORT`` while every ROS process stays
inside its network namespace.

Two processes, joined by a Unix socket (a file: it reaches across network namespaces, and
nothing else does):

- the **server** (``serve``), started by ``run_mission --foxglove`` or ``replay --foxglove``
  before they isolate themselves, so it stays on the machine's own loopback. It is no ROS
  process (it does not import rclpy): a foxglove-sdk WebSocket server on 127.0.0.1 only, which
  advertises each topic the relay forwards (CDR, with its ros2msg schema, as a bag has it) and
  logs every message it is given. It ends on SIGINT/SIGTERM (its starter's at the end), or
  when the process that started it is gone.
- the **forwarder** inside the mission's namespace: the recorder, which has every message
  already (``recorder --viewer-socket``); without a recorder (``--no-record``) a relay node
  (``swarmlift_viewer.relay``) that subscribes raw to the observer topics (best effort, so
  that the sim never waits for it); ``replay`` itself for a replay. Only the observer topics
  go (``TOPICS``), not the per-tick agent topics, and a forwarder never waits for the server
  (``Forwarder``).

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
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

from swarmlift_ros import topics

SOCKET_ENV = 'SWARMLIFT_VIEWER_SOCKET'
PID_ENV = 'SWARMLIFT_VIEWER_PID'
DEFAULT_PORT = 8765   # Foxglove's default for a WebSocket connection
SERVER_EXIT = 5.0     # wall s the server has to end once told to
PENDING_MAX = 4 << 20  # bytes a forwarder holds for a server that is slow to take them
# a live mission's topics go to the viewer at most this often (messages per wall second per
# topic): a lock-step run at several times real time sends far more than a screen shows, and
# every message costs the two cores the swarm runs on (scripts/bench_viewer); the bag keeps all
LIVE_RATE = 30.0
EVERY_ONE = ('/sim/events', '/mission', '/mission/goals', '/diagnostics')   # sparse: never thinned
ADVERTISE, MESSAGE = 0, 1
_FRAME = struct.Struct('<BI')
_MSG = struct.Struct('<Iq')
READY_TIMEOUT = 20.0   # wall s for the server to listen before its starter gives up
# what the relay forwards: the bag's observer topics (the per-tick agent topics stay out)
TOPICS = topics.OBSERVERS


class ViewerError(RuntimeError):
    """The viewer's server could not start (a port in use, foxglove-sdk missing)."""


class _Stop(Exception):
    """SIGINT or SIGTERM to the server."""


def _stop(signum, frame):
    raise _Stop


class Forwarder:
    """Send a mission's messages to the viewer's socket, never blocking the caller.

    The sending end of the socket: channels advertised, then messages (the recorder's, the
    relay's, or replay's own). It never blocks its caller: what the server has not taken yet
    waits in a buffer of at most PENDING_MAX bytes, and a message that finds it full is dropped
    (counted); a server that went away ends the forwarding, not the caller.
    """

    def __init__(self, socket_path: str, max_rate: float = 0.0) -> None:
        """Make a forwarder that sends each topic at most ``max_rate`` times a wall second.

        ``max_rate``: at most this many messages per wall second of each topic but the
        sparse ones (``EVERY_ONE``); 0: every message.
        """
        self.min_gap = 1.0 / max_rate if max_rate > 0 else 0.0
        self.due: dict[int, float] = {}
        self.whole: set[int] = set()
        self.thinned = 0
        self.conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self.conn.connect(socket_path)
        except OSError as exc:
            raise ViewerError(f'no viewer server at {socket_path}: {exc}') from None
        self.conn.setblocking(False)
        self.ids: dict[str, int] = {}
        self.pending = bytearray()
        self.sent = self.dropped = 0
        self.alive = True

    def _send(self, kind: int, body: bytes, must: bool = False) -> bool:
        if not self.alive:
            return False
        if not must and len(self.pending) > PENDING_MAX:
            self.dropped += 1
            return False
        self.pending += _FRAME.pack(kind, len(body))
        self.pending += body
        self.flush()
        return self.alive

    def flush(self) -> None:
        """Hand the server what it takes without waiting."""
        try:
            while self.pending:
                n = self.conn.send(self.pending)
                del self.pending[:n]
        except BlockingIOError:
            pass
        except OSError:   # the server is gone (BrokenPipe, ConnectionReset)
            self.alive = False
            self.pending.clear()

    def advertise(self, topic: str, type_name: str, schema: str) -> int:
        """Advertise a channel once; return its id."""
        cid = self.ids.setdefault(topic, len(self.ids))
        if topic in EVERY_ONE:
            self.whole.add(cid)
        self._send(ADVERTISE, json.dumps({'id': cid, 'topic': topic, 'type': type_name,
                                          'schema': schema}, allow_nan=False).encode(), must=True)
        return cid

    def send(self, cid: int, log_ns: int, data: bytes) -> None:
        """Send one message of a channel, thinned to the rate; dropped when the buffer is full."""
        if self.min_gap and cid not in self.whole:
            # each topic's messages due min_gap apart, a late one catching up at most one gap
            now = time.monotonic()
            due = self.due.get(cid)
            if due is not None and now < due:
                self.thinned += 1
                return
            self.due[cid] = now + self.min_gap if due is None else \
                max(due + self.min_gap, now - self.min_gap)
        if self._send(MESSAGE, _MSG.pack(cid, log_ns) + data):
            self.sent += 1

    def close(self, timeout: float = 2.0) -> None:
        """Hand over what is still buffered (at most ``timeout`` s), then hang up."""
        if self.alive and self.pending:
            try:
                self.conn.settimeout(timeout)
                self.conn.sendall(self.pending)
            except OSError:
                pass
        self.conn.close()
        self.alive = False


# --- the server (no rclpy) ----------------------------------------------------------------------

def start_server(port: int) -> subprocess.Popen:
    """Start the server on 127.0.0.1:``port`` before the caller isolates itself.

    Returns once it listens, with its socket's path in ``os.environ[SOCKET_ENV]`` (for the
    forwarder, which the caller starts inside the namespace; the socket's folder is the caller's
    alone, mode 700). ViewerError if it does not come up.
    """
    folder = pathlib.Path(tempfile.mkdtemp(prefix='swarmlift-viewer-'))
    path = folder / 'relay.sock'
    proc = subprocess.Popen([sys.executable, '-m', 'swarmlift_viewer.viewer', 'serve',
                             '--socket', str(path), '--port', str(port),
                             '--parent', str(os.getpid())])
    deadline = time.monotonic() + READY_TIMEOUT
    while not path.exists():
        problem = None
        if proc.poll() is not None:
            problem = f'the Foxglove server did not start (exit {proc.returncode}; see above)'
        elif time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            problem = f'the Foxglove server did not listen within {READY_TIMEOUT:g} s'
        if problem:
            shutil.rmtree(folder, ignore_errors=True)
            raise ViewerError(problem)
        time.sleep(0.05)
    os.environ[SOCKET_ENV] = str(path)
    os.environ[PID_ENV] = str(proc.pid)
    return proc


def wait_server() -> None:
    """End the server the caller started, SIGKILLing it if it lingers.

    At the caller's end (its forwarders gone): end the server it started before isolating
    itself (still this process's child) with SIGTERM, and SIGKILL it if it lingers.
    """
    pid = int(os.environ.pop(PID_ENV, 0) or 0)
    if not pid:
        return
    for sig, wait in ((signal.SIGTERM, SERVER_EXIT), (signal.SIGKILL, 2.0)):
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                return
            if done:
                return
            time.sleep(0.05)


def _take(buf: bytearray, ids: dict, channels: dict, new_channel) -> tuple[int, int]:
    """Log every whole frame of ``buf`` on its channel; return how many, and the newest /clock.

    An advertisement maps a forwarder's channel id to the server's channel of that topic
    (made once by ``new_channel``); what is left of ``buf`` is a frame not yet whole.
    """
    n, at, newest = 0, 0, 0
    while len(buf) - at >= _FRAME.size:
        kind, length = _FRAME.unpack_from(buf, at)
        if len(buf) - at - _FRAME.size < length:
            break
        body = bytes(buf[at + _FRAME.size:at + _FRAME.size + length])
        at += _FRAME.size + length
        if kind == ADVERTISE:
            ad = json.loads(body)
            if ad['topic'] not in channels:
                channels[ad['topic']] = new_channel(ad)
            ids[ad['id']] = channels[ad['topic']]
        elif kind == MESSAGE:
            cid, log_ns = _MSG.unpack_from(body)
            if cid in ids:
                ids[cid].log(body[_MSG.size:], log_time=log_ns)
                n += 1
                if ids[cid] is channels.get('/clock'):   # the sim's own clock, nothing else's
                    newest = max(newest, log_ns)
    del buf[:at]
    return n, newest


def serve(socket_path: str, port: int, parent: int = 0) -> int:
    """Serve forwarders' messages until SIGINT/SIGTERM or the starter is gone.

    It takes any number of forwarders, one after the other or at once (a killed recorder's
    successor connects again); channels are by topic.
    """
    import foxglove  # the SDK only in the server: the forwarders' processes do without it
    from foxglove.websocket import Capability
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)
    try:
        # the server's time is the sim time the messages are logged at: without it the app's
        # clock is the wall clock, far from every message
        server = foxglove.start_server(name='swarmlift', host='127.0.0.1', port=port,
                                       capabilities=[Capability.Time])
    except Exception as exc:  # noqa: BLE001 - the SDK's error for a port in use
        print(f'viewer: error: cannot serve on 127.0.0.1:{port}: {exc}', file=sys.stderr)
        return 2
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(socket_path)
    listener.listen(4)
    print(f'viewer: Foxglove WebSocket server on ws://127.0.0.1:{port} (open it in Foxglove: '
          'Open connection, Foxglove WebSocket)', file=sys.stderr, flush=True)
    served = _Served()
    try:
        _pump(listener, server, served, parent)
    except _Stop:
        pass
    finally:
        print(f'viewer: served {served.messages} messages on {len(served.channels)} topics',
              file=sys.stderr, flush=True)
        server.stop()
        listener.close()
        pathlib.Path(socket_path).unlink(missing_ok=True)
        try:
            pathlib.Path(socket_path).parent.rmdir()
        except OSError:
            pass
    return 0


@dataclass
class _Served:
    """What the server has served: its channels by topic, and how many messages."""

    channels: dict = field(default_factory=dict)
    messages: int = 0


def _pump(listener: socket.socket, server, served: _Served, parent: int) -> None:
    """Take every forwarder's frames onto the server's channels, counting them in ``served``.

    Runs until the starter ``parent`` is gone, or a signal raises _Stop.
    """
    from foxglove import Channel, Schema
    conns: dict[socket.socket, tuple[bytearray, dict]] = {}
    clock = 0

    def new_channel(ad: dict) -> Channel:
        return Channel(ad['topic'], message_encoding='cdr',
                       schema=Schema(name=ad['type'], encoding='ros2msg',
                                     data=ad['schema'].encode()))

    while not (parent and os.getppid() != parent):
        ready, _, _ = select.select([listener, *conns], [], [], 0.2)
        for sock in ready:
            if sock is listener:
                conns[listener.accept()[0]] = (bytearray(), {})
                continue
            try:
                chunk = sock.recv(1 << 16)
            except ConnectionResetError:
                chunk = b''
            if not chunk:
                conns.pop(sock)
                sock.close()
                continue
            buf, ids = conns[sock]
            buf += chunk
            n, newest = _take(buf, ids, served.channels, new_channel)
            served.messages += n
            if newest > clock:
                clock = newest
                server.broadcast_time(clock)


def relay_argv(socket_path: str) -> list[str]:
    """Return the command line of the relay node (``swarmlift_viewer.relay``: rclpy is there)."""
    return [sys.executable, '-m', 'swarmlift_viewer.relay', '--socket', socket_path]


def main(argv: list[str] | None = None) -> int:
    """Run the viewer's server (``serve``); the relay node is ``swarmlift_viewer.relay``."""
    ap = argparse.ArgumentParser(prog='viewer', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='what', required=True)
    s = sub.add_parser('serve', help='the Foxglove WebSocket server (no ROS)')
    s.add_argument('--socket', required=True)
    s.add_argument('--port', type=int, required=True)
    s.add_argument('--parent', type=int, default=0)
    args = ap.parse_args(argv)
    return serve(args.socket, args.port, args.parent)


if __name__ == '__main__':
    sys.exit(main())
