"""Make a hosts layout of N agents in this (fresh, private) namespace and print what each host
sees, as JSON: run by tests/system/test_hosts.py through
``python -m swarmlift_sandbox.isolation --``.

    python tests/helpers/hosts_probe.py N
"""

import json
import os
import subprocess
import sys

from swarmlift_sandbox import hosts, isolation


def ip_json(prefix, *args):
    return json.loads(subprocess.run([*prefix, 'ip', '-j', *args], capture_output=True,
                                     text=True, check=True).stdout)


def view(prefix):
    """Addresses (all families), routes, /dev/shm's identity and whether this is the host."""
    addrs = [(i['ifname'], a['family'], a['local']) for i in ip_json(prefix, 'addr', 'show')
             for a in i.get('addr_info', [])]
    routes = [r['dst'] for r in ip_json(prefix, 'route', 'show', 'table', 'all')
              if r.get('type', 'unicast') in ('unicast', 'multicast')]
    shm = subprocess.run([*prefix, 'stat', '-c', '%d:%i', '/dev/shm'], capture_output=True,
                         text=True, check=True).stdout.strip()
    probe = 'from swarmlift_sandbox import isolation; print(isolation.on_own_host())'
    own = subprocess.run([*prefix, sys.executable, '-c', probe], capture_output=True,
                         text=True, check=True).stdout.strip() == 'True'
    return {'addrs': addrs, 'routes': routes, 'shm': shm, 'on_own_host': own}


def main():
    n = int(sys.argv[1])
    layout = hosts.Hosts(n)
    try:
        out = {'sim': view([]) | {'netns': os.readlink('/proc/self/ns/net')}}
        os.environ[hosts.HOST_MARK] = hosts.address(hosts.SIM_HOST)
        out['sim']['on_own_host'] = isolation.on_own_host()
        for k, host in layout.agents.items():
            os.environ[hosts.HOST_MARK] = host.addr
            out[str(k)] = view(host.prefix()) | {'netns': os.readlink(f'/proc/{host.pid}/ns/net')}
        os.environ[hosts.HOST_MARK] = hosts.address(1)   # another host's address: refused
        out['wrong_address'] = view(layout.agents[2].prefix())['on_own_host']
        layout.set_link(1, False)
        out['link_1_cut'] = ip_json([], 'link', 'show', hosts.link(1))[0]['operstate']
        layout.set_link(1, True)
    finally:
        layout.close()
    print(json.dumps(out))


if __name__ == '__main__':
    main()
