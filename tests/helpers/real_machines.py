"""A swarm started as on real machines, on an emulated LAN: the sim with ``scripts/on_network``
on one host, each agent with ``scripts/on_network`` on a host of its own (swarmlift_sandbox.hosts,
made inside this process's private namespace, which nothing leaves). Run by
tests/system/test_hosts.py through ``python -m swarmlift_sandbox.isolation --``; prints JSON:
the exit codes of the sim and of each agent (after a Ctrl-C once the sim has ended).

    python tests/helpers/real_machines.py SCENARIO N DURATION RUN_DIR subnet|server|peers
"""

import json
import os
import pathlib
import signal
import subprocess
import sys

from swarmlift_sandbox import hosts, isolation

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOMAIN = '42'


def main():
    scenario, n, duration, run_dir, discovery = sys.argv[1:6]
    n = int(n)
    run_dir = pathlib.Path(run_dir)
    run_dir.mkdir(parents=True)
    assert isolation.in_private_netns()   # the emulated LAN is made only in here
    layout = hosts.Hosts(n)
    key = run_dir.parent / 'swarm.key'
    subprocess.run([sys.executable, '-m', 'swarmlift_sandbox.auth', 'new', str(key)], check=True)
    env = {k: v for k, v in os.environ.items() if k not in isolation.ROS_KEYS}
    started = []

    sim_addr = hosts.address(hosts.SIM_HOST)

    def start(prefix, addr, name, *cmd):
        net = ['--domain', DOMAIN, '--interface', addr]
        if discovery == 'server':
            net += ['--discovery-server', f'{sim_addr}:{hosts.SERVER_PORT}']
        elif discovery == 'peers':   # the ground station knows every vehicle, each vehicle it
            net += ['--peers', ';'.join(h.addr for h in layout.agents.values())
                    if addr == sim_addr else sim_addr]
        log = open(run_dir / f'{name}.log', 'w')
        p = subprocess.Popen([*prefix, str(ROOT / 'scripts' / 'on_network'), *net, '--', *cmd],
                             env=env, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)
        started.append(p)
        return p

    server = None
    try:
        if discovery == 'server':
            argv, extra = hosts.discovery_server_argv()
            server = subprocess.Popen(argv, env=env | extra, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
        sim = start([], hosts.address(hosts.SIM_HOST), 'sim', str(ROOT / 'scripts' / 'sim_node'),
                    scenario, '--duration', duration, '--run-dir', str(run_dir / 'sim'),
                    '--auth-key', str(key))
        agents = [start(host.prefix(), host.addr, f'agent_{k}',
                        str(ROOT / 'scripts' / 'agent_node'), str(k), '--scenario', scenario,
                        '--auth-key', str(key)) for k, host in layout.agents.items()]
        sim_rc = sim.wait(timeout=300)
        for p in agents:
            os.killpg(p.pid, signal.SIGINT)   # Ctrl-C on each vehicle
        agent_rcs = [p.wait(timeout=30) for p in agents]
    finally:
        for p in started + ([server] if server else []):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        layout.close()
    print(json.dumps({'sim': sim_rc, 'agents': agent_rcs}))


if __name__ == '__main__':
    main()
