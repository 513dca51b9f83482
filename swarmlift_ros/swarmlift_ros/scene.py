"""Draw the 3D scene of a mission as ``visualization_msgs/MarkerArray`` CDR bytes.

The scene goes on ``/swarm/markers`` for Foxglove, Lichtblick or RViz: what a person wants to
watch, built from what the sim knows.

One message per scene frame (the sim's ``marker_rate``, sim Hz), every marker in frame
``world`` and stamped with the frame's sim time:

======================  =========================================================================
namespace               what
======================  =========================================================================
``payload``             the payload, a translucent cylinder (the agents and cables show through)
``payload axes``        its body axes x, y, z (red, green, blue arrows; z is the normal n)
``cables``              one line per cable through its lumped masses, each segment coloured by
                        its tension (green at the hover tension, red at ``TENSION_RED`` times
                        it); a slack segment is grey
``agents``              one sphere per agent: blue live, red lost, orange back after a loss
``labels``              each agent's id above it
``commanded force``     each agent's input as an arrow (``FORCE_SCALE`` m per N)
``thrust``              multirotor vehicles only: each one's thrust along its body z (orange, at
                        the same scale): its attitude and what it applies against the command
``swarm centres``       each agent's own swarm centre p(t) (Eq. 64), as its last command said
``goal``                the goal and the commanded normal n' (Eq. 42) as an arrow
``obstacles``           obstacles, and their detection spheres (translucent)
``ground``              the ground (world.ground), a square under the start and the goal
``trails``              the payload's and each agent's path over the last ``trail`` s
======================  =========================================================================

The markers live until they are replaced (lifetime 0), so a frame carries only what changes:
the trails, the goal and the obstacles, which change (or not at all) at the trails' own pace,
are in the frames that add a trail sample (every ``TRAIL_EVERY`` sim s, the first frame
included), the moving markers in every frame. A viewer that joins late or seeks in a bag has
them all within ``TRAIL_EVERY`` s; ``scripts/bench_bag_size`` shows what that saves.

A frame is written straight to CDR bytes (``MarkerWriter``), not built as rclpy messages
(37 Marker objects at n = 7, then serialized, every frame); ``scripts/bench_viewer`` prints
what a frame costs.
``tests/test_scene`` checks the bytes against rclpy's own deserialization and serialization.
"""

from __future__ import annotations

import collections
import functools
import struct

import numpy as np

from swarmlift.attitude import normal_of, rotation_to_quaternion
from swarmlift_ros.convert import FRAME

FORCE_SCALE = 0.05     # m of arrow per N of commanded force
TENSION_RED = 3.0      # a segment at this many times its hover tension is drawn red
LIVE, LOST, BACK = (0.1, 0.4, 1.0, 1.0), (1.0, 0.1, 0.1, 1.0), (1.0, 0.55, 0.0, 1.0)
SLACK = (0.6, 0.6, 0.6, 1.0)
DETECTION = (0.9, 0.2, 0.2, 0.08)   # a detection sphere: faint, the swarm shows through
TRAIL_EVERY = 0.25     # sim s between trail samples, and between frames with the slow markers
# namespaces only in the frames that add a trail sample: the heavy ones. The goal and the
# obstacles are in every frame, small as they are: a viewer that seeks shows the frame it lands
# on alone (Lichtblick did, and showed no obstacle).
SLOW = ('trails',)
# visualization_msgs/Marker types and actions
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, SPHERE_LIST, TEXT_VIEW_FACING = 0, 1, 2, 3, 4, 7, 9
GROUND_MARGIN = 20.0   # m the ground's square reaches beyond the start and the goal
ADD = 0
_NO_ROTATION = (0.0, 0.0, 0.0, 1.0)


def _cdr_string(text: str) -> bytes:
    """Return a CDR string from a 4-aligned offset: its length (NUL included), bytes, NUL."""
    raw = text.encode()
    return struct.pack('<I', len(raw) + 1) + raw + b'\0'


def _pad4(block: bytes) -> bytes:
    return block + b'\0' * (-len(block) % 4)


# from a 4-aligned offset (strings and 32-bit fields only, so the layout is the same from any):
# texture_resource '', texture (header stamp 0 0, frame_id '', format '', data []),
# uv_coordinates []
_TEXTURE = (_pad4(_cdr_string('')) + struct.pack('<II', 0, 0) + _pad4(_cdr_string(''))
            + _pad4(_cdr_string('')) + struct.pack('<II', 0, 0))
# after the text: mesh_resource '', mesh_file (filename '', data []),
# mesh_use_embedded_materials False
_MESH = (_pad4(_cdr_string('')) + _pad4(_cdr_string('')) + struct.pack('<I', 0) + b'\0')
_LIFETIME = struct.pack('<iI?', 0, 0, False)   # lifetime 0: for ever; frame_locked False
_POSE_SCALE_COLOR = struct.Struct('<10d4f')     # pose (position, orientation), scale, color
_IDS = struct.Struct('<iii')                    # id, type, action
_U32 = struct.Struct('<I')


