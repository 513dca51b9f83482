"""Run one of our scripts on a real network, as a vehicle's computer does.

scripts/on_network: a vehicle's computer, or the ground station with the sim, when the swarm
spans machines.

    scripts/on_network --domain D --interface ADDR [--discovery-server HOST:PORT |
                       --peers HOST;HOST...] -- scripts/agent_node K --scenario S --auth-key F

This is the one opt-in that lifts the loopback-only rule (swarmlift_sandbox.isolation): it sets
``SWARMLIFT_NETWORK=1`` for the command, with the ROS setting a LAN needs: ``ROS_DOMAIN_ID``
(every machine of one swarm the same, no other swarm's), discovery by multicast on the subnet
(``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, the default), or through a Fast DDS discovery
server (``ROS_DISCOVERY_SERVER``, which ``fast-discovery-server`` in the venv's bin/ runs), or
with static peers (``ROS_STATIC_PEERS``); and a Fast DDS profile that binds the traffic to
the machine's own address on that network (UDPv4 only: swarmlift_sandbox.hosts.profile), so
that nothing goes out of another interface. Wall clocks need not agree: the agents run on
the sim time of their states' stamps, and ``/clock``.

Exit codes: those of the command; 2 bad input.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import shutil
import sys

from swarmlift.exitcodes import ExitCode
from swarmlift_sandbox import hosts, isolation


def main(argv: list[str] | None = None) -> int:
    """Run a script with the swarm's network settings (``scripts/on_network``)."""
    ap = argparse.ArgumentParser(prog='on_network', description=__doc__.splitlines()[0])
    ap.add_argument('--domain', type=int, required=True, help='ROS_DOMAIN_ID of the swarm')
    ap.add_argument('--interface', required=True, metavar='ADDR',
                    help="this machine's IPv4 address on the swarm's network")
    found = ap.add_mutually_exclusive_group()
    found.add_argument('--discovery-server', metavar='HOST:PORT',
                       help='a Fast DDS discovery server (ROS_DISCOVERY_SERVER)')
    found.add_argument('--peers', metavar='HOST;HOST',
                       help='static peers (ROS_STATIC_PEERS), multicast discovery off')
    ap.add_argument('command', nargs=argparse.REMAINDER,
                    help='-- then the script and its arguments')
    args = ap.parse_args(argv)
    cmd = args.command[1:] if args.command[:1] == ['--'] else args.command
    problems = []
    if not cmd:
        problems.append('no command: give -- scripts/agent_node K ... (or scripts/sim_node)')
    elif shutil.which(cmd[0]) is None:
        problems.append(f'{cmd[0]}: no such command')
    if not 0 <= args.domain <= 232:
        problems.append(f'--domain must be in 0..232, got {args.domain}')
    try:
        if ipaddress.ip_address(args.interface).version != 4:
            raise ValueError
    except ValueError:
        problems.append(f'--interface takes an IPv4 address, got {args.interface!r}')
    if problems:
        for p in problems:
            print(f'on_network: error: {p}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    env = dict(os.environ)
    for key in isolation.ROS_KEYS:
        env.pop(key, None)
    env.update({isolation.OPT_OUT: '1', 'ROS_DOMAIN_ID': str(args.domain),
                'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST' if args.peers else 'SUBNET',
                isolation.PROFILES: hosts.profile(args.interface)})
    if args.discovery_server:
        env['ROS_DISCOVERY_SERVER'] = args.discovery_server
    if args.peers:
        env['ROS_STATIC_PEERS'] = args.peers
    how = f'server {args.discovery_server}' if args.discovery_server else \
        f'static peers {args.peers}' if args.peers else 'multicast on the subnet'
    print(f'on_network: domain {args.domain}, {args.interface}, discovery {how}: '
          f'{" ".join(cmd)}', file=sys.stderr, flush=True)
    os.execvpe(cmd[0], cmd, env)


if __name__ == '__main__':
    sys.exit(main())
