"""The tick path's own CDR codec (swarmlift_ros.wire) against rclpy's serialization: every field,
both ways, every shape the sim sends; so a changed message definition, CDR layout or pinned
rclpy fails here, loudly, and never in flight."""

import math
import random
import re
import struct

import numpy as np
import pytest

from swarmlift_ros import wire

pytestmark = pytest.mark.ros   # rclpy's serialization (no node, no network)

FLOATS = [0.0, -0.0, 1.5, -2.25, 1e-300, 5e-324, 1.7976931348623157e308, math.pi, 123456.789,
          math.inf, -math.inf]


def _f(rng):
    return rng.choice(FLOATS) if rng.random() < 0.2 else rng.uniform(-1e3, 1e3)


def _v(rng):
    return (_f(rng), _f(rng), _f(rng))


def random_state(rng, n_nb, n_ob, frame):
    from geometry_msgs.msg import Point

    from payload_msgs.msg import AgentState, NeighbourState
    m = AgentState(tick=rng.randrange(2 ** 64), agent_id=rng.randrange(2 ** 32),
                   goals=rng.randrange(2 ** 32))
    m.header.stamp.sec = rng.randrange(-2 ** 31, 2 ** 31)
    m.header.stamp.nanosec = rng.randrange(2 ** 32)
    m.header.frame_id = frame
    m.position.x, m.position.y, m.position.z = _v(rng)
    m.velocity.x, m.velocity.y, m.velocity.z = _v(rng)
    for _ in range(n_nb):
        s = NeighbourState(agent_id=rng.randrange(2 ** 32))
        s.position.x, s.position.y, s.position.z = _v(rng)
        s.velocity.x, s.velocity.y, s.velocity.z = _v(rng)
        m.neighbours.append(s)
    m.obstacles = [Point(x=x, y=y, z=z) for x, y, z in (_v(rng) for _ in range(n_ob))]
    m.seal.run = rng.randrange(2 ** 64)
    m.seal.mac = [rng.randrange(256) for _ in range(32)]
    return m


def random_command(rng, frame):
    from payload_msgs.msg import AgentCommand
    m = AgentCommand(tick=rng.randrange(2 ** 64), agent_id=rng.randrange(2 ** 32))
    m.header.stamp.sec = rng.randrange(-2 ** 31, 2 ** 31)
    m.header.stamp.nanosec = rng.randrange(2 ** 32)
    m.header.frame_id = frame
    m.force.x, m.force.y, m.force.z = _v(rng)
    m.centre.x, m.centre.y, m.centre.z = _v(rng)
    m.seal.run = rng.randrange(2 ** 64)
    m.seal.mac = [rng.randrange(256) for _ in range(32)]
    return m


def _xyz(m):
    return (m.x, m.y, m.z)


def _same_floats(a, b):
    """Bit for bit (0.0 and -0.0 differ)."""
    return struct.pack(f'<{len(a)}d', *a) == struct.pack(f'<{len(b)}d', *b)


def padding(fmt: str) -> set[int]:
    """Byte offsets (past the encapsulation) of the pad bytes of a struct format."""
    pads, at = set(), 0
    for count, code in re.findall(r'(\d*)([a-zA-Z])', fmt):
        count = int(count or 1)
        width = count if code in 'xs' else count * struct.calcsize('<' + code)
        if code == 'x':
            pads.update(range(at, at + width))
        at += width
    return pads


def same_but_padding(ours: bytes, theirs: bytes, fmt: str) -> bool:
    """Equal bytes, but where CDR pads (rclpy leaves the pad bytes as its buffer had them;
    ours are zero)."""
    pads = {4 + i for i in padding(fmt)}
    if len(ours) != len(theirs):
        return False
    return all(a == b for i, (a, b) in enumerate(zip(ours, theirs, strict=True))
               if i not in pads) and all(ours[i] == 0 for i in pads)


SHAPES = [(nb, ob, frame) for nb in (0, 1, 2, 3, 6, 29) for ob in (0, 1, 2, 5)
          for frame in ('world', '', 'w', 'abcdefg', 'map_frame_with_a_longer_name')]


