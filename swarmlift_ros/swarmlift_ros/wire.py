"""The per-tick messages on the wire: AgentState and AgentCommand as serialized CDR bytes.

The lock-step tick path (sim_node, agent_node) sends and takes bytes. Two codecs turn them into
the same plain values and back:

- ``FastCodec``, the default: our own encoder and decoder of the two types' CDR (XCDR1, little
  endian, as Fast DDS writes it for rmw_fastrtps), one precompiled ``struct`` per message shape.
  ``tests/ros/test_wire.py`` checks it against rclpy's own serialization for every field, both
  ways, so a changed message definition or CDR layout fails there, not in flight.
- ``TypedCodec``, the fallback (``tick_path: typed``): rclpy's ``serialize_message`` /
  ``deserialize_message`` and the message classes of payload_msgs (swarmlift_ros.convert).

Floats go through as float64 bit for bit in both, so either path flies the in-process run.
A message that does not decode raises ``Malformed``. The seal (swarmlift_sandbox.auth) is the last
32 bytes of each message; the codecs write it zero, the sealer fills it.
"""

from __future__ import annotations

import functools
import struct
from typing import NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from payload_msgs.msg import AgentCommand, AgentState
from swarmlift_ros import convert

FRAME = convert.FRAME
ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian (XCDR1), no options
MAC_SIZE = 32
Vec = tuple[float, float, float]


class Malformed(ValueError):
    """Bytes that are not a message of the expected type."""


class State(NamedTuple):
    """An AgentState's values (what an agent senses at one tick)."""

    sec: int
    nanosec: int
    frame_id: str
    tick: int
    agent_id: int
    goals: int                               # the run-time goals in force at this tick
    position: Vec
    velocity: Vec
    neighbours: list[tuple[int, Vec, Vec]]   # (agent_id, position, velocity)
    obstacles: list[Vec]
    run: int
    mac: bytes

    @property
    def t(self) -> float:
        """Sim time of the stamp, as swarmlift_ros.convert.from_time computes it."""
        return self.sec + self.nanosec * 1e-9


class Command(NamedTuple):
    """An AgentCommand's values (one agent's answer to one tick)."""

    sec: int
    nanosec: int
    frame_id: str
    tick: int
    agent_id: int
    force: Vec
    centre: Vec
    run: int
    mac: bytes


# --- CDR layouts ------------------------------------------------------------------------------

class _Layout:
    """Build the struct format of one message shape, aligned as CDR aligns it.

    CDR aligns each primitive to its own size (8 at most), counted from the end of the 4-byte
    encapsulation header.
    """

    def __init__(self) -> None:
        self.fmt = ['<']
        self.size = 0

    def _align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self.fmt.append(f'{pad}x')
            self.size += pad

    def prim(self, code: str, count: int = 1) -> _Layout:
        if count == 0:
            return self
        width = struct.calcsize('<' + code)
        self._align(width)
        self.fmt.append(f'{count}{code}' if count > 1 else code)
        self.size += width * count
        return self

    def string(self, length: int) -> _Layout:
        """Add a string of ``length`` bytes: its uint32 length (NUL counted), bytes, NUL."""
        self.prim('I')
        self.fmt.append(f'{length + 1}s')
        self.size += length + 1
        return self

    def header(self, frame_len: int) -> _Layout:
        return self.prim('i').prim('I').string(frame_len)   # std_msgs/Header

    def seal(self) -> _Layout:
        self.prim('Q')
        self.fmt.append(f'{MAC_SIZE}s')
        self.size += MAC_SIZE
        return self

    def compile(self) -> struct.Struct:
        return struct.Struct(''.join(self.fmt))


def _state_layout(frame_len: int, n_nb: int, n_ob: int) -> struct.Struct:
    lay = _Layout().header(frame_len).prim('Q').prim('I').prim('I').prim('d', 6).prim('I')
    for _ in range(n_nb):   # NeighbourState: agent_id, position, velocity
        lay.prim('I').prim('d', 6)
    return lay.prim('I').prim('d', 3 * n_ob).seal().compile()


