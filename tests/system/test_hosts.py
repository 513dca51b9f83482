"""Agents on hosts of their own: the layout's network, and a mission over it."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from helpers.runs import TRIO

from conftest import ROOT, finish, launch
from swarmlift import inprocess, scenario
from swarmlift_ros import scenarios as shipped
from swarmlift_sandbox import hosts

HELPERS = ROOT / 'tests' / 'helpers'
HEADERS = 140  # bytes per tick beyond the state's CDR: UDP, IP, Ethernet, RTPS; /clock; acks


def test_the_layout_has_its_own_addresses_only_and_no_route_out():
    """Three agent hosts and the sim's: 198.18.0.0/24 and loopback, nothing else (no IPv6,
    no default route), a network and a /dev/shm of each host's own; a host is recognized as
    one only with its own address; a cut link is down."""
    res = subprocess.run([sys.executable, '-m', 'swarmlift_sandbox.isolation', '--',
                          sys.executable,
                          str(HELPERS / 'hosts_probe.py'), '3'], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for host in ('sim', '1', '2', '3'):
        view = out[host]
        want = hosts.address(hosts.SIM_HOST if host == 'sim' else int(host))
        assert sorted(a for _, fam, a in view['addrs']) == sorted(['127.0.0.1', want]), view
        assert {fam for _, fam, _ in view['addrs']} == {'inet'}, view      # no IPv6 at all
        assert 'default' not in view['routes'], view
        assert view['on_own_host'], host
    assert len({out[h]['netns'] for h in ('sim', '1', '2', '3')}) == 4
    assert len({out[h]['shm'] for h in ('sim', '1', '2', '3')}) == 4
    assert out['wrong_address'] is False
    assert out['link_1_cut'] == 'DOWN'


def shm_files(pid):
    """What a process's own /dev/shm holds (through its mount namespace)."""
    try:
        return os.listdir(f'/proc/{pid}/root/dev/shm')
    except OSError:
        return None


