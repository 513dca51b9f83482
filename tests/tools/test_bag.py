"""Bags (swarmlift_bags): rosbag2's layout, independent readers, summaries, replay, recovery,
damaged bags and outputs that cannot be written."""

import json
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from helpers.runs import NOMINAL, write_bag

from conftest import CASE1_BAG_S, ROOT

# --- bags ---------------------------------------------------------------------------------------


def test_recover_refuses_what_is_no_bag_and_never_overwrites_its_own_input(tmp_path):
    """scripts/recover on a file that is no MCAP file (it wrote an empty "recovered" bag and
    exited 0), on itself as the output (it truncated the bag it read), without arguments or
    on a missing file, on an empty file (a recorder killed before its first write: it made a bag
    of 0 messages) or onto an existing copy without --force (it replaced a whole bag with a
    smaller one): exit 2, one line, no traceback; summary and replay name a non-bag too."""
    def script(*argv):
        return subprocess.run([str(ROOT / 'scripts' / argv[0]), *map(str, argv[1:])],
                              capture_output=True, text=True, timeout=120)

    text_file = tmp_path / 'notes.mcap'
    text_file.write_text('not a bag\n')
    for argv in (('recover', text_file), ('summary', text_file), ('replay', text_file)):
        res = script(*argv)
        assert res.returncode == 2 and 'not an MCAP bag' in res.stderr, (argv, res.stderr)
        assert 'Traceback' not in res.stderr
    assert not (tmp_path / 'notes.recovered.mcap').exists()
    write_bag(tmp_path / 'killed.mcap', False, NOMINAL.read_text())
    before = (tmp_path / 'killed.mcap').read_bytes()
    res = script('recover', tmp_path / 'killed.mcap', tmp_path / 'killed.mcap')
    assert res.returncode == 2 and 'would overwrite' in res.stderr, res.stderr
    assert (tmp_path / 'killed.mcap').read_bytes() == before
    res = script('recover', tmp_path / 'killed.mcap')   # the default name, beside it
    assert res.returncode == 0 and '50 messages on 1 topics' in res.stdout, res.stderr
    assert (tmp_path / 'killed.recovered.mcap').is_file()
    for argv in (('recover',), ('recover', tmp_path / 'missing.mcap')):
        res = script(*argv)
        assert res.returncode == 2 and 'Traceback' not in res.stderr, (argv, res.stderr)
    copy = tmp_path / 'killed.recovered.mcap'
    kept = copy.read_bytes()
    res = script('recover', tmp_path / 'killed.mcap')   # the copy exists: refused
    assert res.returncode == 2 and 'exists already' in res.stderr and '--force' in res.stderr
    assert copy.read_bytes() == kept
    res = script('recover', tmp_path / 'killed.mcap', '--force')
    assert res.returncode == 0 and '50 messages on 1 topics' in res.stdout, res.stderr
    (tmp_path / 'empty.mcap').write_bytes(b'')
    for argv in (('recover', tmp_path / 'empty.mcap'), ('summary', tmp_path / 'empty.mcap')):
        res = script(*argv)
        assert res.returncode == 2 and 'it is empty' in res.stderr, (argv, res.stderr)
        assert 'never finished' not in res.stderr and 'Traceback' not in res.stderr
    assert not (tmp_path / 'empty.recovered.mcap').exists()


