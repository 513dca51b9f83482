"""The live viewer: run_mission --foxglove and replay --foxglove serve the scene over
the Foxglove WebSocket protocol on 127.0.0.1, with the bag's schemas; a replay's namespace can
be joined by scripts/record."""

import json
import os
import pathlib
import re
import socket
import subprocess
import sys
import tempfile
import time

import pytest
from helpers.foxglove_client import free_port
from helpers.runs import TRIO

from conftest import finish, launch

ROOT = pathlib.Path(__file__).resolve().parents[2]
HELPERS = ROOT / 'tests' / 'helpers'
pytestmark = [pytest.mark.ros]


def listening(port: int) -> list[str]:
    """The local addresses (hex, as /proc/net/tcp and tcp6 write them) listening on port."""
    out = []
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        for line in pathlib.Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(':', 1)
            if int(p, 16) == port and state == '0A':
                out.append(addr)
    return out


def client(port: int, seconds: float) -> dict:
    res = subprocess.run([sys.executable, str(HELPERS / 'foxglove_client.py'), str(port),
                          str(seconds)], capture_output=True, text=True, timeout=seconds + 60)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.mark.slow
@pytest.mark.parametrize('record', [True, False], ids=['recorder forwards', 'relay node'])
def test_run_mission_serves_the_scene_live_to_a_foxglove_client(procs, tmp_path, record):
    """The recorder forwards what it records; with --no-record a relay node does."""
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from payload_msgs.msg import PayloadState
    from swarmlift import scenario
    from swarmlift_ros.msgtypes import schema_text
    from swarmlift_sandbox.runfolder import RunFolder
    from swarmlift_viewer import viewer
    port = free_port()
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '8', '--max-speed', '1',
                                       '--foxglove', str(port),
                                       *([] if record else ['--no-record'])], run_dir)
    deadline = time.monotonic() + 60   # once the mission flies
    while RunFolder(run_dir).status().get('sim_time', 0.0) < 0.5:
        assert time.monotonic() < deadline and child.alive()
        time.sleep(0.1)
    got = client(port, 3.0)
    assert listening(port) == ['0100007F'], 'the server must listen on 127.0.0.1 only'
    out = finish(child, 120)
    assert set(got['channels']) == set(viewer.TOPICS)
    # the server's clock is the sim time the messages are logged at, never going back
    assert 'time' in got['capabilities'] and len(got['times']) > 10, got['capabilities']
    assert got['times'] == sorted(got['times']) and 0.5e9 <= got['times'][-1] <= 8.5e9
    for topic, (encoding, name, schema_encoding, schema) in got['channels'].items():
        assert (encoding, name, schema_encoding) == ('cdr', viewer.TOPICS[topic], 'ros2msg')
        assert schema == schema_text(name)   # the bag's schema: any Foxglove panel decodes it
    # at 1x for 3 s: the scene at 33 sim Hz, the payload at 100 Hz (the launcher's default),
    # each thinned to LIVE_RATE per wall second for the live view
    for topic in ('/swarm/markers', '/payload/state'):
        assert 2 * viewer.LIVE_RATE <= got['counts'][topic] <= 3 * viewer.LIVE_RATE + 3, \
            got['counts']
    scene = deserialize_message(bytes.fromhex(got['first']['/swarm/markers']), MarkerArray)
    assert {m.ns for m in scene.markers} >= {'payload', 'cables', 'agents', 'goal'}
    # the trails (scene.SLOW) come in the largest frames; the goal in every one
    slow = deserialize_message(bytes.fromhex(got['largest']['/swarm/markers']), MarkerArray)
    assert {m.ns for m in slow.markers} >= {'payload', 'cables', 'agents', 'goal', 'trails'}
    state = deserialize_message(bytes.fromhex(got['first']['/payload/state']), PayloadState)
    # log time = the message's own stamp (sim time), as in the bags
    first, _ = got['span']['/payload/state']
    assert state.goal_distance > 0 and state.azimuth_target == pytest.approx(
        scenario.load(TRIO).mission.azimuth)
    assert first == state.header.stamp.sec * 10**9 + state.header.stamp.nanosec
    assert 'viewer: served' in out
    log = (run_dir / ('recorder.log' if record else 'viewer.log')).read_text()
    m = re.search((r'(\d+) messages to the live view' if record else r'forwarded (\d+) messages')
                  + r' \((\d+) dropped.*?; (\d+) thinned', log)
    assert m and int(m.group(1)) > 300 and int(m.group(2)) == 0 and int(m.group(3)) > 300, log
    assert (run_dir / 'run.mcap').exists() == record and \
        (run_dir / 'viewer.log').exists() != record
    # the server is gone with the mission
    deadline = time.monotonic() + 10
    while listening(port) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not listening(port)