def _command_layout(frame_len: int) -> struct.Struct:
    return _Layout().header(frame_len).prim('Q').prim('I').prim('d', 6).seal().compile()


@functools.cache
def _prefix(frame_len: int) -> int:
    """Offset (past the encapsulation) of what follows the header."""
    return _Layout().header(frame_len).size


_U32 = struct.Struct('<I')


def _aligned(at: int, n: int) -> int:
    return at + (-at % n)


class _Layouts(dict):
    def __init__(self, make) -> None:
        super().__init__()
        self.make = make

    def __missing__(self, key):
        value = self[key] = self.make(*key)
        return value


def _payload_layout(frame_len: int, n_tensions: int, n_points: int,
                    n_vehicles: int) -> struct.Struct:
    # tick, pose (position, orientation), twist, azimuth .. elevation_target, the four arrays
    return (_Layout().header(frame_len).prim('Q').prim('d', 7).prim('d', 6).prim('d', 5)
            .prim('I').prim('d', n_tensions).prim('I').prim('d', 3 * n_points)
            .prim('I').prim('d', 4 * n_vehicles).prim('I').prim('d', n_vehicles).compile())


_STATES = _Layouts(_state_layout)
_COMMANDS = _Layouts(_command_layout)
_PAYLOADS = _Layouts(_payload_layout)


# --- the fast codec ---------------------------------------------------------------------------

def _frame_len(data: bytes) -> int:
    if len(data) < 16 or data[:2] != ENCAPSULATION[:2]:
        raise Malformed('not little-endian CDR')
    return _U32.unpack_from(data, 12)[0] - 1


def _frame(raw: bytes) -> str:
    if not raw.endswith(b'\x00'):
        raise Malformed('frame_id without its terminating NUL')
    return raw[:-1].decode()


def encode_state(sec: int, nanosec: int, frame_id: str, tick: int, agent_id: int, goals: int,
                 position, velocity, neighbours, obstacles, run: int,
                 mac: bytes = bytes(MAC_SIZE)) -> bytes:
    """Return the CDR bytes of an AgentState.

    ``neighbours``: (agent_id, position, velocity) each; ``obstacles``: points; vectors are
    3-sequences of floats.
    """
    frame = frame_id.encode()
    values = [sec, nanosec, len(frame) + 1, frame + b'\x00', tick, agent_id, goals, *position,
              *velocity, len(neighbours)]
    for j, p, v in neighbours:
        values += (j, *p, *v)
    values.append(len(obstacles))
    for o in obstacles:
        values += o
    values += (run, mac)
    return ENCAPSULATION + _STATES[len(frame), len(neighbours), len(obstacles)].pack(*values)


@functools.cache
def _counts_at(frame_len: int, n_nb: int | None = None) -> int:
    """Return the offset of the neighbours' count, or of the obstacles' after ``n_nb``.

    Offsets count the encapsulation header; ``n_nb`` None: the neighbours' count.
    """
    at = _aligned(_aligned(_prefix(frame_len), 8) + 16, 8) + 48   # tick, agent_id, goals, r, v
    if n_nb is None:
        return 4 + at
    at += 4
    for _ in range(n_nb):                          # NeighbourState: id, 6 aligned doubles
        at = _aligned(_aligned(at, 4) + 4, 8) + 48
    return 4 + _aligned(at, 4)


def state_size(neighbours: int, obstacles: int = 0, frame_id: str = 'world') -> int:
    """Return the size of an AgentState's CDR with this many neighbours and obstacles.

    What goes on the wire before the transport's headers.
    """
    zero = (0.0, 0.0, 0.0)
    return len(encode_state(0, 0, frame_id, 0, 0, 0, zero, zero, [(0, zero, zero)] * neighbours,
                            [zero] * obstacles, 0))