def test_a_second_writer_is_refused_and_a_damaged_bag_is_named_as_such(tmp_path, short_bag):
    """scripts/record --out of a bag that exists (the mission's own, say: the two writers
    damaged it, and summary printed an mcap traceback) is refused before anything starts; a
    recorder's writer never opens an existing file. A finished bag with damaged chunks (each
    chunk's CRC is checked as it is read: before, garbage was decoded, and a replay slept on a
    garbage log time) is named as damaged by summary, plot, replay and animate: exit 2."""
    from mcap.reader import make_reader

    from swarmlift_bags.bag import BagWriter
    bag = tmp_path / 'run.mcap'
    write_bag(bag, True, NOMINAL.read_text())
    before = bag.read_bytes()
    res = subprocess.run([str(ROOT / 'scripts' / 'record'), '--out', str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and f'--out {bag}: exists already' in res.stderr, res.stderr
    assert bag.read_bytes() == before
    with pytest.raises(FileExistsError):
        BagWriter(bag, overwrite=False)
    assert bag.read_bytes() == before
    # one byte changed in the records of every chunk; the summary section is intact
    data = bytearray(short_bag.read_bytes())
    with open(short_bag, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    for c in chunks:
        data[c.chunk_start_offset + c.chunk_length - 20] ^= 0xFF
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    for argv in (['summary'], ['plot'], ['replay', '--rate', '100'], ['animate']):
        res = subprocess.run([str(ROOT / 'scripts' / argv[0]), str(damaged), *argv[1:]],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 2 and 'a damaged MCAP file' in res.stderr, (argv, res.stderr)
        # a zstd chunk (the default) fails its decompression, or else its CRC
        assert ('crc validation failed' in res.stderr or 'decompression error' in res.stderr) \
            and 'Traceback' not in res.stderr, argv


def test_outputs_that_cannot_be_written_and_topics_not_in_the_bag_are_refused(short_bag,
                                                                              tmp_path):
    """plot --out-dir, animate --out and simulate --out where nothing can be written (a
    traceback; simulate's after the whole run), and replay --topics of a topic the bag does
    not have (it published nothing, exit 0): exit 2 with the reason, before the work."""
    nowhere = '/proc/no_such_folder'
    for argv, needle in (
            (['plot', short_bag, '--out-dir', nowhere], f'cannot write in {nowhere}'),
            (['animate', short_bag, '--out', f'{nowhere}/a.gif'], f'cannot write in {nowhere}'),
            (['simulate', 'nominal', '--duration', '150', '--out', f'{nowhere}/run.npz'],
             f'cannot write in {nowhere}'),
            (['replay', short_bag, '--topics', '/no_such_topic', '/clock'],
             '--topics: /no_such_topic: not in the bag (it has /agent_1/cmd')):
        t0 = time.monotonic()
        res = subprocess.run([str(ROOT / 'scripts' / argv[0]), *map(str, argv[1:])],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 2 and needle in res.stderr, (argv, res.stderr)
        assert 'Traceback' not in res.stderr, argv
        if argv[0] == 'simulate':   # refused at once, not after 150 s of sim
            assert time.monotonic() - t0 < 20, time.monotonic() - t0
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', '--duration', '0.1',
                          '--out', str(tmp_path / 'new' / 'run.npz'), '--quiet'],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and (tmp_path / 'new' / 'run.npz').is_file(), res.stderr


def test_a_sigterm_ends_a_replay_in_a_long_gap_between_messages(procs, short_bag):
    """At --rate 0.0001 the bag's 10 ms gaps last 100 s: a SIGTERM (rclpy's handler shuts the
    context down, it raises nothing) ended the replay only once the gap was slept."""
    child = procs.start('replay', [str(ROOT / 'scripts' / 'replay'), str(short_bag), '--rate',
                                   '0.0001'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ready, _, _ = select.select([child.popen.stdout], [], [], 90)   # its first line, bounded
    first = child.popen.stdout.readline().decode() if ready else ''
    assert 'topics at 0.0001 times the recorded pace' in first, first   # publishers up: plays
    time.sleep(1.0)   # into the first gap
    assert child.alive()
    procs.signal('replay', signal.SIGTERM)
    out = child.popen.communicate(timeout=10)[0].decode()
    assert 'replay: interrupted after' in out, out


HELPERS = ROOT / 'tests' / 'helpers'


@pytest.mark.ros
@pytest.mark.slow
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


@pytest.mark.ros
@pytest.mark.slow
def test_the_run_folder_is_a_rosbag2_bag_played_at_the_stamps(case1_bag):
    """The run folder opens as a rosbag2 bag (metadata.yaml as rosbag2 writes it),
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
    logged_early, counts, reports, poses = 0, {}, [], {}
    with open(run_dir / 'run.mcap', 'rb') as f:
        for schema, channel, message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic in ('/payload/state', '/payload/transform'):
                poses.setdefault(message.log_time, {})[channel.topic] = message.data
            if channel.topic == '/diagnostics':
                reports.append(b'recorder ' in message.data)
            offset = stamp_offset(schema.name)
            if offset is None:
                continue
            stamp = leading_stamp_ns(message.data, offset)
            if stamp > 0:
                assert message.log_time == stamp, (channel.topic, message.log_time, stamp)
            logged_early += message.log_time < stamp
    assert logged_early == 0
    # the recorder's own reports stay out of its bag: /diagnostics is the sim's status, one a
    # sim second (what a viewer's diagnostics panel shows after a seek is the last of them)
    assert not any(reports) and len(reports) == int(CASE1_BAG_S) + 1, reports
    # marker_rate 30: every 3rd tick of 100 Hz (33 Hz), from tick 0 on
    assert counts['/swarm/markers'] == round(CASE1_BAG_S * 100) // 3 + 1
    # with every scene the payload's frame (what a 3D view follows): its pose at that tick
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message

    from payload_msgs.msg import PayloadState
    both = [v for v in poses.values() if len(v) == 2]
    assert counts['/payload/transform'] == counts['/swarm/markers'] == len(both)
    for pair in both[::100]:
        tf = deserialize_message(pair['/payload/transform'], TransformStamped)
        pose = deserialize_message(pair['/payload/state'], PayloadState).pose
        assert (tf.header.frame_id, tf.child_frame_id) == ('world', 'payload')
        t = tf.transform.translation
        assert (t.x, t.y, t.z) == (pose.position.x, pose.position.y, pose.position.z)
        assert tf.transform.rotation == pose.orientation


@pytest.mark.ros
@pytest.mark.slow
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


@pytest.mark.ros
@pytest.mark.slow
def test_summary_from_bag_equals_launchers(case1_bag):
    run_dir, out = case1_bag
    printed = out[out.index('--- run summary'):].splitlines()[1:14]
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(run_dir / 'run.mcap')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    from_bag = res.stdout.splitlines()[1:14]
    assert from_bag == printed


@pytest.mark.ros
@pytest.mark.slow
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


def _bag_messages(bag, topics):
    from mcap.reader import make_reader
    with open(bag, 'rb') as f:
        return [(c.topic, m.log_time * 1e-9, m.data) for _, c, m in
                make_reader(f).iter_messages(topics=topics, log_time_order=True)]


@pytest.mark.ros
@pytest.mark.alone   # it times the replay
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


def test_summary_says_when_the_mission_never_ended_in_the_bag_and_what_it_misses(short_bag,
                                                                                 tmp_path):
    """A bag cut at half (its sim killed, or its recorder) and recovered: scripts/summary
    still summarizes it, and says that the mission never ended in it (exit 6); a chunk
    lost in the middle shows as the messages missing from it. The whole bag: no note, exit 0."""
    from swarmlift_bags.recovery import recover

    def summary(bag):
        return subprocess.run([str(ROOT / 'scripts' / 'summary'), str(bag)],
                              capture_output=True, text=True, timeout=120)
    res = summary(short_bag)
    assert res.returncode == 0 and 'note:' not in res.stdout, res.stdout + res.stderr
    data = short_bag.read_bytes()
    (tmp_path / 'half.mcap').write_bytes(data[:len(data) // 2])
    recover(tmp_path / 'half.mcap', tmp_path / 'half.recovered.mcap')
    res = summary(tmp_path / 'half.recovered.mcap')
    assert res.returncode == 6 and 'the mission never ended in this bag' in res.stdout, \
        res.stdout + res.stderr
    assert 'run summary: nominal' in res.stdout
