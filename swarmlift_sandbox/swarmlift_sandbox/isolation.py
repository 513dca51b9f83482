"""Keep every ROS process of swarmlift off the network.

DDS discovery multicasts by default. Every ROS process this repository starts runs inside a
private network namespace that holds only a loopback interface, with Fast DDS on loopback UDP
and a domain id of the run's own, so nothing leaves the machine and parallel runs never see
each other.

The namespace comes with a mount namespace of its own whose ``/dev/shm`` is a fresh tmpfs:
whatever a process keeps there (Fast DDS's shared memory, with a user's own profile) a SIGKILL
cannot unlink. When the run's last process ends, the tmpfs goes with the namespace, so nothing of
a run is left in the machine's ``/dev/shm``, however its processes died.

``ensure_isolated(argv)`` re-executes the calling program inside such a namespace
(``unshare --net --mount``, then ``ip link set lo up`` and the tmpfs) unless it already runs in
one; children started from there inherit the namespace. While ``scripts/rosnet up`` holds a
shared one (``swarmlift_sandbox.rosnet``), the scripts join that instead. ``require_isolated()``
is the guard every node calls first. A user who really wants agents on several hosts opts out with
``SWARMLIFT_NETWORK=1`` and sets ``ROS_AUTOMATIC_DISCOVERY_RANGE``/``ROS_STATIC_PEERS``.

Fast DDS runs on loopback UDP only: every process gets a Fast DDS profile
(``FASTRTPS_DEFAULT_PROFILES_FILE``, unless the user set one; ``fastdds_profile``) whose one
transport is UDPv4 bound to 127.0.0.1, and ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``,
so that rmw_fastrtps leaves the transports to that profile. (Its LOCALHOST range, kept for a
user's own profile, adds Fast DDS's shared memory. A shared-memory port outlives a SIGKILLed
process and is taken over by the next process that starts, and a SIGSTOPed listener makes the
other processes' watchdogs regenerate it: a restarted process can then receive nothing. UDP
leaves nothing behind, a dead process's sockets go with it, and on loopback it carries the
lock-step ping-pong as fast: ``scripts/bench_lockstep``'s floor; docs/architecture.md.)

Discovery is by unicast to the loopback ports of participant ids 0 to MAX_PARTICIPANTS - 1 of
the domain. Fast DDS's own initial peers range stops at participant id 31: a participant with a
higher id (the 33rd process of a mission) is never found by the ones it does not contact
first, and waits for ever (a mission of more than 32 agents: tests/system/test_missions.py).

This module does not import rclpy.
"""

from __future__ import annotations

import hashlib
import ipaddress
import json
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from typing import NoReturn, Sequence

from swarmlift.files import write_atomic

OUTER = 'SWARMLIFT_OUTER_NETNS'     # the namespace the run was started from (for checks)
OUTER_MNT = 'SWARMLIFT_OUTER_MNTNS'  # the mount namespace it was started from
MARK = 'SWARMLIFT_ISOLATION'        # 'netns' inside a namespace, 'network' when opted out
OPT_OUT = 'SWARMLIFT_NETWORK'       # '1': the user asks for real networking
HOST_MARK = 'SWARMLIFT_HOST'        # the emulated host's address (swarmlift_sandbox.hosts)
JOINED = 'SWARMLIFT_JOINED'         # set while joining a running mission's namespaces
# the folder of the shared network's record (scripts/rosnet, swarmlift_sandbox.rosnet)
NETWORK_HOME = 'SWARMLIFT_ROSNET'
# the only addresses an emulated host may have (198.18.0.0/15, benchmarking: never routed)
ALLOWED = ipaddress.ip_network('198.18.0.0/15')


PROFILES = 'FASTRTPS_DEFAULT_PROFILES_FILE'   # what Fast DDS 2.14 reads
MAX_PARTICIPANTS = 128   # participant ids a process looks for on loopback (processes per domain)
HEARTBEAT = 0.2          # wall s between two heartbeats of a reliable writer (Fast DDS: 3 s)
LOOPBACK = '127.0.0.1'
# bytes of each receiving socket's buffer (Linux caps it at net.core.rmem_max; the kernel's
# default is 208 KiB): a process that waits for the CPU on a busy machine finds what came
# meanwhile there, not dropped
RECEIVE_BUFFER = 4 * 1024 * 1024
TRANSPORT = 'swarmlift_loopback_udp'   # the profile's one transport
# the discovery range: SYSTEM_DEFAULT leaves the transports to our profile; LOCALHOST (a user's
# own profile) lets rmw_fastrtps choose them (loopback UDP and shared memory)
OWN_RANGE, USER_RANGE = 'SYSTEM_DEFAULT', 'LOCALHOST'