@pytest.mark.parametrize('n_nb,n_ob,frame', SHAPES)
def test_states_decode_and_encode_as_rclpy_serializes_them(n_nb, n_ob, frame):
    from rclpy.serialization import serialize_message
    rng = random.Random(f'{n_nb}-{n_ob}-{frame}')
    for _ in range(5):
        m = random_state(rng, n_nb, n_ob, frame)
        cdr = serialize_message(m)
        s = wire.decode_state(cdr)
        assert (s.sec, s.nanosec, s.frame_id, s.tick, s.agent_id, s.goals, s.run, s.mac) == (
            m.header.stamp.sec, m.header.stamp.nanosec, frame, m.tick, m.agent_id, m.goals,
            m.seal.run, bytes(m.seal.mac))
        assert _same_floats(s.position + s.velocity, _xyz(m.position) + _xyz(m.velocity))
        assert [j for j, _, _ in s.neighbours] == [x.agent_id for x in m.neighbours]
        for (_, p, v), x in zip(s.neighbours, m.neighbours, strict=True):
            assert _same_floats(p + v, _xyz(x.position) + _xyz(x.velocity))
        assert len(s.obstacles) == n_ob
        for o, x in zip(s.obstacles, m.obstacles, strict=True):
            assert _same_floats(o, _xyz(x))
        fmt = wire._STATES[len(frame.encode()), n_nb, n_ob].format
        assert same_but_padding(wire.encode_state(*s), cdr, fmt)   # and back
        assert wire.TypedCodec.decode_state(cdr) == s        # the fallback reads the same


@pytest.mark.parametrize('frame', ['world', '', 'ab', 'abc', 'map_frame_with_a_longer_name'])
def test_commands_decode_and_encode_as_rclpy_serializes_them(frame):
    from rclpy.serialization import serialize_message
    rng = random.Random(frame)
    for _ in range(20):
        m = random_command(rng, frame)
        cdr = serialize_message(m)
        c = wire.decode_command(cdr)
        assert (c.sec, c.nanosec, c.frame_id, c.tick, c.agent_id, c.run, c.mac) == (
            m.header.stamp.sec, m.header.stamp.nanosec, frame, m.tick, m.agent_id, m.seal.run,
            bytes(m.seal.mac))
        assert _same_floats(c.force + c.centre, _xyz(m.force) + _xyz(m.centre))
        assert same_but_padding(wire.encode_command(*c), cdr,
                                wire._COMMANDS[(len(frame.encode()),)].format)
        assert wire.TypedCodec.decode_command(cdr) == c


def test_nan_goes_through_bit_for_bit():
    nan = struct.unpack('<d', b'\x01\x00\x00\x00\x00\x00\xf8\x7f')[0]   # a NaN with payload
    cdr = wire.encode_command(1, 2, 'world', 3, 4, (nan, 0.0, 0.0), (0.0, 0.0, 0.0), 5)
    back = wire.decode_command(cdr).force[0]
    assert struct.pack('<d', back) == struct.pack('<d', nan)


def test_the_fast_and_the_typed_codec_send_the_same_messages():
    """The sim's n states of a tick and an agent's command, from the same values: the same
    bytes but for CDR's padding."""
    rng = np.random.default_rng(3)
    n = 7
    obstacles = rng.normal(size=(4, 3))
    fast, typed = wire.FastCodec(n, obstacles, run=99), wire.TypedCodec(n, obstacles, run=99)
    for tick, t in ((0, 0.0), (1, 0.01), (12345, 123.45), (7, 0.07000000000000001)):
        r_a, v_a = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        nbs = [sorted(rng.choice(n, size=rng.integers(0, n), replace=False).tolist())
               for _ in range(n)]
        obs = [sorted(rng.choice(4, size=rng.integers(0, 5), replace=False).tolist())
               for _ in range(n)]
        measured = rng.normal(size=(n, n, 3)) if tick % 2 else None
        ours = list(fast.states(tick, t, r_a, v_a, nbs, obs, measured=measured))
        theirs = list(typed.states(tick, t, r_a, v_a, nbs, obs, measured=measured))
        for k, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            fmt = wire._STATES[5, len(nbs[k]), len(obs[k])].format
            assert same_but_padding(a, b, fmt), k
            assert wire.decode_state(a) == wire.decode_state(b)
            at = r_a if measured is None else measured[k]   # where agent k has each neighbour
            assert [p for _, p, _ in wire.decode_state(a).neighbours] == \
                [tuple(at[j]) for j in nbs[k]], k
        u, centre = rng.normal(size=3), rng.normal(size=3)
        a = fast.command(3, tick, 5, 6, u, centre, 99)
        assert same_but_padding(a, typed.command(3, tick, 5, 6, u, centre, 99),
                                wire._COMMANDS[(5,)].format)