@functools.cache
def _padded_string(text: str) -> bytes:
    return _pad4(_cdr_string(text))


@functools.cache
def _text_and_mesh(text: str) -> bytes:
    return _padded_string(text) + _MESH


class MarkerWriter:
    """Write a visualization_msgs/MarkerArray straight to CDR bytes.

    XCDR1, little endian, as rmw_fastrtps writes it: ``add`` each marker, then ``bytes()``.
    Textures, UV coordinates and meshes stay empty. The parts of a marker made only of strings
    and 32-bit fields are made once (their layout does not depend on where they start, from a
    4-aligned offset); the doubles are aligned to 8 where they fall (CDR aligns from the byte
    after the encapsulation header).
    """

    def __init__(self, sec: int, nanosec: int) -> None:
        self.stamp = (sec, nanosec)
        self.head = struct.pack('<iI', sec, nanosec) + _padded_string(FRAME)
        self.buf = bytearray(4)   # the count, written at the end
        self.count = 0

    def _align(self, n: int) -> None:
        pad = -len(self.buf) % n
        if pad:
            self.buf += b'\0' * pad

    def add(self, ns: str, mid: int, kind: int, rgba, scale, position=(0.0, 0.0, 0.0),
            orientation=_NO_ROTATION, points=None, colors=None, text: str = '') -> None:
        """Add one marker."""
        buf = self.buf
        self._align(4)
        buf += self.head
        buf += _padded_string(ns)
        buf += _IDS.pack(mid, kind, ADD)
        self._align(8)
        buf += _POSE_SCALE_COLOR.pack(*position, *orientation, *scale, *rgba)
        buf += _LIFETIME
        self._align(4)
        if points is None or not len(points):
            buf += _U32.pack(0)
        else:
            pts = np.ascontiguousarray(points, dtype='<f8')
            buf += _U32.pack(len(pts))
            self._align(8)
            buf += pts.tobytes()
        self._align(4)
        if colors is None or not len(colors):
            buf += _U32.pack(0)
        else:
            cols = np.ascontiguousarray(colors, dtype='<f4')
            buf += _U32.pack(len(cols))
            buf += cols.tobytes()
        buf += _TEXTURE
        buf += _text_and_mesh(text)
        self.count += 1

    def bytes(self) -> bytes:
        """Return the MarkerArray's CDR bytes, encapsulation included."""
        self.buf[0:4] = _U32.pack(self.count)
        return b'\x00\x01\x00\x00' + bytes(self.buf)


def tension_colors(tensions: np.ndarray, hover: np.ndarray) -> np.ndarray:
    """Return the RGBA of cable segments under ``tensions`` against their hover tensions.

    RGBA (..., 4), tensions in N: grey when slack, green at the hover tension, yellow at twice
    it, red at TENSION_RED times it.
    """
    ratio = np.asarray(tensions, dtype=float) / np.maximum(hover, 1e-9)
    f = np.clip((ratio - 1.0) / (TENSION_RED - 1.0), 0.0, 1.0)
    rgba = np.stack([np.clip(2 * f, 0, 1), np.clip(2 - 2 * f, 0, 1), np.zeros_like(f),
                     np.ones_like(f)], axis=-1)
    rgba[np.asarray(tensions) <= 0.0] = SLACK
    return rgba