def fastdds_profile(domain_id: int) -> str:
    """Return the path of a domain's Fast DDS profile: UDPv4 on 127.0.0.1 only.

    The path of the Fast DDS profile of a domain (written once, the same for every run of
    that domain): one transport, UDPv4 on 127.0.0.1 (no shared memory: the module's doc); the
    participant's discovery port on loopback; initial peers at the loopback discovery port of
    every participant id below MAX_PARTICIPANTS (RTPS well-known ports: 7400 + 250 domain + 10
    + 2 id); and writers that send a heartbeat every HEARTBEAT s instead of Fast DDS's 3 s, so
    that a reader acknowledges (or asks again for) the last samples of a burst at once: a sim
    that waits for its readers' acknowledgements at the end waited 3 s for them, every
    mission. Its sockets ask for RECEIVE_BUFFER bytes.
    """
    loopback = f'<address>{LOOPBACK}</address>'
    peers = ''.join(
        f'<locator><udpv4>{loopback}<port>{7400 + 250 * domain_id + 10 + 2 * pid}</port>'
        '</udpv4></locator>' for pid in range(MAX_PARTICIPANTS))
    sec, nsec = divmod(round(HEARTBEAT * 1e9), 1_000_000_000)
    beat = f'<sec>{sec}</sec><nanosec>{nsec}</nanosec>'
    text = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
            '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            f'  <transport_descriptors><transport_descriptor><transport_id>{TRANSPORT}'
            '</transport_id><type>UDPv4</type>'
            f'<receiveBufferSize>{RECEIVE_BUFFER}</receiveBufferSize>'
            f'<interfaceWhiteList>{loopback}</interfaceWhiteList>'
            '</transport_descriptor></transport_descriptors>\n'
            '  <participant profile_name="swarmlift_localhost" is_default_profile="true">\n'
            f'    <rtps><userTransports><transport_id>{TRANSPORT}</transport_id></userTransports>'
            '<useBuiltinTransports>false</useBuiltinTransports>'
            '<builtin><discovery_config><initialAnnouncements><count>20</count>'
            '<period><sec>0</sec><nanosec>200000000</nanosec></period></initialAnnouncements>'
            '</discovery_config>'
            f'<metatrafficUnicastLocatorList><locator><udpv4>{loopback}</udpv4></locator>'
            f'</metatrafficUnicastLocatorList><initialPeersList>{peers}</initialPeersList>'
            '</builtin></rtps>\n  </participant>\n'
            '  <data_writer profile_name="swarmlift_writer" is_default_profile="true">\n'
            f'    <times><heartbeatPeriod>{beat}</heartbeatPeriod></times>\n'
            '  </data_writer>\n</profiles>\n')
    try:
        folder = _profiles_folder()
        os.makedirs(folder, mode=0o700, exist_ok=True)
        digest = hashlib.sha256(text.encode()).hexdigest()[:12]  # a changed profile: a new file
        path = os.path.join(folder, f'domain-{domain_id}-{digest}.xml')
        if not os.path.exists(path):   # atomic: a concurrent run reads a whole file or none
            write_atomic(path, text)
    except OSError as exc:   # no temporary folder with room (tempfile tries TMPDIR, /tmp, ...)
        raise IsolationError(f'cannot write the Fast DDS profile in a temporary folder '
                             f'({exc.strerror or exc}): free some space in /tmp, or set TMPDIR '
                             'to a folder with room') from None
    return path


def _profiles_folder() -> str:
    return os.path.join(tempfile.gettempdir(), f'swarmlift-fastdds-{os.getuid()}')


class IsolationError(RuntimeError):
    """The process cannot be isolated, or a ROS process was about to start without it."""


def interfaces() -> list[str]:
    """Names of the network interfaces this process can see."""
    return sorted(name for _, name in socket.if_nameindex())


def in_private_netns() -> bool:
    """Return whether only the loopback interface is visible (a private namespace of ours)."""
    return interfaces() == ['lo']


def _ip_json(*args: str) -> str:
    return subprocess.run(['ip', '-j', *args], capture_output=True, text=True,
                          check=True).stdout


def on_own_host() -> bool:
    """Return whether this process runs on an emulated host of ours.

    Not in the network namespace the run was started from, every IPv4 address outside
    loopback in 198.18.0.0/15, no default route, and this host's address among them.
    """
    addr = os.environ.get(HOST_MARK, '')
    outer = os.environ.get(OUTER, '')   # where the run was started from
    try:
        if not outer or os.readlink('/proc/self/ns/net') == outer:
            return False
        links = json.loads(_ip_json('-4', 'addr', 'show'))
        routes = json.loads(_ip_json('route', 'show', 'default'))
    except (OSError, subprocess.CalledProcessError, ValueError):
        return False
    found = [a['local'] for i in links if i.get('ifname') != 'lo'
             for a in i.get('addr_info', [])]
    return not routes and addr in found and \
        all(ipaddress.ip_address(a) in ALLOWED for a in found)