@pytest.mark.parametrize('codec', [wire.FastCodec, wire.TypedCodec])
def test_bytes_that_are_no_message_are_malformed(codec):
    rng = random.Random(1)
    from rclpy.serialization import serialize_message
    state = serialize_message(random_state(rng, 2, 1, 'world'))
    cmd = serialize_message(random_command(rng, 'world'))
    for bad in (b'', b'\x00\x01\x00\x00', state[:-1], state[:40], b'\xff' * 300):
        with pytest.raises(wire.Malformed):
            codec.decode_state(bad)
    for bad in (b'', cmd[:-1], cmd[:20]):
        with pytest.raises(wire.Malformed):
            codec.decode_command(bad)
    if codec is wire.FastCodec:   # ours takes only little-endian CDR of the exact length
        with pytest.raises(wire.Malformed):
            codec.decode_command(b'\x00' * 200)   # big endian (rclpy takes it)
        with pytest.raises(wire.Malformed):
            codec.decode_command(cmd + b'\x00' * 8)
        with pytest.raises(wire.Malformed):
            codec.decode_state(state + b'\x00' * 8)


@pytest.mark.parametrize('n,elements', [(1, 1), (3, 2), (7, 2), (30, 5)])
def test_payload_state_bytes_are_convert_payload_state_serialized(n, elements):
    """wire.encode_payload_state (what the sim publishes on /payload/state) is the message
    convert.payload_state builds, with its cable points, serialized by rclpy: byte for byte
    but the padding, with and without the mission and multirotor vehicles, at random states."""
    from rclpy.serialization import serialize_message

    from swarmlift_ros import convert
    from swarmlift_ros.scenarios import load_scenario
    mission = load_scenario('case3_failure').mission
    rng = np.random.default_rng(n)
    for with_mission in (mission, None):
        for _ in range(5):
            r_P, v_P, w = rng.normal(size=3) * 10, rng.normal(size=3), rng.normal(size=3)
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            R = q * np.sign(np.linalg.det(q))      # a rotation
            tensions = np.abs(rng.normal(size=n)) * 50
            tensions[0] = 0.0                       # a slack cable
            points = rng.normal(size=(n * elements, 3))
            t, tick = float(rng.uniform(0, 150)), int(rng.integers(0, 15000))
            vehicles = None if with_mission is None else (
                np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(n)]),
                np.abs(rng.normal(size=n)) * 40)
            if vehicles is not None:   # rotations
                vehicles[0][:] *= np.sign(np.linalg.det(vehicles[0]))[:, None, None]
            msg = convert.payload_state(tick, t, r_P, v_P, R, w, tensions, with_mission,
                                        vehicles)
            msg.cable_points = [convert.point(p) for p in points]
            assert len(msg.vehicle_thrusts) == (0 if vehicles is None else n)
            ours = wire.encode_payload_state(tick, t, r_P, v_P, R, w, tensions, points,
                                             with_mission, vehicles)
            fmt = wire._PAYLOADS[len(convert.FRAME), n, n * elements,
                                 0 if vehicles is None else n].format
            assert same_but_padding(ours, serialize_message(msg), fmt)


@pytest.mark.parametrize('codec', [wire.FastCodec, wire.TypedCodec])
def test_a_state_no_link_carries_is_never_made(codec, monkeypatch):
    """The states the link drops come out as None, and the fast codec encodes only the rest."""
    n = 4
    c = codec(n, np.zeros((1, 3)), run=1)
    r_a = np.arange(3.0 * n).reshape(n, 3)
    to = np.array([True, False, True, False])
    full = list(c.states(3, 0.03, r_a, r_a, [[]] * n, [[]] * n))
    encoded = []
    if codec is wire.FastCodec:
        real = wire.encode_state
        monkeypatch.setattr(wire, 'encode_state', lambda *a: encoded.append(a[4]) or real(*a))
    part = list(c.states(3, 0.03, r_a, r_a, [[]] * n, [[]] * n, to))
    assert part == [full[0], None, full[2], None]
    if codec is wire.FastCodec:
        assert encoded == [1, 3]   # agent ids: agents 2 and 4 were never encoded


def test_the_event_kinds_a_bag_reader_knows_are_the_messages_own():
    """swarmlift_bags.summary reads bags without importing payload_msgs: its kinds must be
    SimEvent's constants."""
    from payload_msgs.msg import SimEvent
    from swarmlift_ros.topics import SimEventKind
    for name in ('AGENT_LOST', 'AGENT_RECOVERED', 'COMMAND_REJECTED', 'MISSION_COMPLETE'):
        assert getattr(SimEventKind, name) == getattr(SimEvent, name), name


def test_the_mission_messages_hold_what_a_scenario_and_a_goal_may_say():
    from payload_msgs.msg import Mission, MissionGoal
    from swarmlift import goals, scenario_checks
    assert Mission.MAX_WAYPOINTS == scenario_checks.MAX_WAYPOINTS
    assert len(Mission().waypoints) == 5 * Mission.MAX_WAYPOINTS
    assert len(MissionGoal().stops) == 5 * goals.MAX_STOPS == 5 * (Mission.MAX_WAYPOINTS + 1)