def decode_state(data: bytes) -> State:
    """Return the State of an AgentState's CDR bytes; raise ValueError when malformed."""
    try:
        flen = _frame_len(data)
        n_nb = _U32.unpack_from(data, _counts_at(flen))[0]
        n_ob = _U32.unpack_from(data, _counts_at(flen, n_nb))[0]
        lay = _STATES[flen, n_nb, n_ob]
        if len(data) != 4 + lay.size:
            raise Malformed(f'{len(data)} bytes, an AgentState of that shape has '
                            f'{4 + lay.size}')
        v = lay.unpack_from(data, 4)
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise Malformed(f'not an AgentState: {exc}') from None
    end = 14 + 7 * n_nb
    return State(v[0], v[1], _frame(v[3]), v[4], v[5], v[6], v[7:10], v[10:13],
                 [(v[i], v[i + 1:i + 4], v[i + 4:i + 7]) for i in range(14, end, 7)],
                 [v[i:i + 3] for i in range(end + 1, end + 1 + 3 * n_ob, 3)], v[-2], v[-1])


def encode_command(sec: int, nanosec: int, frame_id: str, tick: int, agent_id: int,
                   force, centre, run: int, mac: bytes = bytes(MAC_SIZE)) -> bytes:
    """Return the CDR bytes of an AgentCommand."""
    frame = frame_id.encode()
    return ENCAPSULATION + _COMMANDS[(len(frame),)].pack(
        sec, nanosec, len(frame) + 1, frame + b'\x00', tick, agent_id, *force, *centre, run,
        mac)


def decode_command(data: bytes) -> Command:
    """Return the Command of an AgentCommand's CDR bytes; raise ValueError when malformed."""
    try:
        lay = _COMMANDS[(_frame_len(data),)]
        if len(data) != 4 + lay.size:
            raise Malformed(f'{len(data)} bytes, an AgentCommand has {4 + lay.size}')
        v = lay.unpack_from(data, 4)
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise Malformed(f'not an AgentCommand: {exc}') from None
    return Command(v[0], v[1], _frame(v[3]), v[4], v[5], v[6:9], v[9:12], v[12], v[13])