def opted_out() -> bool:
    """Return whether the user opted out of isolation (SWARMLIFT_NETWORK=1)."""
    return os.environ.get(OPT_OUT, '') == '1'


def is_isolated() -> bool:
    """Return whether this process may start ROS: isolated, or explicitly opted out.

    On an emulated host of the hosts layout (swarmlift_sandbox.hosts) that host must be one of
    ours.
    """
    mark = os.environ.get(MARK)
    if mark == 'network':
        return True
    if mark == 'host':
        return on_own_host() and 'ROS_DOMAIN_ID' in os.environ and \
            os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') in ('SUBNET', 'LOCALHOST')
    return mark == 'netns' and in_private_netns() and \
        os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') in (OWN_RANGE, USER_RANGE) and \
        'ROS_DOMAIN_ID' in os.environ


# the environment variables that make a process's ROS setting (ros_env, hosts.host_env): what a
# run records for the processes that join it later
ROS_KEYS = (MARK, 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID', 'RMW_IMPLEMENTATION',
            PROFILES, HOST_MARK, 'ROS_DISCOVERY_SERVER', 'ROS_STATIC_PEERS')


def ros_env(domain_id: int | None = None) -> dict[str, str]:
    """Environment variables every isolated ROS process gets."""
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', 1 + os.getpid() % 100))
    path = os.environ.get(PROFILES, '')
    own = not path or path.startswith(os.path.join(_profiles_folder(), 'domain-'))  # or a user's
    return {
        MARK: 'netns',
        'ROS_AUTOMATIC_DISCOVERY_RANGE': OWN_RANGE if own else USER_RANGE,
        'ROS_DOMAIN_ID': str(domain_id),
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        # loopback UDP only, more than 32 participants (see the module's doc)
        PROFILES: fastdds_profile(domain_id) if own else path,
    }


def ensure_isolated(argv: Sequence[str] | None = None, shared: bool = True) -> None:
    """Return if this process may start ROS; otherwise re-exec ``argv`` isolated.

    The re-exec does not return: inside the local network of ``scripts/rosnet`` when one is up
    and ``shared``, else in a fresh namespace of its own (benchmarks, tests and the chaos test
    pass ``shared=False``).

    ``argv`` defaults to the interpreter's own command line (``sys.orig_argv``).

    Ctrl-C (SIGINT) is made to work first: a program started in the background of a
    non-interactive shell (``cmd &`` in a script, a CI step) inherits SIGINT ignored, Python
    then never raises KeyboardInterrupt, and a launcher told to stop with SIGINT flies on (as
    its children would: an ignored signal stays ignored across exec, a handled one does not).
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if is_isolated():
        return
    if opted_out():
        os.environ[MARK] = 'network'
        print('swarmlift: SWARMLIFT_NETWORK=1: running on the real network, not isolated',
              file=sys.stderr)
        return
    argv = list(argv if argv is not None else sys.orig_argv)
    record = network_record() if shared else None
    if record is not None:
        exec_joined(int(record['pid']), record['ros'], argv)
    exec_isolated(argv)


def network_home() -> pathlib.Path:
    """Return the folder of the shared network's record ($SWARMLIFT_ROSNET or /tmp)."""
    return pathlib.Path(os.environ.get(NETWORK_HOME) or f'/tmp/swarmlift-rosnet-{os.getuid()}')


def network_record_path() -> pathlib.Path:
    """Return the path of the shared network's record (written by its holder)."""
    return network_home() / 'rosnet.json'


def holds_network(pid: int, net: str) -> bool:
    """Return whether process ``pid`` is in network namespace ``net`` ('net:[...]')."""
    try:
        return namespaces(pid)['net'] == net
    except OSError:
        return False


def network_record() -> dict | None:
    """Return the record of the shared network that is up (its holder still holds it), or None.

    The record: the holder's ``pid``, its ``namespaces``, the ``ros`` environment of every
    process in it and when it was ``started``, as ``swarmlift_sandbox.rosnet`` writes it.
    """
    try:
        data = json.loads(network_record_path().read_text())
        alive = holds_network(int(data['pid']), data['namespaces']['net'])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return data if alive else None