class Scene:
    """The scene frames of one mission: keeps the trails and which agents came back."""

    def __init__(self, sc, hover_tensions: np.ndarray, trail: float = 20.0,
                 trail_every: float = TRAIL_EVERY) -> None:
        self.sc = sc
        self.hover = np.asarray(hover_tensions, dtype=float)   # (n, t_n + 1), N
        self.trail_every = trail_every
        self.trails: collections.deque = collections.deque(
            maxlen=max(2, int(round(trail / trail_every)) + 1))
        self.next_trail = 0.0
        self.was_lost = np.zeros(sc.physics.n, dtype=bool)
        goal = np.asarray(sc.mission.target, dtype=float)
        self.goal_arrow = np.array([goal, goal + 2.0 * normal_of(sc.mission.azimuth,
                                                                 sc.mission.elevation)])

    def frame(self, t: float, nodes: np.ndarray, r_P, R, lost: np.ndarray,
              tensions: np.ndarray, forces: np.ndarray, centres: np.ndarray,
              thrusts: np.ndarray | None = None) -> bytes:
        """Return the scene at sim time t as a serialized MarkerArray.

        ``nodes`` (n, t_n + 2, 3) anchor..agent of every cable, payload position and rotation (body
        to world), who is lost, segment tensions (n, t_n + 1), each agent's commanded force (n, 3)
        and swarm centre (n, 3); with multirotor vehicles each one's thrust force (n, 3), drawn
        along its body z at the commanded force's scale, so that the two can be compared.
        """
        sc, n = self.sc, len(nodes)
        ns = int(round(t * 1e9))
        out = MarkerWriter(ns // 1_000_000_000, ns % 1_000_000_000)
        self.was_lost |= lost
        agents = nodes[:, -1]
        r_P = np.asarray(r_P, dtype=float)
        slow = t >= self.next_trail - 1e-9
        if slow:
            self.trails.append(np.vstack([r_P[None], agents]))
            self.next_trail = t + self.trail_every
        # the payload, translucent, and its body axes
        r, length = sc.payload_radius, sc.payload_length
        out.add('payload', 0, CYLINDER, (0.9, 0.6, 0.1, 0.35), (2 * r, 2 * r, length),
                position=r_P, orientation=rotation_to_quaternion(R))
        axis = max(1.5 * r, 1.0)
        for i, rgba in enumerate(((1, 0, 0, 1), (0, 0.8, 0, 1), (0, 0.3, 1, 1))):
            out.add('payload axes', i, ARROW, rgba, (0.08, 0.16, 0.2),
                    points=[r_P, r_P + axis * R[:, i]])
        # cables coloured by tension, slack grey (a vertex takes the colour of the segment
        # that starts there; the agent's that of the last)
        colors = tension_colors(tensions, self.hover)
        for k in range(n):
            out.add('cables', k + 1, LINE_STRIP, (0.2, 0.2, 0.2, 1.0), (0.04, 0, 0),
                    points=nodes[k], colors=np.vstack([colors[k], colors[k][-1:]]))
        # agents by state, their ids, their commanded forces and swarm centres
        out.add('agents', 0, SPHERE_LIST, LIVE, (0.5, 0.5, 0.5), points=agents,
                colors=[LOST if lost[k] else BACK if self.was_lost[k] else LIVE
                        for k in range(n)])
        for k in range(n):
            out.add('labels', k + 1, TEXT_VIEW_FACING, (1, 1, 1, 1), (0, 0, 0.5),
                    position=agents[k] + (0.0, 0.0, 0.6), text=str(k + 1))
            out.add('commanded force', k + 1, ARROW, (0.1, 0.8, 0.9, 1.0), (0.06, 0.12, 0.15),
                    points=[agents[k], agents[k] + FORCE_SCALE * forces[k]])
            if thrusts is not None:
                out.add('thrust', k + 1, ARROW, (1.0, 0.45, 0.0, 1.0), (0.1, 0.2, 0.15),
                        points=[agents[k], agents[k] + FORCE_SCALE * thrusts[k]])
        out.add('swarm centres', 0, SPHERE_LIST, (0.7, 0.2, 0.9, 0.8), (0.25, 0.25, 0.25),
                points=centres)
        self._fixed(out)
        if slow:
            self._trails(out)
        return out.bytes()

    def _fixed(self, out: MarkerWriter) -> None:
        """Add the goal, its commanded normal, the obstacles and their detection spheres."""
        sc = self.sc
        out.add('goal', 0, SPHERE, (0.1, 0.8, 0.1, 0.6), (0.8, 0.8, 0.8),
                position=self.goal_arrow[0])
        out.add('goal', 1, ARROW, (0.1, 0.8, 0.1, 1.0), (0.08, 0.16, 0.2),
                points=self.goal_arrow)
        if sc.ground is not None:
            a, b = np.asarray(sc.mission.start_centre)[:2], self.goal_arrow[0][:2]
            side = float(np.abs(b - a).max()) + 2 * GROUND_MARGIN
            centre = 0.5 * (a + b)
            out.add('ground', 0, CUBE, (0.45, 0.5, 0.4, 0.5), (side, side, 0.02),
                    position=(float(centre[0]), float(centre[1]), sc.ground.height - 0.01))
        if len(sc.obstacles):
            out.add('obstacles', 0, SPHERE_LIST, (0.1, 0.1, 0.1, 1.0), (0.6, 0.6, 0.6),
                    points=sc.obstacles)
            # one SPHERE each: Lichtblick draws a SPHERE_LIST opaque (its instances have no alpha)
            d = 2 * sc.detection_radius
            for i, p in enumerate(sc.obstacles):
                out.add('obstacles', 1 + i, SPHERE, DETECTION, (d, d, d), position=p)

    def _trails(self, out: MarkerWriter) -> None:
        """Add the trails of the payload and the agents (namespaces ``SLOW``)."""
        path = np.asarray(self.trails)   # (samples, 1 + n, 3)
        for j in range(path.shape[1]):
            out.add('trails', j, LINE_STRIP,
                    (0.9, 0.6, 0.1, 0.8) if j == 0 else (0.3, 0.5, 0.9, 0.5),
                    (0.06 if j == 0 else 0.03, 0, 0), points=path[:, j])