@pytest.mark.ros
@pytest.mark.alone   # its link cuts and their detection are timed in wall seconds
def test_a_mission_on_hosts_flies_the_in_process_run_over_udp_and_a_cut_link_is_a_loss(
        procs, tmp_path):
    """Seven agents on seven hosts: the lock-step run equals the in-process one bit for bit
    until agent 3's link is cut at 2 s; Fast DDS keeps no shared memory anywhere (UDP only); the
    cut agent is declared lost, and taken live again once its link is back (its process lived
    on); the same for agent 5's link, cut by scripts/cut_link --for 1.5 as a user would, and
    for a partition of agents 6 and 7 cut off together."""
    run_dir = tmp_path / 'run'
    # (the partition is restored 2 s before the end: agents 6 and 7 need their rediscovery, up
    # to a second, to answer again)
    child = launch(procs, 'launcher', ['nominal', '--hosts', '--duration', '13', '--max-speed',
                                       '1', '--no-record', '--cut-link', '3', '2.0',
                                       '--restore-link', '3', '4.0',
                                       # a partition: agents 6 and 7 cut off together
                                       '--cut-link', '6', '9.5', '--cut-link', '7', '9.5',
                                       '--restore-link', '6', '11.0',
                                       '--restore-link', '7', '11.0'], run_dir)
    deadline = time.monotonic() + 90
    while not (run_dir / 'status.json').exists() or \
            json.loads((run_dir / 'status.json').read_text()).get('sim_time', 0) < 1.0:
        assert time.monotonic() < deadline and child.alive()
        time.sleep(0.2)
    # the launcher cuts the links by sim time: the sim waited for it to hear the clock
    assert yaml.safe_load((run_dir / 'sim.yaml').read_text())['/sim']['ros__parameters'][
        'wait_for_launcher'] is True
    pids = json.loads((run_dir / 'pids.json').read_text())
    nets = {name: os.readlink(f'/proc/{pid}/ns/net') for name, pid in pids.items()}
    assert len(set(nets.values())) == 8, nets         # the sim's host and seven agent hosts
    for name, pid in pids.items():
        files = shm_files(pid)
        assert files is not None and not [f for f in files if 'fastrtps' in f], (name, files)
    while json.loads((run_dir / 'status.json').read_text()).get('sim_time', 0) < 5.0:
        assert time.monotonic() < deadline and child.alive()
        time.sleep(0.1)
    # a node asked for its stacks (as the launcher does when a mission stops moving) writes
    # them to its log and flies on (after the interval whose traffic is checked below)
    from swarmlift_ros.process import STACKS
    for name in ('sim', 'agent_1'):
        os.kill(pids[name], STACKS)
    # (the script starts in 1-3 s; the mission flies 13 s at real time to leave it room)
    env = {k: v for k, v in os.environ.items() if k != 'SWARMLIFT_ISOLATION'}  # as a user
    res = subprocess.run([str(ROOT / 'scripts' / 'cut_link'), '5', '--for', '1.5', '--run-dir',
                          str(run_dir)], capture_output=True, text=True, timeout=60, env=env)
    assert res.returncode == 0 and "agent 5's link (h5) is up again" in res.stdout, res.stderr
    out = finish(child, 300)
    for name in ('sim', 'agent_1'):
        assert 'most recent call first' in (run_dir / f'{name}.log').read_text(), name
    assert 'cut the link of agent 3' in out and 'restored the link of agent 3' in out, out
    data = json.loads((run_dir / 'summary.json').read_text())
    kinds = [(e['kind'], e['agent'], e['t']) for e in data['events'] if e['kind'] in (1, 2)]
    by_agent = {a: [(k, t) for k, a2, t in kinds if a2 == a] for a in range(1, 8)}
    assert [k for k, _ in by_agent[3]] == [1, 2] and [k for k, _ in by_agent[5]] == [1, 2], kinds
    assert 2.0 <= by_agent[3][0][1] < 4.0 <= by_agent[3][1][1] < by_agent[5][0][1], kinds
    for a in (6, 7):   # the partition: both lost once cut, both back once restored
        assert [k for k, _ in by_agent[a]] == [1, 2], kinds
        assert 9.5 <= by_agent[a][0][1] < 11.0 <= by_agent[a][1][1], kinds
    assert not by_agent[1] and not by_agent[2] and not by_agent[4], kinds
    # what crossed each agent's link while all flew (the bridge port's counters, over the
    # quietest interval: discovery comes in bursts that can double a link's traffic for half a
    # second), counted per command the agent sent (one a tick, and its
    # acks): its own state (at most the six others as neighbours), the transport's headers,
    # /clock and heartbeats. The smallest state of another agent (140 bytes and its headers),
    # which would come every tick, would not fit, nor its packet. (Per command, not per tick of
    # the samples' sim time: that is the launcher's last /clock, 0.1 s apart and late when the
    # launcher is starved, up to 1.5 command packets a 'tick' from it.)
    from swarmlift_ros import wire
    from swarmlift_sandbox.runfolder import RunFolder
    flying = hosts.quietest_per_tick(RunFolder(run_dir).read_links(), 0.4, 1.95, 0.01)
    assert sorted(flying) == list(range(1, 8)), flying
    for k, v in flying.items():
        # the commands flow: one a tick, and its ack, in one packet or, on a busy machine, in two
        # (each way: a busy machine sends the ack apart, 2 packets a tick of 300 bytes, not 450)
        assert 0.7 < v['rx_packets'] < 3.0, (k, v)
        per_command = {key: v[key] / v['rx_packets'] for key in ('tx', 'tx_packets')}
        assert wire.state_size(0) < per_command['tx'] < wire.state_size(6) + HEADERS, (k, v)
        assert 0.8 <= per_command['tx_packets'] < 1.5, (k, v)
    got = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(shipped.load_scenario('nominal'), duration=13.0).traj
    before = got['t'] < 2.0 - 1e-9
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
        assert np.array_equal(got[key][before], ref[key][before]), key


