"""The seal of the per-tick traffic (swarmlift_sandbox.auth): where the mac sits in the CDR of
every sealed type, that any change of a sealed message is caught, and the key files."""

import os
import subprocess
import sys

import pytest

from swarmlift_sandbox import auth

pytestmark = pytest.mark.ros   # rclpy's serialization (no node, no network)


def sealed_messages():
    from geometry_msgs.msg import Point

    from payload_msgs.msg import AgentCommand, AgentState, Mission, MissionGoal, NeighbourState
    state = AgentState(tick=123456, agent_id=3)
    state.header.frame_id = 'world'
    state.position.x = 1.5
    state.neighbours = [NeighbourState(agent_id=2), NeighbourState(agent_id=4)]
    state.obstacles = [Point(x=6.0, y=11.0, z=10.0)]
    cmd = AgentCommand(tick=7, agent_id=3)
    cmd.force.z = 40.0
    mission = Mission(swarm_size=7, azimuth=-1.0)
    goal = MissionGoal(seq=2, tick=500, stop_count=1, set_down=True)
    goal.stops[:3] = [1.0, 2.0, 5.0]
    return {'/agent_3/state': state, '/agent_3/cmd': cmd, '/mission': mission,
            '/mission/goals': goal, '/mission/goal_requests': goal}


@pytest.mark.parametrize('topic', ['/agent_3/state', '/agent_3/cmd', '/mission',
                                   '/mission/goals', '/mission/goal_requests'])
def test_the_mac_is_the_last_32_bytes_of_every_sealed_type(topic):
    """What auth.Sealer relies on; fails loudly if a message or the CDR layout changes."""
    from rclpy.serialization import deserialize_message, serialize_message
    msg = sealed_messages()[topic]
    msg.seal.run = 0x1234_5678_9abc_def1
    pattern = bytes(range(1, 33))
    msg.seal.mac = list(pattern)
    cdr = serialize_message(msg)
    assert cdr[-auth.MAC_SIZE:] == pattern
    msg.seal.mac = [0] * auth.MAC_SIZE
    sealer = auth.Sealer(auth.new_secret())
    sealed = sealer.seal(topic, serialize_message(msg))
    back = deserialize_message(sealed, type(msg))
    assert bytes(back.seal.mac) == sealed[-auth.MAC_SIZE:]
    assert back.seal.run == msg.seal.run
    assert sealer.genuine(topic, sealed)


def test_any_change_another_topic_or_another_secret_fails():
    from rclpy.serialization import serialize_message
    sealer = auth.Sealer(auth.new_secret())
    for topic, msg in sealed_messages().items():
        sealed = sealer.seal(topic, serialize_message(msg))
        assert sealer.genuine(topic, sealed)
        for i in range(len(sealed)):   # every byte, the mac's own included
            bad = bytearray(sealed)
            bad[i] ^= 0x01
            assert not sealer.genuine(topic, bytes(bad)), (topic, i)
        assert not sealer.genuine(topic, sealed[:-1])
        assert not sealer.genuine(topic, sealed[:auth.MAC_SIZE])
        assert not sealer.genuine(topic.replace('3', '4') if '3' in topic else '/clock',
                                  sealed)
        assert not auth.Sealer(auth.new_secret()).genuine(topic, sealed)
        unsealed = serialize_message(msg)   # a zero mac
        assert not sealer.genuine(topic, unsealed)


def test_key_files(tmp_path):
    key = auth.write_secret(tmp_path / 'k')
    assert key.stat().st_mode & 0o777 == 0o600
    secret = auth.read_secret(key)
    assert len(secret) == auth.KEY_SIZE
    assert auth.read_secret(auth.write_secret(tmp_path / 'k2', secret)) == secret
    os.chmod(key, 0o640)
    with pytest.raises(auth.AuthError, match=f'may be read by others.*chmod 600 {key}'):
        auth.read_secret(key)
    for text, why in (('zz\n', 'not one line of hex'), ('abcd\n', '2 bytes, at least 32')):
        bad = tmp_path / 'bad'
        bad.write_text(text)
        bad.chmod(0o600)
        with pytest.raises(auth.AuthError, match=why):
            auth.read_secret(bad)
    with pytest.raises(auth.AuthError, match='no such key file'):
        auth.read_secret(tmp_path / 'missing')
    assert auth.sealer_from('') is None
    assert auth.new_run_id() & 1 and auth.new_run_id() != auth.new_run_id()


def test_a_bad_key_file_is_refused_before_anything_starts(tmp_path):
    from conftest import ROOT
    key = auth.write_secret(tmp_path / 'k')
    key.chmod(0o644)
    for script, args in (('run_mission', ['nominal', '--run-dir', str(tmp_path / 'run')]),
                         ('sim_node', ['nominal', '--run-dir', str(tmp_path / 'run')]),
                         ('agent_node', ['1'])):
        res = subprocess.run([str(ROOT / 'scripts' / script), *args, '--auth-key', str(key)],
                             capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, (script, res.stdout, res.stderr)
        assert 'may be read by others' in res.stderr and 'chmod 600' in res.stderr, res.stderr
    assert not (tmp_path / 'run').exists()
    res = subprocess.run([sys.executable, '-m', 'swarmlift_sandbox.auth', 'new',
                          str(tmp_path / 'new.key')], capture_output=True, text=True)
    assert res.returncode == 0 and auth.read_secret(tmp_path / 'new.key')
