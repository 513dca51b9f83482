"""rosnet: one local ROS network that outlives a command, for nodes started by hand.

    scripts/rosnet up        one loopback-only network namespace (with a /dev/shm and a
                             domain id of its own), held by a small process until `down`
    scripts/rosnet status    its processes, ROS nodes and topics
    scripts/rosnet shell [CMD ...]
                             a shell (or CMD) inside it, with the workspace sourced
    scripts/rosnet down      stops every process in it (SIGINT, then SIGTERM, then SIGKILL),
                             then the holder: the namespace, its mounts and its shared memory go

`up` also makes the network's secret (``auth.key``, mode 600): the sim and agents started in
it seal their traffic with it (swarmlift_sandbox.auth), and `shell` names it in
``$SWARMLIFT_AUTH_KEY`` for a user's own node.

While a network is up, every script of the repository joins it instead of making a namespace
of its own (``isolation.ensure_isolated``), so a sim, agents and a recorder started in separate
terminals see each other and nobody else; the benchmarks, the chaos test and the test suite
always make their own. The isolation rules are those of ``swarmlift_sandbox.isolation``: only a
loopback interface, Fast DDS on loopback UDP, a domain id of its own.

The network's record is ``rosnet.json`` in ``$SWARMLIFT_ROSNET`` (default
``/tmp/swarmlift-rosnet-<uid>``); a record whose holder is gone (its PID no longer in the
recorded namespace) counts as no network. This module does not import rclpy.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import shlex
import signal
import subprocess
import sys
import time

from swarmlift.files import json_text, write_atomic
from swarmlift_sandbox import auth, isolation
from swarmlift_sandbox.children import running

KEY_ENV = 'SWARMLIFT_AUTH_KEY'   # set in `shell`: the key file a user's own node seals with
UP_TIMEOUT = 10.0     # wall s for the holder to write its record
# wall s after SIGINT, SIGTERM and SIGKILL of the members (after SIGINT a recorder drains
# and finishes its bag within its own 15 s deadline)
STOP_WAIT = (20.0, 5.0, 5.0)


def home() -> pathlib.Path:
    """Return the folder of the local network's record ($SWARMLIFT_ROSNET or /tmp)."""
    return isolation.network_home()


def record_path() -> pathlib.Path:
    """Return the path of the record of the network that is up."""
    return isolation.network_record_path()


def key_path() -> pathlib.Path:
    """Return the path of the network's secret, made by `up` and gone with `down`."""
    return home() / 'auth.key'


def network_key() -> str:
    """Return the key file the nodes of the network that is up seal with ('' when none is)."""
    return str(key_path()) if current() is not None and key_path().exists() else ''


@dataclasses.dataclass(frozen=True)
class Network:
    """A local ROS network that is up: its holder, namespaces and ROS environment."""

    pid: int                 # the holder
    namespaces: dict         # its net and mnt namespaces (isolation.namespaces)
    ros: dict                # the ROS environment of every process in it (isolation.ros_env)
    started: float

    @property
    def domain_id(self) -> int:
        """Return the network's ROS domain id."""
        return int(self.ros['ROS_DOMAIN_ID'])

    def alive(self) -> bool:
        """Return whether the holder still holds the network's namespace."""
        return isolation.holds_network(self.pid, self.namespaces['net'])

    def members(self) -> list[tuple[int, str]]:
        """Return the processes in this network but its holder: (pid, command line)."""
        out = []
        for entry in pathlib.Path('/proc').iterdir():
            if not entry.name.isdigit() or int(entry.name) in (self.pid, os.getpid()):
                continue
            try:
                if os.readlink(entry / 'ns/net') != self.namespaces['net']:
                    continue
                argv = (entry / 'cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            out.append((int(entry.name), describe(argv)))
        return sorted(out)

    def join(self, argv: list[str]) -> None:
        """Replace this process with ``argv`` run inside the network (no return)."""
        isolation.exec_joined(self.pid, self.ros, argv)


def describe(argv: list[bytes]) -> str:
    """Return a command line as a person reads it (``sim_node.sim_ros ...``).

    ``python -m sim_node.sim_ros ...`` as ``sim_node.sim_ros ...``.
    """
    words = [a.decode(errors='replace') for a in argv if a]
    if len(words) >= 3 and words[1] == '-m':
        words = words[2:]
    return ' '.join(shlex.quote(w) for w in words)[:160]


def current() -> Network | None:
    """Return the network that is up, or None."""
    data = isolation.network_record()
    try:
        return None if data is None else Network(
            int(data['pid']), dict(data['namespaces']), dict(data['ros']), float(data['started']))
    except (ValueError, KeyError, TypeError):
        return None


# --- the commands ------------------------------------------------------------------------------

def up() -> int:
    """Bring a local network up (or say the one that is)."""
    net = current()
    if net is not None:
        print(f'rosnet: already up (domain {net.domain_id}, holder pid {net.pid})')
        return 0
    home().mkdir(parents=True, exist_ok=True)
    record_path().unlink(missing_ok=True)
    env = {k: v for k, v in os.environ.items()
           if k not in (isolation.MARK, isolation.JOINED)}
    log = open(home() / 'holder.log', 'ab')
    # a session of its own: closing the terminal that ran `up` does not take the network down
    holder = subprocess.Popen([sys.executable, '-m', 'swarmlift_sandbox.rosnet', '_hold'],
                              env=env, stdin=subprocess.DEVNULL, stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True)
    log.close()
    deadline = time.monotonic() + UP_TIMEOUT
    while time.monotonic() < deadline:
        net = current()
        if net is not None:
            print(f'rosnet: up: domain {net.domain_id}, loopback only, holder pid {net.pid}.\n'
                  '  Every script of this repository now joins it; '
                  '`scripts/rosnet shell` opens a shell in it, `scripts/rosnet down` ends it.')
            return 0
        if holder.poll() is not None:
            break
        time.sleep(0.05)
    if holder.poll() is None:
        holder.kill()
        holder.wait()
    print(f'rosnet: error: the network did not come up; see {home() / "holder.log"}',
          file=sys.stderr)
    return 1


def _hold() -> int:
    """Hold the network: make the namespace, write the record, wait for SIGTERM."""
    isolation.ensure_isolated(shared=False)
    auth.write_secret(key_path())   # every node started in this network seals with it
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT, signal.SIGHUP})
    record = {'pid': os.getpid(), 'namespaces': isolation.namespaces(),
              'ros': {k: os.environ[k] for k in isolation.ROS_KEYS if k in os.environ},
              'started': time.time()}
    write_atomic(record_path(), json_text(record, indent=1))
    while signal.sigwait({signal.SIGTERM, signal.SIGINT, signal.SIGHUP}) == signal.SIGHUP:
        pass
    record_path().unlink(missing_ok=True)
    key_path().unlink(missing_ok=True)
    return 0