def test_the_quietest_interval_is_the_one_with_least_sent_to_the_agent():
    def sample(t, tx):
        return {'t': t, 'links': {1: {'tx': tx, 'rx': 0}, 2: {'tx': 2 * tx, 'rx': 0}}}
    # 300 bytes a tick, then a burst of 1000 a tick, then 300 again
    samples = [sample(0.0, 0), sample(0.5, 15000), sample(1.0, 65000), sample(1.5, 80000),
               sample(3.0, 10 ** 6)]
    got = hosts.quietest_per_tick(samples, 0.4, 1.5, 0.01)
    assert got == {1: {'tx': 300.0, 'rx': 0.0}, 2: {'tx': 600.0, 'rx': 0.0}}
    assert hosts.per_tick(samples, 0.4, 1.5, 0.01)[1]['tx'] == 650.0   # the mean sees it
    assert hosts.quietest_per_tick(samples, 0.4, 0.6, 0.01) == {}      # no interval inside


def test_cut_link_refuses_a_mission_without_hosts_and_bad_input(tmp_path):
    from swarmlift_sandbox.runfolder import RunFolder
    run = RunFolder(tmp_path / 'run')
    run.create()
    run.write_env({'launcher_pid': os.getpid(), 'swarm_size': 7, 'hosts': False})
    run.write_pids({'agent_1': os.getpid()})
    for argv, needle in ((['cut_link', '3'], 'does not fly on hosts of their own'),
                         (['cut_link', '9'], 'there is no agent 9'),
                         (['restore_link', 'x'], 'neither an agent index')):
        res = subprocess.run([str(ROOT / 'scripts' / argv[0]), *argv[1:], '--run-dir',
                              str(run.path)], capture_output=True, text=True, timeout=60)
        assert res.returncode == 2 and needle in res.stderr, (argv, res.stderr)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('discovery, says', [
    ('server', 'discovery server 198.18.0.1:11811'),
    ('peers', 'discovery static peers 198.18.0.1')])   # multicast off: the peers alone
def test_on_network_starts_the_swarm_as_on_real_machines(tmp_path, discovery, says):
    """scripts/on_network, as each vehicle's computer and the ground station run it (here on
    emulated hosts: every process on a host of its own), with a Fast DDS discovery server on
    the sim's host, or static peers (the sim every vehicle, each vehicle the sim): the
    lock-step run equals the in-process one; every agent ends on Ctrl-C."""
    run_dir = tmp_path / 'run'
    res = subprocess.run([sys.executable, '-m', 'swarmlift_sandbox.isolation', '--',
                          sys.executable,
                          str(HELPERS / 'real_machines.py'), str(TRIO), '3', '3',
                          str(run_dir), discovery], capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.splitlines()[-1])
    # the sim ends its mission (0); the vehicles' agents are ended by their Ctrl-C (130)
    assert out == {'sim': 0, 'agents': [130] * 3}, (out,
                                                    (run_dir / 'sim.log').read_text()[-2000:])
    assert says in (run_dir / 'agent_3.log').read_text()
    got = np.load(run_dir / 'sim' / 'trajectory.npz')
    ref = inprocess.run(scenario.load(TRIO), duration=3.0).traj
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
        assert np.array_equal(got[key], ref[key]), key


@pytest.mark.ros
@pytest.mark.slow
def test_a_mission_on_hosts_with_static_peers_flies_the_in_process_run(procs, tmp_path):
    """run_mission --hosts --discovery peers: no multicast, the sim's host knows every agent's
    address and each agent's the sim's (ROS_STATIC_PEERS); the run is the in-process one."""
    run_dir = tmp_path / 'run'
    finish(launch(procs, 'launcher', [str(TRIO), '--hosts', '--discovery', 'peers',
                                      '--duration', '3', '--no-record'], run_dir), 300)
    env = json.loads((run_dir / 'env.json').read_text())
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_STATIC_PEERS'].split(';') == [hosts.address(k) for k in range(1, 4)]
    got = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(scenario.load(TRIO), duration=3.0).traj
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
        assert np.array_equal(got[key], ref[key]), key
