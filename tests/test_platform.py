"""Platform: isolation of the harness, a real ROS 2 round trip between processes, clean-up."""

import os
import pathlib
import subprocess
import sys
import time

import pytest

from swarmlift_sandbox import isolation

HELPERS = pathlib.Path(__file__).parent / 'helpers'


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
    import json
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
    import json
    code = ('import json, os, sys, time, rclpy; from std_msgs.msg import String; rclpy.init(); '
            'n = rclpy.create_node("udp_" + sys.argv[1]); got = []; '
            'n.create_subscription(String, "/udp_probe", got.append, 10); '
            'p = n.create_publisher(String, "/udp_probe", 10); t0 = time.monotonic()\n'
            'while time.monotonic() - t0 < 8 and len({m.data for m in got}) < 2:\n'
            '    p.publish(String(data=sys.argv[1])); rclpy.spin_once(n, timeout_sec=0.05)\n'
            # on for 3 s more: the peer may match our writer later than we matched its (a CI run
            # had one process with both messages and the other without its peer's)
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
def test_message_round_trip_between_processes(procs, ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from payload_msgs.msg import AgentCommand, AgentState, NeighbourState
    from swarmlift_ros import qos

    child = procs.start('echo', [sys.executable, str(HELPERS / 'echo_agent.py')])
    node = rclpy.create_node('tester', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    got = []
    node.create_subscription(AgentCommand, '/agent_1/cmd', got.append, qos.COMMAND)
    pub = node.create_publisher(AgentState, '/agent_1/state', qos.STATE)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 or node.count_publishers('/agent_1/cmd') == 0:
        assert time.monotonic() < deadline, 'echo process never appeared on the graph'
        assert child.alive(), 'echo process died'
        ex.spin_once(timeout_sec=0.05)
    for tick in range(1, 6):
        msg = AgentState(tick=tick, agent_id=1)
        msg.position.x, msg.position.y, msg.position.z = 1.0 * tick, -2.0, 0.5
        msg.neighbours = [NeighbourState(agent_id=2), NeighbourState(agent_id=3)]
        pub.publish(msg)
        deadline = time.monotonic() + 10
        while len(got) < tick:
            assert time.monotonic() < deadline, f'no answer to tick {tick}'
            ex.spin_once(timeout_sec=0.05)
        ans = got[-1]
        assert (ans.tick, ans.agent_id) == (tick, 1)
        assert (ans.force.x, ans.force.y, ans.force.z) == (2.0 * tick, -4.0, 3.0)
    ex.shutdown()
    node.destroy_node()
    procs.stop('echo')
    assert not child.alive()


def test_leftover_process_is_detected():
    # The fixture's own machinery: a detached grandchild is still found as a descendant.
    from conftest import descendants
    p = subprocess.Popen(['sh', '-c', 'sleep 30 & echo $!'], stdout=subprocess.PIPE, text=True)
    grandchild = int(p.stdout.readline())
    p.wait()
    try:
        assert grandchild in descendants()
    finally:
        os.kill(grandchild, 9)
    deadline = time.monotonic() + 5
    while grandchild in descendants() and time.monotonic() < deadline:
        try:
            os.waitpid(grandchild, os.WNOHANG)
        except ChildProcessError:
            pass
        time.sleep(0.02)
    assert grandchild not in descendants()


def test_run_files_are_replaced_atomically(tmp_path):
    # pids.json is polled by scripts while the launcher rewrites it: a reader in another
    # process must see a whole file every time (a plain write_text is seen empty or cut).
    from swarmlift.files import write_atomic
    target = tmp_path / 'pids.json'
    big = '{' + ', '.join(f'"agent_{k}": {100000 + k}' for k in range(2000)) + '}'
    write_atomic(target, big)
    reader = subprocess.Popen(
        [sys.executable, '-c',
         'import json, sys, time\n'
         'end = time.monotonic() + 2.0; n = 0\n'
         'while time.monotonic() < end:\n'
         f'    json.loads(open({str(target)!r}).read()); n += 1\n'
         'print(n)\n'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while reader.poll() is None:
        write_atomic(target, big)
    out, err = reader.communicate()
    assert reader.returncode == 0, err
    assert int(out) > 100
    assert [p.name for p in tmp_path.iterdir()] == ['pids.json']


def test_a_flood_of_missions_not_of_the_run_does_not_keep_the_sims_from_an_agent(ros_context,
                                                                                 tmp_path):
    """Missions not sealed with the run's key (an intruder's, a replayed bag's) that come after
    the sim's and before the agent takes it pushed the sim's out of a reader of depth 1 for
    good: agent 2 of the hosts attack test flew without its mission (a clean-clone run at
    0f838ef). The reader keeps more, and after a flood larger than that the agent makes it
    anew and gets every writer's latched mission again."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from agent_node import agent_ros
    from payload_msgs.msg import Mission as MissionMsg
    from swarmlift_ros import convert, qos
    from swarmlift_ros.scenarios import load
    from swarmlift_sandbox import auth

    key = auth.write_secret(tmp_path / 'auth.key')
    mission = convert.mission_msg(load('nominal').mission)
    mission.seal.run = 7
    sim = rclpy.create_node('sim', context=ros_context)
    intruder = rclpy.create_node('intruder', context=ros_context)
    genuine = sim.create_publisher(MissionMsg, '/mission', qos.MISSION)
    forged = intruder.create_publisher(MissionMsg, '/mission', qos.MISSION)
    genuine.publish(auth.Sealer(auth.read_secret(key)).seal('/mission',
                                                             serialize_message(mission)))
    agent = agent_ros.AgentNode(context=ros_context, namespace='agent_2', parameter_overrides=[
        Parameter('agent_id', value=2), Parameter('auth_key_file', value=str(key))])
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (agent, sim, intruder):
        ex.add_node(node)
    try:   # the nodes go in any case: their latched missions would reach the next test
        _flood_then_retake(ex, agent, genuine, forged, mission)
    finally:
        ex.shutdown()
        for node in (agent, sim, intruder):
            node.destroy_node()


def _flood_then_retake(ex, agent, genuine, forged, mission):
    from agent_node import agent_ros
    from swarmlift_ros import qos

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.02)

    spin(10, lambda: genuine.get_subscription_count() and forged.get_subscription_count())
    spin(0.5)   # the sim's latched mission is in the agent's reader, not taken
    for _ in range(3 * qos.MISSION_READER_DEPTH):   # more than the reader keeps
        forged.publish(mission)   # unsealed
    spin(0.5)
    assert agent.poll() >= qos.MISSION_READER_DEPTH
    assert agent.controller is None, "the flood did not push the sim's mission out"
    assert agent.rejected_by_reason == {'unauthenticated': qos.MISSION_READER_DEPTH}
    deadline = time.monotonic() + 10
    while agent.controller is None and time.monotonic() < deadline:   # agent_ros.main's loop
        spin(agent_ros.POLL_WAIT)
        agent.poll()
        agent.retake_mission()
    assert agent.controller is not None and agent.run == 7
    spin(0.5)
    agent.poll()   # once retaken, only the intruder's latched one more is dropped
    assert agent.rejected_by_reason == {'unauthenticated': qos.MISSION_READER_DEPTH + 1}


def test_agent_takes_mission_and_clock_between_ticks(ros_context):
    """The agent's /mission and /clock are in a group no executor runs (its wait set holds the
    state subscription alone); the agent takes them itself: before the first state and
    every POLL_EVERY ticks."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from agent_node.agent_ros import POLL_EVERY, AgentNode
    from payload_msgs.msg import AgentCommand, AgentState
    from payload_msgs.msg import Mission as MissionMsg
    from swarmlift_ros import convert, qos
    from swarmlift_ros.scenarios import load

    agent = AgentNode(context=ros_context, namespace='agent_1',
                      parameter_overrides=[Parameter('use_sim_time', value=True)])
    tester = rclpy.create_node('tester', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(agent)
    ex.add_node(tester)
    got = []
    tester.create_subscription(AgentCommand, '/agent_1/cmd', got.append, qos.COMMAND)
    pub_state = tester.create_publisher(AgentState, '/agent_1/state', qos.STATE)
    pub_clock = tester.create_publisher(Clock, '/clock', qos.CLOCK)
    pub_mission = tester.create_publisher(MissionMsg, '/mission', qos.MISSION)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.02)

    spin(10, lambda: min(p.get_subscription_count() for p in (pub_state, pub_clock,
                                                              pub_mission)) > 0)
    pub_mission.publish(convert.mission_msg(load('nominal').mission))
    pub_clock.publish(Clock(clock=convert.to_time(12.5)))
    spin(1.0)
    assert agent.controller is None, 'an executor ran a polled subscription'
    assert agent.get_clock().now().nanoseconds == 0
    assert agent.poll() == 2
    assert agent.controller is not None
    assert agent.get_clock().now().nanoseconds == 12_500_000_000

    pub_clock.publish(Clock(clock=convert.to_time(20.0)))
    spin(0.5)
    for tick in (POLL_EVERY + 1, 2 * POLL_EVERY):  # the clock is taken on the second one
        msg = AgentState(tick=tick, agent_id=1)
        msg.header.stamp = convert.to_time(0.01 * tick)
        msg.position.z = 4.5
        pub_state.publish(msg)
        spin(5, lambda tick=tick: got and got[-1].tick == tick)
        assert got and got[-1].tick == tick, f'no answer to tick {tick}'
        want = 12.5 if tick % POLL_EVERY else 20.0
        assert agent.get_clock().now().nanoseconds == int(want * 1e9)
    # the sim's resend of the state it waits for (its answer may have been lost): the same
    # answer again, byte for byte; other bytes with that tick are a replay, never answered
    first = got[-1]
    pub_state.publish(msg)
    spin(5, lambda: len(got) > 2)
    assert len(got) == 3 and got[-1] == first and agent.rejected == 0
    msg.position.z = 9.0
    pub_state.publish(msg)
    spin(1.0)
    assert len(got) == 3 and agent.rejected_by_reason == {'replayed': 1}
    ex.shutdown()
    agent.destroy_node()
    tester.destroy_node()
