"""Emulate one host per agent, the swarm over a real network inside the run's namespace.

Each agent on a host of its own, linked by an emulated network.

Everything here happens inside the run's private network namespace (swarmlift_sandbox.isolation),
which stays the only way out, with nothing routed out of it. That namespace becomes the sim's
host: it holds the switch, a bridge ``swl0`` with the sim host's address; each agent host is a
network namespace of its own (and a mount namespace with a ``/dev/shm`` of its own), held by a
small process, with a veth ``eth0`` whose other end ``hK`` is a port of the bridge. Addresses
come from 198.18.0.0/15 (set aside for network benchmarks, RFC 2544) and from nowhere else;
IPv6 is off on every link, so no link-local address appears either; the only route besides
the subnet's is multicast on the subnet's link (DDS discovery).

Fast DDS runs as ROS users run it on a LAN: discovery by multicast on the subnet
(``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``), data over UDPv4 only, bound to the host's own
address (a profile per host: no shared memory, so cutting a host's link stops its traffic,
which the tests show). Cutting a link is ``ip link set hK down`` in the run's namespace.

This module does not import rclpy.
"""

from __future__ import annotations

import glob
import ipaddress
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from swarmlift_sandbox import isolation
from swarmlift_sandbox.isolation import HOST_MARK
from swarmlift_sandbox.prctl import die_with_parent

SUBNET = ipaddress.ip_network('198.18.0.0/24')     # inside 198.18.0.0/15, and only there
BRIDGE = 'swl0'
SIM_HOST = 'sim'
MAX_AGENTS = 200


class HostsError(RuntimeError):
    """The hosts layout cannot be made here."""


def address(host: str | int) -> str:
    """Return the address of the sim host (the bridge's, .1) or of agent K's (.10 + K)."""
    if host == SIM_HOST:
        return str(SUBNET[1])
    k = int(host)
    if not 1 <= k <= MAX_AGENTS:
        raise HostsError(f'agent {k}: the hosts layout has room for agents 1..{MAX_AGENTS}')
    return str(SUBNET[10 + k])


def link(k: int) -> str:
    """Return the bridge port (in the run's namespace) of agent K's host: its link to cut."""
    return f'h{k}'


def profile(addr: str) -> str:
    """Write the Fast DDS profile of a host once: UDPv4 only, on its own address.

    It is written once per address; discovery stays Fast DDS's multicast on the subnet.
    """
    text = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
            '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            '  <transport_descriptors><transport_descriptor><transport_id>host_udp'
            '</transport_id><type>UDPv4</type>'
            f'<interfaceWhiteList><address>{addr}</address></interfaceWhiteList>'
            '</transport_descriptor></transport_descriptors>\n'
            '  <participant profile_name="swarmlift_host" is_default_profile="true"><rtps>'
            '<userTransports><transport_id>host_udp</transport_id></userTransports>'
            '<useBuiltinTransports>false</useBuiltinTransports></rtps></participant>\n'
            '</profiles>\n')
    folder = os.path.join(tempfile.gettempdir(), f'swarmlift-fastdds-{os.getuid()}')
    os.makedirs(folder, mode=0o700, exist_ok=True)
    path = os.path.join(folder, f'host-{addr}.xml')
    if not os.path.exists(path):
        tmp = f'{path}.{os.getpid()}'
        with open(tmp, 'w') as f:
            f.write(text)
        os.replace(tmp, path)
    return path


DISCOVERY = ('subnet', 'server', 'peers')
SERVER_PORT = 11811   # Fast DDS's default discovery server port


def host_env(addr: str, domain_id: int, discovery: str = 'subnet',
             peers: list[str] | None = None) -> dict[str, str]:
    """Return the ROS environment of a process on the host with this address.

    Discovery by multicast on the subnet, through a Fast DDS discovery server on the sim's host, or
    with static peers and no multicast (``peers``: the sim's host knows every agent's, an agent's
    host the sim's).
    """
    env = {isolation.MARK: 'host', HOST_MARK: addr,
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': str(domain_id),
           'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp', isolation.PROFILES: profile(addr)}
    if discovery == 'server':
        env['ROS_DISCOVERY_SERVER'] = f'{address(SIM_HOST)}:{SERVER_PORT}'
    elif discovery == 'peers':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # with peers: them, no multicast
        env['ROS_STATIC_PEERS'] = ';'.join(peers or [address(SIM_HOST)])
    return env


