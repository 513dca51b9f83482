"""Recording, replay and analysis of bags (issue 6): independent readers, rosbag2's layout,
replay timing, signals and recovery, summary and figures from a bag alone."""

import json
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import CASE1_BAG_S, launch

ROOT = pathlib.Path(__file__).resolve().parents[1]
HELPERS = ROOT / 'tests' / 'helpers'
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _mcap_reader(path):
    from mcap.reader import make_reader
    f = open(path, 'rb')
    return f, make_reader(f)


def test_independent_readers_decode_every_message_without_gaps(case1_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    bag = case1_bag[0] / 'run.mcap'
    ticks: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        total = 0
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            total += 1
            if hasattr(msg, 'tick'):
                ticks.setdefault(conn.topic, []).append(msg.tick)
        assert total == reader.message_count
    with open(bag, 'rb') as f:
        decoded = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()])
                      .iter_decoded_messages())
    assert decoded == total
    n_ticks = round(CASE1_BAG_S * 100)  # at 100 Hz
    for k in range(1, 8):
        # the sim published every tick's state (and a final one): none missing, in order
        assert ticks[f'/agent_{k}/state'] == list(range(n_ticks + 1))
        cmd = ticks[f'/agent_{k}/cmd']
        # each agent answered every tick once (the intruder's rejected ones also show on k=2)
        assert set(range(n_ticks)) <= set(cmd)
    assert ticks['/payload/state'] == list(range(n_ticks + 1))