def exec_isolated(argv: Sequence[str], domain_id: int | None = None,
                  extra_env: dict[str, str] | None = None) -> NoReturn:
    """Replace this process with ``argv`` in a fresh loopback-only network namespace.

    ``extra_env`` is added to its environment.
    """
    unshare = shutil.which('unshare')
    if unshare is None:
        raise IsolationError('unshare not found (util-linux); cannot isolate ROS processes. '
                             'Install util-linux or opt in to networking with '
                             f'{OPT_OUT}=1')
    if shutil.which('ip') is None:
        raise IsolationError('ip not found (iproute2); cannot bring up loopback in the '
                             f'namespace. Install iproute2 or set {OPT_OUT}=1')
    if os.geteuid() != 0:
        # An unprivileged user namespace can hold the network namespace.
        pre = [unshare, '--user', '--map-root-user', '--net', '--mount', '--']
    else:
        # --mount makes mount propagation private: the tmpfs stays inside
        pre = [unshare, '--net', '--mount', '--']
    env = dict(os.environ)
    env.update(ros_env(domain_id))
    env.pop(MARK, None)
    env.pop(JOINED, None)
    env.pop(HOST_MARK, None)
    for key in ('ROS_DISCOVERY_SERVER', 'ROS_STATIC_PEERS'):   # a user's, for a real network
        env.pop(key, None)
    env.update(extra_env or {})
    env[OUTER] = os.readlink('/proc/self/ns/net')
    env[OUTER_MNT] = os.readlink('/proc/self/ns/mnt')
    inner = [sys.executable, '-m', 'swarmlift_sandbox.isolation', '--inner', '--', *argv]
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execvpe(pre[0], pre + inner, env)
    except OSError as exc:
        raise IsolationError(f'could not exec {pre[0]}: {exc}') from exc


def namespaces(pid: int | str = 'self') -> dict[str, str]:
    """Return the network and mount namespaces of a process (``net:[inode]``)."""
    return {kind: os.readlink(f'/proc/{pid}/ns/{kind}') for kind in ('net', 'mnt')}


def exec_joined(pid: int, ros: dict, argv: Sequence[str]) -> NoReturn:
    """Replace this process with ``argv`` inside the namespaces of process ``pid``.

    Its network and mount namespaces (a running mission's launcher's), with that mission's ROS
    environment ``ros`` (its ros_env() values).
    """
    nsenter = shutil.which('nsenter')
    if nsenter is None:
        raise IsolationError('nsenter not found (util-linux); cannot join the mission')
    env = dict(os.environ)
    env.update({k: str(v) for k, v in ros.items() if k in ROS_KEYS})
    env.pop(MARK, None)
    env[OUTER] = os.readlink('/proc/self/ns/net')
    env[OUTER_MNT] = os.readlink('/proc/self/ns/mnt')
    env[JOINED] = '1'
    inner = [sys.executable, '-m', 'swarmlift_sandbox.isolation', '--inner', '--', *argv]
    sys.stdout.flush()
    sys.stderr.flush()
    # the mount namespace too: Fast DDS's shared memory of the mission lives in its /dev/shm
    os.execvpe(nsenter, [nsenter, f'--net=/proc/{pid}/ns/net', f'--mount=/proc/{pid}/ns/mnt',
                         f'--wd={os.getcwd()}', '--', *inner], env)


def require_isolated(what: str = 'this ROS process') -> None:
    """Refuse to start ROS outside an isolated environment (the guard of every node)."""
    if not is_isolated():
        raise IsolationError(
            f'{what} refuses to start outside a loopback-only network namespace: start it '
            'through the scripts in scripts/ (or tests), or set '
            f'{OPT_OUT}=1 and {MARK}=network to use the real network on purpose')


def _inner(argv: list[str]) -> NoReturn:
    """Inside the new namespace: bring up loopback, check, then exec the real program."""
    if os.environ.pop(JOINED, None) is None:  # a fresh namespace: set it up
        subprocess.run(['ip', 'link', 'set', 'lo', 'up'], check=True)
        subprocess.run(['mount', '-t', 'tmpfs', '-o', 'mode=1777', 'swarmlift-shm', '/dev/shm'],
                       check=True)
    if os.environ.get(HOST_MARK):   # joined a mission on the hosts layout
        if not on_own_host():
            raise IsolationError('not on an emulated host of the hosts layout: interfaces '
                                 f'{interfaces()}')
        os.environ[MARK] = 'host'
    else:
        if not in_private_netns():
            raise IsolationError(f'namespace is not private: interfaces {interfaces()}')
        os.environ[MARK] = 'netns'
    os.execvp(argv[0], argv)


if __name__ == '__main__':
    args = sys.argv[1:]
    if args[:2] != ['--inner', '--'] or len(args) < 3:
        # Plain use: python -m swarmlift_sandbox.isolation -- CMD ... runs CMD isolated.
        if args[:1] == ['--']:
            args = args[1:]
        if not args:
            sys.exit('usage: python -m swarmlift_sandbox.isolation -- CMD [ARGS...]')
        exec_isolated(args)
    _inner(args[2:])