def discovery_server_argv() -> tuple[list[str], dict[str, str]]:
    """Return the command and environment of the Fast DDS discovery server on the sim's host.

    The Fast DDS wheel ships the binary in the venv's bin/, its libraries beside the wheels'.
    """
    prefix = os.path.dirname(os.path.dirname(sys.executable))
    binary = os.path.join(prefix, 'bin', 'fast-discovery-server')
    libs = [os.path.join(prefix, 'lib')] + sorted(glob.glob(os.path.join(
        prefix, 'lib', 'python3*', 'site-packages', 'ros_fastrtps.libs')))
    env = {'LD_LIBRARY_PATH': os.pathsep.join(libs + [os.environ.get('LD_LIBRARY_PATH', '')])}
    return [binary, '-i', '0', '-l', address(SIM_HOST), '-p', str(SERVER_PORT)], env


def _ip(*args: str, ns_pid: int | None = None, batch: list[str] | None = None) -> str:
    pre = [] if ns_pid is None else ['nsenter', f'--net=/proc/{ns_pid}/ns/net', '--']
    cmd = pre + ['ip', *args] + (['-batch', '-'] if batch is not None else [])
    res = subprocess.run(cmd, input='\n'.join(batch or []) + '\n', capture_output=True,
                         text=True)
    if res.returncode != 0:
        raise HostsError(f'{" ".join(cmd)}: {res.stderr.strip()}')
    return res.stdout


def _no_ipv6(ns_pid: int | None, *ifaces: str) -> None:
    """IPv6 off in a network namespace (its sysctls are its own: written from inside it)."""
    script = ''.join(f'echo 1 > /proc/sys/net/ipv6/conf/{i}/disable_ipv6 2>/dev/null; '
                     for i in ('all', 'default', *ifaces))
    cmd = ['sh', '-c', script + 'true']
    if ns_pid is not None:
        cmd = ['nsenter', f'--net=/proc/{ns_pid}/ns/net', '--'] + cmd
    subprocess.run(cmd, check=True)


def _die_with_parent() -> None:
    die_with_parent(signal.SIGKILL)


@dataclass
class Host:
    """An emulated host: its holder process (whose namespaces it is), address and link."""

    holder: subprocess.Popen
    addr: str
    link: str

    @property
    def pid(self) -> int:
        """Return the PID of the process that holds the host's namespaces."""
        return self.holder.pid

    def prefix(self) -> list[str]:
        """Run a command on this host: in its network and mount namespaces."""
        return ['nsenter', f'--net=/proc/{self.pid}/ns/net', f'--mount=/proc/{self.pid}/ns/mnt',
                '--']


class Hosts:
    """Make the switch in the run's namespace and one host per agent.

    The run's namespace is the sim's host. The holders die with the process that made them
    (PR_SET_PDEATHSIG), the namespaces with their last process.
    """

    def __init__(self, n: int) -> None:
        if not isolation.in_private_netns():
            raise HostsError('the hosts layout is made only inside a private network namespace '
                             f'holding nothing but loopback (here: {isolation.interfaces()})')
        if n > MAX_AGENTS:
            raise HostsError(f'{n} agents: the hosts layout has room for {MAX_AGENTS}')
        self.agents: dict[int, Host] = {}
        _no_ipv6(None)
        _ip(batch=[f'link add {BRIDGE} type bridge', f'link set {BRIDGE} up',
                   f'addr add {address(SIM_HOST)}/{SUBNET.prefixlen} dev {BRIDGE}',
                   f'route add 224.0.0.0/4 dev {BRIDGE}'])
        try:
            for k in range(1, n + 1):
                self.agents[k] = plug_in(address(k), link(k))
        except BaseException:
            self.close()
            raise

    def set_link(self, k: int, up: bool) -> None:
        """Take agent K's link down or up."""
        _ip('link', 'set', link(k), 'up' if up else 'down')

    def counters(self) -> dict[int, dict[str, int]]:
        """Return each agent link's byte and packet counters, as the bridge port sees them.

        ``tx`` is what went to the agent's host, ``rx`` what came from it (bytes, and packets as
        ``tx_packets`` ...).
        """
        out = {}
        for entry in json.loads(_ip('-s', '-j', 'link', 'show', 'master', BRIDGE)):
            name = entry.get('ifname', '')
            if name.startswith('h') and name[1:].isdigit():
                st = entry['stats64']
                out[int(name[1:])] = {'tx': st['tx']['bytes'], 'rx': st['rx']['bytes'],
                                      'tx_packets': st['tx']['packets'],
                                      'rx_packets': st['rx']['packets']}
        return out

    def close(self) -> None:
        """End every host's holder, and with it the host's namespaces."""
        for host in self.agents.values():
            if host.holder.poll() is None:
                host.holder.kill()
                host.holder.wait()