def test_the_run_folder_is_a_rosbag2_bag_played_at_the_stamps(case1_bag):
    """Issue 14: the run folder opens as a rosbag2 bag (metadata.yaml as rosbag2 writes it),
    and every message whose type has a stamp is logged at it (a player shows it at its own
    sim time, not at the recorder's last /clock): the scene at 30 sim Hz among them."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from swarmlift_bags.bag import read_metadata
    from swarmlift_ros.msgtypes import leading_stamp_ns, stamp_offset
    run_dir = case1_bag[0]
    side = yaml.safe_load((run_dir / 'metadata.yaml').read_text())
    assert side == read_metadata(run_dir / 'run.mcap')
    info = side['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['run.mcap'] and info['storage_identifier'] == 'mcap'
    with AnyReader([run_dir]) as reader:   # the folder, as ros2 bag play takes it
        assert reader.message_count == info['message_count'] > 0
        topics = {c.topic for c in reader.connections}
    assert '/swarm/markers' in topics
    logged_early, counts, reports = 0, {}, []
    with open(run_dir / 'run.mcap', 'rb') as f:
        for schema, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/diagnostics' and b'recorder ' in message.data:
                reports.append(message.log_time)
            offset = stamp_offset(schema.name)
            if offset is None:
                continue
            stamp = leading_stamp_ns(message.data, offset)
            if stamp > 0:
                assert message.log_time == stamp, (channel.topic, message.log_time, stamp)
            logged_early += message.log_time < stamp
    assert logged_early == 0
    # the recorder's own reports, ten a wall second, are stamped with the sim time of its
    # newest /clock (it runs no executor, so no ROS clock of its own), up to the run's end
    assert len(reports) > 20 and reports == sorted(reports)
    assert reports[-1] >= (CASE1_BAG_S - 1) * 1e9, reports[-5:]
    # marker_rate 30: every 3rd tick of 100 Hz (33 Hz), from tick 0 on
    assert counts['/swarm/markers'] == round(CASE1_BAG_S * 100) // 3 + 1


def test_layout_is_rosbag2s(case1_bag):
    from mcap.reader import make_reader
    bag = case1_bag[0] / 'run.mcap'
    with open(bag, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2'
    assert summary.chunk_indexes and summary.statistics.message_count > 0
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) >= {'payload_msgs/msg/AgentState', 'payload_msgs/msg/AgentCommand',
                            'payload_msgs/msg/PayloadState', 'rosgraph_msgs/msg/Clock',
                            'visualization_msgs/msg/MarkerArray', 'payload_msgs/msg/SimEvent'}
    sep = '=' * 80
    text = schemas['payload_msgs/msg/AgentState'].data.decode()
    assert all(s.encoding == 'ros2msg' for s in schemas.values())
    own = (ROOT / 'payload_msgs/msg/AgentState.msg').read_text().rstrip('\n')
    assert text.startswith(own)
    # nested definitions depth-first, each once
    nested = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert nested == ['std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/Point',
                      'geometry_msgs/Vector3', 'payload_msgs/NeighbourState',
                      'payload_msgs/Seal']
    assert text.count(sep) == len(nested)
    assert f'{sep}\nMSG: payload_msgs/NeighbourState\n' in text
    for ch in summary.channels.values():
        assert ch.message_encoding == 'cdr'
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
        qos = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert isinstance(qos, list) and qos and qos[0]['reliability'] == 'reliable'
    mission = [c for c in summary.channels.values() if c.topic == '/mission'][0]
    assert yaml.safe_load(mission.metadata['offered_qos_profiles'])[0]['durability'] == \
        'transient_local'
    info = yaml.safe_load(meta['rosbag2']['serialized_metadata'])['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    stats = summary.statistics.channel_message_counts
    assert counts == {summary.channels[cid].topic: n for cid, n in stats.items()}
    assert 'swarmlift.scenario' in info['custom_data']


def test_summary_from_bag_equals_launchers(case1_bag):
    run_dir, out = case1_bag
    printed = out[out.index('--- run summary'):].splitlines()[1:14]
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(run_dir / 'run.mcap')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    from_bag = res.stdout.splitlines()[1:14]
    assert from_bag == printed


def test_a_bag_shorter_than_one_output_period_still_gives_a_summary(case1_bag, tmp_path):
    """What a recorder killed soon after its start leaves (the chaos campaign found one: ticks
    871-873 only, no tick of the 10 Hz output grid): sampled at every tick it holds."""
    from mcap.reader import make_reader

    from swarmlift_bags.bag import BagWriter, custom_data
    from swarmlift_bags.summary import bag_summary, load_bag
    from swarmlift_ros.msgtypes import leading_stamp
    run_dir, _ = case1_bag
    src = run_dir / 'run.mcap'
    short = tmp_path / 'short.mcap'
    writer = BagWriter(short, compression='none', custom_data=custom_data(src))
    with open(src, 'rb') as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in ('/clock', '/mission', '/diagnostics', '/sim/events',
                                 '/swarm/markers') or \
                    not 871 <= round(leading_stamp(message.data) * 100) <= 873:
                continue
            if channel.topic not in writer.topics:
                writer.add_topic(channel.topic, schema.name, [])
            writer.write(channel.topic, message.data, message.log_time, message.publish_time)
    writer.finish()
    traj, _ = load_bag(short)
    assert np.allclose(traj['t'], [8.71, 8.72, 8.73])
    assert bag_summary(short).duration == pytest.approx(0.02)


def test_plots_from_bag(case1_bag, tmp_path):
    run_dir, _ = case1_bag
    res = subprocess.run([str(ROOT / 'scripts' / 'plot'), str(run_dir / 'run.mcap'),
                          '--out-dir', str(tmp_path)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    pngs = sorted(tmp_path.glob('*.png'))
    assert [p.name for p in pngs] == sorted(['payload_trajectory.png', 'swarm_trajectory.png',
                                             'attitude.png', 'angular_velocity.png',
                                             'cable_tensions.png'])
    for p in pngs:
        assert p.stat().st_size > 20_000 and p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def _bag_messages(bag, topics):
    from mcap.reader import make_reader
    with open(bag, 'rb') as f:
        return [(c.topic, m.log_time * 1e-9, m.data) for _, c, m in
                make_reader(f).iter_messages(topics=topics, log_time_order=True)]


@pytest.mark.parametrize('rate', [1.0, 4.0])
def test_replay_reproduces_messages_and_timing(short_bag, procs, tmp_path, rate):
    topics = ['/payload/state', '/agent_1/state']
    out = tmp_path / 'got.jsonl'
    listener = procs.start('listener', [
        sys.executable, str(HELPERS / 'raw_listener.py'), str(out),
        'payload_msgs/msg/PayloadState:/payload/state',
        'payload_msgs/msg/AgentState:/agent_1/state'], stdout=subprocess.PIPE)
    assert listener.popen.stdout.readline().strip() == b'ready'
    # the listener's two subscriptions matched before the first message: a busy machine can
    # match one topic long before the other (this test lost /agent_1/state's first messages)
    res = subprocess.run([sys.executable, '-m', 'swarmlift_bags.replay', str(short_bag),
                          '--rate', str(rate), '--topics', *topics, '--wait-for-subscribers', '1',
                          '--wait', '60'], capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    listener.popen.wait(timeout=60)
    got = [json.loads(line) for line in out.read_text().splitlines()]
    want = _bag_messages(short_bag, topics)
    for topic in topics:
        g = [bytes.fromhex(h) for _, t, h in got if t == topic]
        w = [d for t, _, d in want if t == topic]
        assert g == w, topic  # identical messages, in order
    # timing: receive time against recorded log time has slope 1 / rate (within 5 %)
    recv = np.array([r for r, t, _ in got if t == '/payload/state'])
    logt = np.array([lt for t, lt, _ in want if t == '/payload/state'])
    slope = np.polyfit(logt, recv, 1)[0]
    assert slope == pytest.approx(1.0 / rate, rel=0.05)


def test_recorder_finishes_on_sigint_sigterm_and_recovers_after_sigkill(procs, tmp_path):
    import os

    from rosbags.highlevel import AnyReader

    from swarmlift_bags.bag import recover
    run_dir = tmp_path / 'run'
    # the test ends the mission itself; paced, so that what the recorders see in a wall
    # second is the same on any machine (uncapped, a CI machine flew 4 s of sim time while
    # the killed recorder matched the payload topic: 182 payload states in its bag)
    child = launch(procs, 'launcher', ['nominal', '--duration', '150', '--max-speed', '2',
                                       '--no-record'], run_dir)

    def recorder(name):
        return procs.start(f'rec_{name}', [
            sys.executable, '-m', 'swarmlift_bags.recorder', '--out',
            str(tmp_path / f'{name}.mcap')],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

    def stopped(name, rec):
        out, _ = rec.popen.communicate(timeout=30)
        assert rec.popen.returncode == 0, out
        assert b'/payload/state' in out  # the per-topic counts, and when each began
        import re
        firsts = [float(t) for t in re.findall(rb'first +([0-9.]+) s after start', out)]
        assert len(firsts) == out.count(b'\n  /') and 0 < min(firsts) < 120, out

    from swarmlift_sandbox.runfolder import RunFolder
    deadline = time.monotonic() + 90
    while RunFolder(run_dir).status().get('sim_time', 0.0) < 1.0:  # the mission flies
        assert time.monotonic() < deadline
        time.sleep(0.2)

    def fly(seconds, *recording):
        """Until the sim paces on each recorder (its bag has every pacing topic, the payload
        state among them: a file's size said nothing of that, 149 payload states were seen
        after 4 s), then until the mission has flown this much further."""
        deadline = time.monotonic() + 120
        pids = [procs.children[f'rec_{name}'].pid for name in recording]
        while not all(any(f'recorder {pid}: ' in ln and 'its bag is waited for' in ln
                          for ln in (run_dir / 'sim.log').read_text().splitlines())
                      for pid in pids):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        t0 = RunFolder(run_dir).status().get('sim_time', 0.0)
        deadline = time.monotonic() + 120
        while RunFolder(run_dir).status().get('sim_time', 0.0) < t0 + seconds:
            assert time.monotonic() < deadline
            time.sleep(0.2)

    # SIGTERM: a finished file
    term = recorder('term')
    fly(4.0, 'term')
    procs.signal('rec_term', signal.SIGTERM)
    stopped('term', term)
    # SIGINT and SIGKILL at the same moment: the killed one against the finished one
    rec_int, rec_kill = recorder('int'), recorder('kill')
    fly(6.0, 'int', 'kill')
    procs.signal('rec_kill', signal.SIGKILL)
    procs.signal('rec_int', signal.SIGINT)
    stopped('int', rec_int)
    rec_kill.popen.wait(timeout=10)
    # the sim notes the killed recorder's silence after recorder_timeout (1 s) of it; the
    # mission ends only then (the SIGINTed recorder's drain ends in about 1 s now)
    deadline = time.monotonic() + 60
    while not any(f'recorder {rec_kill.pid}: ' in ln and 'no longer waited for' in ln
                  for ln in (run_dir / 'sim.log').read_text().splitlines()):
        assert time.monotonic() < deadline, (run_dir / 'sim.log').read_text()[-2000:]
        time.sleep(0.2)
    os.kill(child.pid, signal.SIGINT)
    child.popen.communicate(timeout=60)
    def last_tick(path):
        with AnyReader([path]) as r:  # finished and indexed
            conns = [c for c in r.connections if c.topic == '/payload/state']
            assert sum(c.msgcount for c in conns) > 200
            return max(r.deserialize(raw, c.msgtype).tick for c, _, raw in r.messages(conns))

    last = {name: last_tick(tmp_path / f'{name}.mcap') for name in ('int', 'term')}
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    with open(tmp_path / 'kill.mcap', 'rb') as f, pytest.raises(McapError):
        make_reader(f).get_summary()  # never finished: no footer, no summary
    got = recover(tmp_path / 'kill.mcap', tmp_path / 'fixed.mcap')
    with AnyReader([tmp_path / 'fixed.mcap']) as r:
        assert sum(c.msgcount for c in r.connections) == sum(got.values())
    fixed = last_tick(tmp_path / 'fixed.mcap')
    # Lost: what came after the last chunk flush (0.25 s wall) plus what DDS still held for the
    # recorder. Back-pressure bounds the second: the lock-step sim runs at most recorder_lead
    # (0.5 s) ahead of the slowest recorder, and stops there until a killed one has been silent
    # for recorder_timeout. The sim logs the sim time at which it stopped waiting for the
    # killed recorder: the sim time of the kill. Bound: 1.5 s of sim time (150 ticks).
    # (The recorder stopped with SIGINT drains for up to 2 s more, so it ends later.)
    kill_name = f'recorder {rec_kill.pid}: '
    line = next(ln for ln in (run_dir / 'sim.log').read_text().splitlines()
                if kill_name in ln and 'no longer waited for' in ln)
    at_kill = round(float(line.rsplit('t = ', 1)[1].split()[0]) * 100)
    print(f'SIGKILL lost the last {at_kill - fixed} ticks (of {at_kill})')
    assert at_kill - 150 <= fixed <= at_kill <= last['int'], (fixed, at_kill, last)


@pytest.mark.ros
def test_a_recorder_with_nothing_left_to_take_ends_at_once_on_sigint(procs, tmp_path):
    """Its drain waits for 0.3 s without a message of the swarm: the reports on /diagnostics
    (its own, ten a second) do not count (they did: every recorder's end took DRAIN_MAX)."""
    from swarmlift_bags.recorder import DRAIN_MAX
    rec = procs.start('rec', [sys.executable, '-m', 'swarmlift_bags.recorder', '--out',
                              str(tmp_path / 'idle.mcap')],
                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not (tmp_path / 'idle.mcap').exists():
        assert time.monotonic() < deadline
        time.sleep(0.1)
    time.sleep(1.0)   # it reports, and takes its own reports
    t0 = time.monotonic()
    procs.signal('rec', signal.SIGINT)
    out, _ = rec.popen.communicate(timeout=30)
    took = time.monotonic() - t0
    assert rec.popen.returncode == 0, out
    assert b'/diagnostics' in out        # it did record reports
    assert took < DRAIN_MAX / 2, took    # 10.6 s before the fix, 0.9 here after


def test_recorder_progress_is_the_oldest_pacing_topic():
    # back-pressure: the sim waits for the slowest queue of a recorder, never for commands
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from payload_msgs.msg import AgentState
    from swarmlift_bags.recorder import paces_the_sim
    from swarmlift_ros.msgtypes import leading_stamp
    assert leading_stamp(serialize_message(Clock(clock=Time(sec=12, nanosec=500_000_000)))) \
        == 12.5
    state = AgentState()
    state.header.stamp = Time(sec=3, nanosec=10_000_000)
    assert leading_stamp(serialize_message(state)) == pytest.approx(3.01, abs=1e-12)
    assert paces_the_sim('/agent_12/state') and paces_the_sim('/clock')
    assert not paces_the_sim('/agent_1/cmd') and not paces_the_sim('/sim/events')
    # the recorder's progress on a pacing topic is the stamp it logs the message at
    from swarmlift_bags.recorder import swarm_topics
    from swarmlift_ros.msgtypes import stamp_offset
    paced = {topic: type_name for topic, type_name in swarm_topics(3).items()
             if paces_the_sim(topic)}
    assert len(paced) == 5 and all(stamp_offset(t) == 4 for t in paced.values())


def test_animate_draws_the_scene_of_a_bag(case1_bag, tmp_path):
    """scripts/animate: a still frame at a given sim time and a GIF of a stretch of the run,
    drawn from the bag's /swarm/markers; wrong outputs and bags without the scene refused."""
    from PIL import Image

    from swarmlift_bags.bag import BagWriter
    run_dir, _ = case1_bag
    tool = str(ROOT / 'scripts' / 'animate')
    res = subprocess.run([tool, str(run_dir), '--frame', '30', '--out', str(tmp_path / 'f.png')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and 't = 30.00 s' in res.stdout, res.stderr
    assert (tmp_path / 'f.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    res = subprocess.run([tool, str(run_dir / 'run.mcap'), '--from', '10', '--to', '12',
                          '--fps', '5', '--speed', '1', '--out', str(tmp_path / 'a.gif')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    with Image.open(tmp_path / 'a.gif') as gif:
        assert gif.n_frames == 11   # 10.0, 10.2, ... 12.0 s
    for bad in (['--out', str(tmp_path / 'a.txt')], ['--fps', '0'],
                ['--frame', '3', '--out', str(tmp_path / 'x.gif')]):
        res = subprocess.run([tool, str(run_dir), *bad], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == 2 and 'animate: error' in res.stderr, (bad, res.stderr)
    empty = tmp_path / 'empty.mcap'
    BagWriter(empty).finish()
    res = subprocess.run([tool, str(empty)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and 'no /swarm/markers' in res.stderr, res.stderr


def test_animate_holds_the_slow_markers_between_the_frames_that_carry_them(case1_bag):
    """A scene message carries the goal, obstacles and trails only every TRAIL_EVERY s; a
    frame drawn between two of them still shows them, as a viewer keeps them."""
    from swarmlift_plots import animate
    from swarmlift_ros import scene
    run_dir, _ = case1_bag
    frames = animate.scene_frames(run_dir / 'run.mcap', 30.1, 30.2)
    assert len(frames) >= 3
    for t, markers in frames:
        assert {m.ns for m in markers} >= set(scene.SLOW) | {'payload', 'cables'}, t
        assert len({(m.ns, m.id) for m in markers}) == len(markers)


def test_a_recorder_that_reports_but_does_not_move_holds_the_sim_for_a_bounded_time():
    """Back-pressure (sim_node.backpressure): the sim waits on a recorder more than the lead
    behind; one silent for the timeout, or whose bag stands still for the stall while the sim
    waits on it, is no longer waited for; time the sim did not run (a jump between two looks)
    is not waiting; a recorder that moves is waited for again and again."""
    from sim_node.backpressure import STALL_STEP, RecorderPacing
    said = []
    p = RecorderPacing(0.5, 1.0, said.append, said.append, stall=2.0)
    p.heard({'r': 1.0}, 0.0)
    assert not p.behind(1.4, 0.0) and p.behind(1.6, 0.0)
    for i in range(1, 15):   # it reports (0.1 s apart) but its bag stays at 1.0: 1.4 s
        p.heard({'r': 1.0}, 0.1 * i)
        assert p.behind(1.6, 0.1 * i), i
    p.heard({'r': 1.0}, 15.0)       # the sim did not run for 13.6 s: one step of waiting
    assert p.behind(1.6, 15.0)
    for i in range(1, 4):            # 1.9 s of waiting
        p.heard({'r': 1.0}, 15.0 + 0.1 * i)
        assert p.behind(1.6, 15.0 + 0.1 * i), i
    p.heard({'r': 1.0}, 15.5)
    p.behind(1.6, 15.5)
    assert 'r' not in p.recorders and 'stood at t = 1.00 s for 2.0 s' in said[-1], said
    assert not p.behind(1.6, 15.6)
    q = RecorderPacing(0.5, 1.0, said.append, said.append, stall=2.0)
    t = 1.6
    for i in range(100):    # it moves, slowly: 10 s of waiting in all, never dropped
        now = 0.1 * i
        q.heard({'r': 1.0 + 0.001 * i}, now)
        assert q.behind(t, now) and 'r' in q.recorders, i
    assert 0 < STALL_STEP <= 0.2