def _wait_gone(pids: list[int], seconds: float) -> list[int]:
    deadline = time.monotonic() + seconds
    while True:
        left = [p for p in pids if running(p)]
        if not left or time.monotonic() >= deadline:
            return left
        time.sleep(0.05)


def down() -> int:
    """Stop everything in the network, then the network."""
    net = current()
    if net is None:
        print('rosnet: no network is up')
        return 0
    members = net.members()
    for pid, what in members:
        print(f'rosnet: stopping {pid} {what}')
    left = [p for p, _ in members]
    for sig, wait in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), STOP_WAIT,
                         strict=True):
        if not left:
            break
        if sig != signal.SIGINT:
            print(f'rosnet: {len(left)} still running: {signal.Signals(sig).name} to '
                  f'{" ".join(map(str, left))}')
        for pid in left:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        left = _wait_gone(left, wait)
    os.kill(net.pid, signal.SIGTERM)
    gone = not _wait_gone([net.pid], 5.0)
    late = net.members() if gone else []
    if not gone or late or left:
        print(f'rosnet: error: not everything ended (holder {"gone" if gone else "alive"}, '
              f'left {left + [p for p, _ in late]})', file=sys.stderr)
        return 1
    record_path().unlink(missing_ok=True)
    key_path().unlink(missing_ok=True)
    (home() / 'holder.log').unlink(missing_ok=True)   # kept only when something did not end
    print(f'rosnet: down (domain {net.domain_id}): {len(members)} processes stopped')
    return 0


def status() -> int:
    """Print the network's processes, ROS nodes and topics."""
    net = current()
    if net is None:
        print('rosnet: no network is up (scripts make a namespace of their own); '
              '`scripts/rosnet up` starts one')
        return 3
    print(f'rosnet: up since {time.strftime("%H:%M:%S", time.localtime(net.started))}, '
          f'domain {net.domain_id}, holder pid {net.pid}, {net.namespaces["net"]}')
    members = net.members()
    print(f'processes ({len(members)}):')
    for pid, what in members:
        print(f'  {pid:8d}  {what}')
    sys.stdout.flush()
    env = {k: v for k, v in os.environ.items() if k != isolation.MARK}
    return subprocess.run([sys.executable, '-m', 'swarmlift_ros.graph'], env=env).returncode


def shell(argv: list[str]) -> int:
    """Run a shell, or ``argv``, inside the network with the workspace sourced."""
    net = current()
    if net is None:
        print('rosnet: error: no network is up; `scripts/rosnet up` first', file=sys.stderr)
        return 2
    if not argv:
        rc = home() / 'shellrc'
        rc.write_text(
            '[ -f ~/.bashrc ] && source ~/.bashrc\n'
            f'export PATH={shlex.quote(os.environ.get("PATH", ""))}\n'
            f'export {KEY_ENV}={shlex.quote(network_key())}\n'
            f'PS1="(rosnet {net.domain_id}) ${{PS1:-\\$ }}"\n')
        argv = [os.environ.get('SHELL_FOR_ROSNET', 'bash'), '--rcfile', str(rc), '-i']
    os.environ[KEY_ENV] = network_key()
    net.join(argv)
    return 0  # not reached


def main(argv: list[str] | None = None) -> int:
    """Run the rosnet command: up, down, status or shell."""
    ap = argparse.ArgumentParser(prog='rosnet', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    sub.add_parser('up', help='start the network')
    sub.add_parser('down', help='stop every process in it, then the network')
    sub.add_parser('status', help='its processes, nodes and topics (exit 3 when down)')
    sh = sub.add_parser('shell', help='a shell, or CMD, inside it')
    sh.add_argument('command', nargs=argparse.REMAINDER, help='run this instead of a shell')
    sub.add_parser('_hold', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.cmd == 'shell':
        return shell(args.command[1:] if args.command[:1] == ['--'] else args.command)
    return {'up': up, 'down': down, 'status': status, '_hold': _hold}[args.cmd]()


if __name__ == '__main__':
    sys.exit(main())