def plug_in(addr: str, link_name: str) -> Host:
    """Make a new host on the bridge of this namespace, with this address.

    The namespace must hold a bridge. The host is a network and a mount namespace (its own
    /dev/shm) held by a sleeping process that dies with this one, and a veth ``eth0`` with this
    address whose other end ``link_name`` is a port of the bridge.
    """
    if ipaddress.ip_address(addr) not in SUBNET:
        raise HostsError(f'{addr}: the hosts layout uses {SUBNET} only')
    holder = subprocess.Popen(
        ['unshare', '--net', '--mount', '--', 'sh', '-c',
         'mount -t tmpfs -o mode=1777 swarmlift-shm /dev/shm && exec sleep infinity'],
        stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
    host = Host(holder, addr, link_name)
    try:
        _wait_for_netns(holder)
        _ip(batch=[f'link add {link_name} type veth peer name eth0 netns {host.pid}',
                   f'link set {link_name} master {BRIDGE} up'])
        _no_ipv6(host.pid, 'eth0')
        _ip(ns_pid=host.pid, batch=[
            'link set lo up', f'addr add {addr}/{SUBNET.prefixlen} dev eth0',
            'link set eth0 up', 'route add 224.0.0.0/4 dev eth0'])
    except BaseException:
        holder.kill()
        holder.wait()
        raise
    return host


def _wait_for_netns(holder: subprocess.Popen, timeout: float = 5.0) -> None:
    """Until the holder runs in a network namespace other than ours (unshare has run)."""
    ours = os.readlink('/proc/self/ns/net')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if os.readlink(f'/proc/{holder.pid}/ns/net') != ours and \
                    _cmdline(holder.pid)[:1] == ['sleep']:
                return
        except OSError:
            pass
        if holder.poll() is not None:
            raise HostsError(f'the host holder exited with {holder.returncode}')
        time.sleep(0.005)
    raise HostsError('a host namespace was not made within 5 s')


def _cmdline(pid: int) -> list[str]:
    with open(f'/proc/{pid}/cmdline', 'rb') as f:
        return [a.decode() for a in f.read().split(b'\0') if a]


def per_tick(samples: list[dict], t0: float, t1: float, period: float) -> dict[int, dict]:
    """Return each agent link's traffic per control tick between sim times t0 and t1.

    The interval runs from the first sample at sim time >= t0 to the last at <= t1 (samples as the
    launcher writes them to links.jsonl); {} when the samples do not span a tick.
    """
    inside = [s for s in samples if t0 <= s['t'] <= t1]
    if len(inside) < 2 or inside[-1]['t'] - inside[0]['t'] < period:
        return {}
    a, b = inside[0], inside[-1]
    ticks = (b['t'] - a['t']) / period
    return {int(k): {key: (b['links'][k][key] - a['links'][k][key]) / ticks
                     for key in b['links'][k]} for k in b['links'] if k in a['links']}


def quietest_per_tick(samples: list[dict], t0: float, t1: float,
                      period: float) -> dict[int, dict]:
    """Return each agent link's traffic per tick over its quietest interval in [t0, t1].

    The quietest interval between two consecutive samples is the one with the fewest bytes sent to
    the agent: discovery comes in bursts (a participant that joins exchanges its endpoints with
    every other, and a reliable writer repeats itself to a peer that is cut off), while a flow of
    every tick is in every interval.
    """
    inside = [s for s in samples if t0 <= s['t'] <= t1]
    quietest: dict[int, dict] = {}
    for a, b in zip(inside[:-1], inside[1:], strict=True):
        for k, v in per_tick([a, b], a['t'], b['t'], period).items():
            if k not in quietest or v['tx'] < quietest[k]['tx']:
                quietest[k] = v
    return quietest


def _run_on_a_new_host(argv: list[str]) -> int:
    """Run CMD on a host of its own plugged into this mission's bridge (an intruder's).

    python -m swarmlift_sandbox.hosts DOMAIN -- CMD...: a stranger's computer plugged into the
    swarm's switch of a running --hosts mission (the red-team test's intruder); its address is
    the subnet's .250.
    """
    domain, cmd = int(argv[0]), argv[2:]
    if argv[1:2] != ['--'] or not cmd:
        raise SystemExit('usage: python -m swarmlift_sandbox.hosts DOMAIN -- CMD [ARGS...]')
    names = {i['ifname'] for i in json.loads(_ip('-j', 'link', 'show'))}
    if BRIDGE not in names:
        raise SystemExit(f'no {BRIDGE} here: run inside the namespace of a --hosts mission')
    host = plug_in(str(SUBNET[250]), 'hx')
    try:
        env = dict(os.environ) | host_env(host.addr, domain)
        return subprocess.run(host.prefix() + cmd, env=env).returncode
    finally:
        host.holder.kill()
        host.holder.wait()


if __name__ == '__main__':
    sys.exit(_run_on_a_new_host(sys.argv[1:]))