def test_foxglove_port_taken_or_out_of_range_is_refused(tmp_path):
    import glob
    folders = set(glob.glob(f'{tempfile.gettempdir()}/swarmlift-viewer-*'))
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        res = subprocess.run([str(ROOT / 'scripts' / 'run_mission'), 'nominal', '--duration',
                              '1', '--foxglove', str(port), '--run-dir', str(tmp_path / 'a')],
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and f'cannot serve on 127.0.0.1:{port}' in res.stderr, res.stderr
    assert not (tmp_path / 'a').exists()   # nothing started, nothing left
    assert set(glob.glob(f'{tempfile.gettempdir()}/swarmlift-viewer-*')) == folders
    res = subprocess.run([str(ROOT / 'scripts' / 'run_mission'), 'nominal', '--foxglove',
                          '80'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and 'the port must be 1024..65535' in res.stderr, res.stderr


@pytest.mark.slow
def test_a_replay_is_served_and_its_namespace_joined_by_record(short_bag, procs, tmp_path):
    """scripts/replay --run-dir: in a namespace of its own (the test's isolation mark taken
    away, so that it makes one, as from a user's shell), which scripts/record --join enters;
    --foxglove serves the same messages."""
    from mcap.reader import make_reader

    from swarmlift_sandbox import isolation
    topics = ['/payload/state', '/swarm/markers']
    port = free_port()
    run_dir = tmp_path / 'replay'
    env = {isolation.MARK: ''}   # (procs.start adds to the test's environment)
    replay = procs.start('replay', [
        str(ROOT / 'scripts' / 'replay'), str(short_bag), '--topics', *topics, '--run-dir',
        str(run_dir), '--foxglove', str(port), '--wait-for-subscribers', '1', '--wait', '60'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not (run_dir / 'env.json').exists():
        assert time.monotonic() < deadline and replay.alive()
        time.sleep(0.05)
    replay_ns = json.loads((run_dir / 'env.json').read_text())['namespaces']['net']
    assert replay_ns != os.readlink('/proc/self/ns/net')   # a namespace of its own
    recorded = tmp_path / 'rec.mcap'
    rec = procs.start('record', [str(ROOT / 'scripts' / 'record'), '--join', str(run_dir),
                                 '--out', str(recorded), '--topics', *topics], env=env,
                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    got = client(port, 60.0)   # until the replay ends and its server closes
    out = replay.popen.communicate(timeout=120)[0].decode()
    assert replay.popen.returncode == 0, out
    rec.popen.send_signal(2)
    rec_out = rec.popen.communicate(timeout=60)[0].decode()
    assert rec.popen.returncode == 0, rec_out

    def counts(bag):
        with open(bag, 'rb') as f:
            summary = make_reader(f).get_summary()
        return {summary.channels[c].topic: n for c, n in
                summary.statistics.channel_message_counts.items()
                if summary.channels[c].topic in topics}

    want = counts(short_bag)
    assert counts(recorded) == want, rec_out      # the joined recorder took every message
    with open(recorded, 'rb') as f:               # and nothing else (/clock: for its time)
        assert {c.topic for c in make_reader(f).get_summary().channels.values()} == \
            set(topics)
    assert got['counts'] == want, out             # and the viewer was given every one


def test_the_shipped_foxglove_layout_names_only_what_the_swarm_publishes():
    """The shipped layout (swarmlift_viewer/foxglove): every panel of the tree configured and
    titled for both apps, every topic one the viewer serves and the recorder records, every
    plotted field one the message has (against its header stamp, or a whole array against its
    index, which takes any swarm size), the 3D view following the payload's frame, which the
    sim publishes."""
    import re

    from swarmlift_bags.recording import BASE_TOPICS
    from swarmlift_ros.convert import message_class
    from swarmlift_ros.msgtypes import stamp_offset
    from swarmlift_viewer import viewer
    doc = json.loads((ROOT / 'swarmlift_viewer' / 'foxglove' / 'swarmlift_layout.json')
                     .read_text())
    leaves = []

    def walk(node):
        if isinstance(node, str):
            leaves.append(node)
        else:
            walk(node['first'])
            walk(node['second'])

    walk(doc['layout'])
    assert sorted(leaves) == sorted(doc['configById'])
    served = set(viewer.TOPICS) & set(BASE_TOPICS)
    cfg = doc['configById']
    assert set(cfg['3D!scene']['topics']) == {'/swarm/markers'} <= served
    from swarmlift_ros import convert
    assert cfg['3D!scene']['followTf'] == convert.PAYLOAD_FRAME
    assert viewer.TOPICS['/payload/transform'] == 'geometry_msgs/msg/TransformStamped'
    assert '/payload/transform' in served
    assert cfg['DiagnosticSummary!diagnostics']['topicToRender'] in served
    assert cfg['RawMessages!events']['topicPath'] in served
    assert cfg['RawMessages!goals']['topicPath'] == '/mission/goals' in served
    plotted = 0
    for panel, conf in cfg.items():
        if not panel.startswith('Plot!'):
            continue
        assert conf['lichtblickPanelTitle'] == conf['foxglovePanelTitle'] != '', panel
        for path in conf['paths']:
            m = re.fullmatch(r'(/[\w/]+)\.(\w+)(?:\[(\d+|:)\])?', path['value'])
            assert m, path['value']
            topic, field, index = m.groups()
            assert topic in served, path['value']
            type_name = viewer.TOPICS[topic]
            fields = message_class(type_name).get_fields_and_field_types()
            assert field in fields, path['value']
            assert (index is not None) == fields[field].startswith('sequence<'), path['value']
            assert (index == ':') == (conf['xAxisVal'] == 'index'), path['value']
            assert path['timestampMethod'] == 'headerStamp' and stamp_offset(type_name) == 4
            plotted += 1
    assert plotted >= 6


def test_a_forwarder_never_blocks_its_caller_thins_and_survives_the_server(tmp_path):
    """A server that takes nothing: the forwarder buffers PENDING_MAX, then drops (counted) and
    returns at once; the frequent topics go at most LIVE_RATE a wall second, the sparse whole;
    a server that goes away ends the forwarding, not the caller."""
    from swarmlift_viewer import viewer
    path = str(tmp_path / 's.sock')
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    out = viewer.Forwarder(path)   # no thinning
    conn, _ = server.accept()
    cid = out.advertise('/payload/state', 'payload_msgs/msg/PayloadState', 'x')
    big = b'\0' * 100_000
    start = time.monotonic()
    for _ in range(200):   # 20 MB, 5 times what it holds
        out.send(cid, 1, big)
    assert time.monotonic() - start < 2.0
    assert out.dropped > 0 and out.sent + out.dropped == 200 and out.alive
    assert len(out.pending) <= viewer.PENDING_MAX + 200_000
    conn.close()
    server.close()
    for _ in range(5):
        out.send(cid, 1, big)
        out.flush()
    assert not out.alive   # the server is gone: no exception, nothing more sent
    out.close()

    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    path2 = str(tmp_path / 't.sock')
    server.bind(path2)
    server.listen(1)
    thin = viewer.Forwarder(path2, max_rate=viewer.LIVE_RATE)
    conn, _ = server.accept()
    frequent = thin.advertise('/swarm/markers', 'visualization_msgs/msg/MarkerArray', 'x')
    sparse = thin.advertise('/sim/events', 'payload_msgs/msg/SimEvent', 'x')
    for _ in range(100):   # in far less than a wall second
        thin.send(frequent, 1, b'm')
        thin.send(sparse, 1, b'e')
    assert thin.sent == 100 + 1 and thin.thinned == 99
    thin.close()
    conn.close()
    server.close()


@pytest.mark.slow
def test_the_server_ends_with_a_sigkilled_launcher(procs, tmp_path):
    """A SIGKILLed launcher cannot stop its Foxglove server: the server, outside the mission's
    namespace, sees its starter gone and ends within a second or two, socket folder and all."""
    import glob
    import signal

    from swarmlift_sandbox.runfolder import RunFolder
    folders = set(glob.glob(f'{tempfile.gettempdir()}/swarmlift-viewer-*'))
    port = free_port()
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '60', '--max-speed', '1',
                                       '--foxglove', str(port)], run_dir)
    deadline = time.monotonic() + 60
    run = RunFolder(run_dir)
    while not listening(port) or run.status().get('sim_time', 0.0) < 0.5:   # flying
        assert time.monotonic() < deadline and child.alive()
        time.sleep(0.1)
    launcher = run.env()['launcher_pid']
    nodes = list(run.pids().values())
    servers = [int(p.parent.name) for p in pathlib.Path('/proc').glob('[0-9]*/cmdline')
               if b'swarmlift_viewer.viewer\0serve' in p.read_bytes()
               and f'--parent\0{launcher}\0'.encode() in p.read_bytes() + b'\0']
    assert len(servers) == 1, servers
    os.kill(launcher, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while (pathlib.Path(f'/proc/{servers[0]}').exists() or listening(port)) and \
            time.monotonic() < deadline:
        time.sleep(0.1)
    assert not listening(port)
    stat = pathlib.Path(f'/proc/{servers[0]}/stat')
    assert not stat.exists() or stat.read_text().split()[2] == 'Z'   # ended (a zombie at most)
    assert set(glob.glob(f'{tempfile.gettempdir()}/swarmlift-viewer-*')) == folders
    # the mission's own processes end through their guards (SIGTERM, SIGKILL 10 s later)
    deadline = time.monotonic() + 30
    while any(pathlib.Path(f'/proc/{pid}/stat').exists() and
              pathlib.Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
              for pid in nodes) and time.monotonic() < deadline:
        time.sleep(0.2)
    child.popen.wait(timeout=30)
