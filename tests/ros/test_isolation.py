"""The sandbox (swarmlift_sandbox.isolation): every ROS process in a private loopback namespace,
with its own /dev/shm and a Fast DDS profile on loopback UDP only."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

from swarmlift_sandbox import isolation


def test_the_suite_has_a_shared_memory_of_its_own():
    # /dev/shm of the namespace is a tmpfs of its own, in a mount namespace of its own: what a
    # killed process leaves there goes with the namespace
    from swarmlift_sandbox import isolation
    assert isolation.namespaces()['mnt'] != os.environ[isolation.OUTER_MNT]
    mounts = [line.split() for line in pathlib.Path('/proc/self/mountinfo').read_text()
              .splitlines()]
    shm = [m for m in mounts if m[4] == '/dev/shm']
    sep = shm[-1].index('-')  # the last mount on /dev/shm is the one seen
    assert shm[-1][sep + 1:sep + 3] == ['tmpfs', 'swarmlift-shm'], shm


HELPERS = pathlib.Path(__file__).parents[1] / 'helpers'


def test_suite_runs_in_private_loopback_namespace():
    # Only lo is visible, and the namespace is not the one the suite was started from.
    assert isolation.interfaces() == ['lo']
    assert os.readlink('/proc/self/ns/net') != os.environ[isolation.OUTER]
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == isolation.OWN_RANGE
    assert os.environ[isolation.MARK] == 'netns'
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 101


def test_children_inherit_isolation(procs):
    probe = ('import os, socket, json; print(json.dumps({"ifs": [n for _, n in '
             'socket.if_nameindex()], "ns": os.readlink("/proc/self/ns/net"), '
             '"dom": os.environ["ROS_DOMAIN_ID"], '
             '"range": os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}))')
    child = procs.start('probe', [sys.executable, '-c', probe], stdout=subprocess.PIPE)
    out, _ = child.popen.communicate(timeout=30)
    seen = json.loads(out)
    assert seen['ifs'] == ['lo']
    assert seen['ns'] == os.readlink('/proc/self/ns/net')
    assert seen['dom'] == os.environ['ROS_DOMAIN_ID']
    assert seen['range'] == isolation.OWN_RANGE


def test_guard_refuses_unisolated_ros_process():
    env = {k: v for k, v in os.environ.items() if k != isolation.MARK}
    res = subprocess.run([sys.executable, str(HELPERS / 'echo_agent.py')], env=env,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode != 0
    assert 'refuses to start outside a loopback-only network namespace' in res.stderr


def test_isolation_module_makes_a_fresh_namespace():
    # Nested use makes yet another namespace with only loopback, up.
    res = subprocess.run([sys.executable, '-m', 'swarmlift_sandbox.isolation', '--',
                          sys.executable,
                          '-c', 'import os,socket;print(os.readlink("/proc/self/ns/net"),'
                          '[n for _,n in socket.if_nameindex()],'
                          'os.environ["SWARMLIFT_ISOLATION"])'],
                         capture_output=True, text=True, timeout=60, check=True)
    ns, rest = res.stdout.split(' ', 1)
    assert ns != os.readlink('/proc/self/ns/net')
    assert "['lo'] netns" in rest
    flags = pathlib.Path('/sys/class/net/lo/flags')
    assert flags.exists()


@pytest.mark.ros
def test_every_process_looks_for_more_than_32_peers_on_loopback_udp_only():
    """Fast DDS's own initial peers range stops at participant id 31 (a 33rd process was never
    found: missions of 40 and 60 agents waited for ever); the isolation gives every process a
    profile with MAX_PARTICIPANTS loopback peers, one transport (UDPv4 on loopback: no shared
    memory, see isolation's doc), and the discovery range that leaves the transports to it."""
    import os
    import xml.etree.ElementTree as ET

    from swarmlift_sandbox import isolation
    assert os.environ[isolation.PROFILES] == isolation.fastdds_profile(
        int(os.environ['ROS_DOMAIN_ID']))
    root = ET.parse(isolation.fastdds_profile(7)).getroot()

    def find(element, tag):
        return [e for e in element.iter() if e.tag.rsplit('}', 1)[-1] == tag]
    peers = find(root, 'initialPeersList')[0]
    ports = [int(e.text) for e in find(peers, 'port')]
    assert ports == [7400 + 250 * 7 + 10 + 2 * pid for pid in range(isolation.MAX_PARTICIPANTS)]
    assert isolation.MAX_PARTICIPANTS >= 100
    assert {e.text for e in find(root, 'address')} == {'127.0.0.1'}
    assert [e.text for e in find(root, 'type')] == ['UDPv4']
    assert [e.text for e in find(root, 'useBuiltinTransports')] == ['false']
    assert [e.text for e in find(find(root, 'userTransports')[0], 'transport_id')] == \
        [e.text for e in find(root, 'transport_id')][:1]
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'


def test_a_users_own_fastdds_profile_is_kept_under_the_localhost_range(monkeypatch):
    from swarmlift_sandbox import isolation
    monkeypatch.setenv(isolation.PROFILES, '/somewhere/mine.xml')
    env = isolation.ros_env(7)
    assert env[isolation.PROFILES] == '/somewhere/mine.xml'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    monkeypatch.setenv(isolation.PROFILES, isolation.fastdds_profile(3))  # inherited: ours
    env = isolation.ros_env(7)
    assert env[isolation.PROFILES] == isolation.fastdds_profile(7)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'


@pytest.mark.ros
def test_fast_dds_talks_over_loopback_udp_only_and_keeps_no_shared_memory(procs):
    """Two processes exchange messages over sockets bound to 127.0.0.1 only, and nothing of
    Fast DDS appears in the namespace's /dev/shm (shared-memory ports outlive a SIGKILL and are
    taken over by the next process: isolation's doc)."""
    code = ('import json, os, sys, time, rclpy; from std_msgs.msg import String; rclpy.init(); '
            'n = rclpy.create_node("udp_" + sys.argv[1]); got = []; '
            'n.create_subscription(String, "/udp_probe", got.append, 10); '
            'p = n.create_publisher(String, "/udp_probe", 10); t0 = time.monotonic()\n'
            'while time.monotonic() - t0 < 8 and len({m.data for m in got}) < 2:\n'
            '    p.publish(String(data=sys.argv[1])); rclpy.spin_once(n, timeout_sec=0.05)\n'
            # on for 3 s more: the peer may match our writer later than we matched its
            't1 = time.monotonic()\n'
            'while time.monotonic() - t1 < 3:\n'
            '    p.publish(String(data=sys.argv[1])); rclpy.spin_once(n, timeout_sec=0.05)\n'
            'print(json.dumps({"got": sorted({m.data for m in got}), '
            '"shm": [f for f in os.listdir("/dev/shm") if "fastrtps" in f], '
            '"udp": sorted({l.split()[1].split(":")[0] for l in '
            'open("/proc/net/udp").read().splitlines()[1:]}), '
            '"ss": __import__("subprocess").run(["ss", "-uanmp"], capture_output=True, '
            'text=True).stdout}), flush=True)\n'
            'time.sleep(1.0)')
    kids = [procs.start(f'udp_{k}', [sys.executable, '-c', code, k], stdout=subprocess.PIPE)
            for k in 'ab']
    outs = [json.loads(k.popen.communicate(timeout=60)[0].splitlines()[-1]) for k in kids]
    assert [o['got'] for o in outs] == [['a', 'b'], ['a', 'b']], outs
    assert [o['shm'] for o in outs] == [[], []], outs
    assert [o['udp'] for o in outs] == [['0100007F'], ['0100007F']], outs   # 127.0.0.1
    # each participant's receiving sockets (its discovery and data ports) got the buffer asked
    # for, as far as the kernel allows (it doubles the value set, capped at rmem_max)
    import re
    rmem_max = int(pathlib.Path('/proc/sys/net/core/rmem_max').read_text())
    domain = int(os.environ['ROS_DOMAIN_ID'])
    wanted = 2 * min(isolation.RECEIVE_BUFFER, rmem_max)
    for o in outs:
        buffers = {int(port): int(rb) for port, rb in re.findall(
            r'127\.0\.0\.1:(\d+) .*?\n?\s*skmem:\(r\d+,rb(\d+)', o['ss'])}
        inputs = {p: rb for p, rb in buffers.items()
                  if 10 <= p - 7400 - 250 * domain < 10 + 2 * isolation.MAX_PARTICIPANTS}
        assert len(inputs) >= 4 and min(inputs.values()) >= wanted, (buffers, o['ss'])