def encode_payload_state(tick: int, t: float, r_P, v_P, R, w, tensions_at_anchor,
                         cable_points, mission=None, vehicles=None) -> bytes:
    """Return the CDR bytes of the payload's state, bit for bit rclpy's.

    The bytes of ``convert.payload_state(...)`` with ``cable_points`` (k, 3)
    (tests/ros/test_wire.py): what the sim publishes on /payload/state, every tick a recorder
    listens, without building rclpy messages.
    """
    stamp = convert.to_time(t)
    quat, azimuth, elevation, goal, az_target, el_target = convert.payload_values(r_P, R,
                                                                                  mission)
    tensions = np.asarray(tensions_at_anchor, dtype=float).tolist()
    points = np.asarray(cable_points, dtype=float).ravel().tolist()
    frame = FRAME.encode()
    quats, thrusts = convert.vehicle_values(vehicles)
    lay = _PAYLOADS[len(frame), len(tensions), len(points) // 3, len(thrusts)]
    return ENCAPSULATION + lay.pack(
        stamp.sec, stamp.nanosec, len(frame) + 1, frame + b'\0', int(tick),
        *np.asarray(r_P, dtype=float).tolist(), *quat, *np.asarray(v_P, dtype=float).tolist(),
        *np.asarray(w, dtype=float).tolist(), azimuth, elevation, goal, az_target, el_target,
        len(tensions), *tensions, len(points) // 3, *points, len(thrusts),
        *(c for q in quats for c in q), len(thrusts), *thrusts)


# --- the codecs the nodes use -----------------------------------------------------------------

class FastCodec:
    """The sim's n states of every tick, and both sides' decoding, by this module's CDR."""

    name = 'fast'

    def __init__(self, n: int = 0, obstacles=(), run: int = 0) -> None:
        self.n, self.run = n, run
        self.goals = 0   # the run-time goals in force: what the states say (the sim sets it)
        self._ob = [tuple(o) for o in np.asarray(obstacles, dtype=float).reshape(-1, 3).tolist()]

    def states(self, tick: int, t: float, r_a: np.ndarray, v_a: np.ndarray,
               neighbours: list[list[int]], obstacles: list[list[int]],
               to: np.ndarray | None = None, measured: np.ndarray | None = None):
        """Yield the bytes of one tick's states, agent 1 first (None where ``to[k]`` is false).

        A generator: the first goes out before the others are made, and a state no link
        carries is never made. ``neighbours[k]``, ``obstacles[k]``: index lists
        (swarmlift.sensing.Sensed); ``measured`` (n, n, 3): where each agent measures the
        others (swarmlift.links.Outgoing), None: where their own estimates have them.
        """
        stamp = convert.to_time(t)
        sec, nsec, tick, run = stamp.sec, stamp.nanosec, int(tick), self.run
        r, v = r_a.tolist(), v_a.tolist()
        seen = None if measured is None else measured.tolist()
        ob = self._ob
        for k in range(self.n):
            if to is not None and not to[k]:
                yield None
                continue
            at = r if seen is None else seen[k]
            yield encode_state(sec, nsec, FRAME, tick, k + 1, self.goals, r[k], v[k],
                               [(j + 1, at[j], v[j]) for j in neighbours[k]],
                               [ob[i] for i in obstacles[k]], run)

    @staticmethod
    def command(agent_id: int, tick: int, sec: int, nanosec: int, u, centre, run: int) -> bytes:
        """Return the CDR bytes of an agent's command."""
        return encode_command(sec, nanosec, FRAME, tick, agent_id,
                              (float(u[0]), float(u[1]), float(u[2])),
                              (float(centre[0]), float(centre[1]), float(centre[2])), run)

    decode_state = staticmethod(decode_state)
    decode_command = staticmethod(decode_command)


class TypedCodec(FastCodec):
    """The same, through rclpy's serialization and payload_msgs' classes (the fallback)."""

    name = 'typed'

    def __init__(self, n: int = 0, obstacles=(), run: int = 0) -> None:
        super().__init__(n, obstacles, run)
        self._msgs = convert.AgentStates(n, obstacles, run)
        self._cmd = AgentCommand()

    def states(self, tick, t, r_a, v_a, neighbours, obstacles, to=None, measured=None):
        """Yield the bytes of one tick's states through rclpy's serialization."""
        self._msgs.goals = self.goals
        for k, msg in enumerate(self._msgs.fill(tick, t, r_a, v_a, neighbours, obstacles,
                                                measured)):
            yield None if to is not None and not to[k] else serialize_message(msg)

    def command(self, agent_id, tick, sec, nanosec, u, centre, run) -> bytes:
        """Return the bytes of an agent's command through rclpy's serialization."""
        msg = convert.agent_command(agent_id, tick, Time(sec=sec, nanosec=nanosec), u,
                                    centre, out=self._cmd)
        msg.seal.run = run
        return serialize_message(msg)

    @staticmethod
    def decode_state(data: bytes) -> State:
        """Return the State of an AgentState's bytes through rclpy."""
        m = _deserialized(data, AgentState)
        return State(m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.tick,
                     m.agent_id, m.goals, _xyz(m.position), _xyz(m.velocity),
                     [(s.agent_id, _xyz(s.position), _xyz(s.velocity)) for s in m.neighbours],
                     [_xyz(o) for o in m.obstacles], m.seal.run, bytes(m.seal.mac))

    @staticmethod
    def decode_command(data: bytes) -> Command:
        """Return the Command of an AgentCommand's bytes through rclpy."""
        m = _deserialized(data, AgentCommand)
        return Command(m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.tick,
                       m.agent_id, _xyz(m.force), _xyz(m.centre), m.seal.run,
                       bytes(m.seal.mac))


def _deserialized(data: bytes, msg_type):
    try:
        return deserialize_message(data, msg_type)
    except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds
        raise Malformed(f'not an {msg_type.__name__}: {exc}') from None


def _xyz(m) -> Vec:
    return (m.x, m.y, m.z)


CODECS = {c.name: c for c in (FastCodec, TypedCodec)}
