"""The 3D scene (swarmlift_ros.scene): its CDR bytes are the MarkerArray rclpy reads, and it
shows what the sim knows (who is lost or back, slack cables, forces, trails)."""

import numpy as np
import pytest

from swarmlift.attitude import normal_of
from swarmlift.world import World
from swarmlift_ros import scene as scene_mod
from swarmlift_ros.scenarios import load_scenario


def typed(calls):
    """The MarkerArray that rclpy's own classes make of the writer's add() calls."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray
    out = MarkerArray()
    for (sec, nanosec), args, kw in calls:
        ns, mid, kind, rgba, scale = args
        m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD, text=kw.get('text', ''))
        m.header.stamp = Time(sec=sec, nanosec=nanosec)
        m.header.frame_id = 'world'
        pos = kw.get('position', (0.0, 0.0, 0.0))
        q = kw.get('orientation', (0.0, 0.0, 0.0, 1.0))
        m.pose.position.x, m.pose.position.y, m.pose.position.z = map(float, pos)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = map(float, q)
        m.scale.x, m.scale.y, m.scale.z = map(float, scale)
        # ColorRGBA is float32: compare what float32 keeps
        f32 = [float(np.float32(c)) for c in rgba]
        m.color = ColorRGBA(r=f32[0], g=f32[1], b=f32[2], a=f32[3])
        m.points = [Point(x=float(a), y=float(b), z=float(c))
                    for a, b, c in np.asarray(kw.get('points', np.empty((0, 3))), float)]
        m.colors = [ColorRGBA(**dict(zip('rgba', (float(np.float32(v)) for v in c),
                                          strict=True)))
                    for c in np.asarray(kw.get('colors', np.empty((0, 4))), float)]
        out.markers.append(m)
    return out


@pytest.fixture
def frames(monkeypatch):
    """A scene of the obstacle case, two frames 0.5 s apart; the writer's calls recorded."""
    calls = []
    add = scene_mod.MarkerWriter.add

    def recording(self, *args, **kw):
        calls.append((self.stamp, args, kw))
        return add(self, *args, **kw)

    monkeypatch.setattr(scene_mod.MarkerWriter, 'add', recording)
    sc = load_scenario('case1_obstacle')
    w = World(sc)
    sc_scene = scene_mod.Scene(sc, w.engine.tensions(w.x), trail=1.0)
    return sc, w, sc_scene, calls


def frame_of(w, scene, t, lost=None, tensions=None, forces=None):
    n = w.n
    st = w.view
    return scene.frame(t, w.engine.node_positions(w.x), st.r_P, st.R,
                       np.zeros(n, bool) if lost is None else lost,
                       w.tensions if tensions is None else tensions,
                       np.tile([1.0, 2.0, 30.0], (n, 1)) if forces is None else forces,
                       np.zeros((n, 3)))


def test_scene_bytes_are_the_marker_array_rclpy_reads(frames):
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray
    sc, w, scene, calls = frames
    data = frame_of(w, scene, 12.345678912)
    got = deserialize_message(data, MarkerArray)
    want = typed(calls)
    assert len(got.markers) == len(want.markers) == len(calls) > 30
    for g, e in zip(got.markers, want.markers, strict=True):
        assert g == e, (g.ns, g.id)
    # rclpy writes the same layout back (its padding bytes are not zeroed: compare sizes)
    assert len(serialize_message(got)) == len(data)
    assert got.markers[0].header.stamp.sec == 12
    assert got.markers[0].header.stamp.nanosec == 345678912


def test_scene_shows_states_slack_forces_goal_and_trails(frames):
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker, MarkerArray
    sc, w, scene, _ = frames
    n = w.n

    def by_ns(data):
        out = {}
        for m in deserialize_message(data, MarkerArray).markers:
            out.setdefault(m.ns, []).append(m)
        return out

    lost = np.zeros(n, bool)
    lost[2] = True
    tens = w.tensions.copy()
    tens[4, 1] = 0.0   # one slack segment
    first = by_ns(frame_of(w, scene, 0.0, lost=lost, tensions=tens))
    assert set(first) == {'payload', 'payload axes', 'cables', 'agents', 'labels',
                          'commanded force', 'swarm centres', 'goal', 'obstacles', 'trails'}
    pay = first['payload'][0]
    assert pay.type == Marker.CYLINDER and pay.color.a < 0.5   # translucent
    cables = first['cables']
    assert len(cables) == n and all(len(c.points) == sc.physics.t_n + 2 for c in cables)
    slack = cables[4].colors[1]
    assert (slack.r, slack.g, slack.b) == pytest.approx(scene_mod.SLACK[:3], abs=1e-6)
    taut = cables[0].colors[1]   # at hover tension: green
    assert taut.g == pytest.approx(1.0) and taut.r == pytest.approx(0.0)
    colors = first['agents'][0].colors
    assert (colors[2].r, colors[2].b) == pytest.approx((1.0, 0.1), abs=1e-6)   # lost: red
    assert colors[0].b == pytest.approx(1.0)                                   # live: blue
    assert [m.text for m in first['labels']] == [str(k + 1) for k in range(n)]
    agent = w.view.r_a[0]
    tip = first['commanded force'][0].points[1]
    assert (tip.x, tip.y, tip.z) == pytest.approx(agent + scene_mod.FORCE_SCALE *
                                                  np.array([1.0, 2.0, 30.0]))
    goal_arrow = [m for m in first['goal'] if m.type == Marker.ARROW][0].points
    d = np.array([goal_arrow[1].x - goal_arrow[0].x, goal_arrow[1].y - goal_arrow[0].y,
                  goal_arrow[1].z - goal_arrow[0].z])
    assert d / np.linalg.norm(d) == pytest.approx(normal_of(sc.mission.azimuth,
                                                            sc.mission.elevation))
    assert len(first['obstacles'][0].points) == len(sc.obstacles) > 0
    # back after the loss: orange; the trails keep `trail` s (1 s at 0.25 s: 5 samples)
    for i in range(1, 12):
        last = by_ns(frame_of(w, scene, 0.25 * i))
    back = last['agents'][0].colors[2]
    assert (back.r, back.g, back.b) == pytest.approx(scene_mod.BACK[:3], abs=1e-6)
    trails = last['trails']
    assert len(trails) == n + 1 and all(len(t.points) == 5 for t in trails)
    # between two trail samples a frame carries only the markers that move
    between = by_ns(frame_of(w, scene, 0.25 * 11 + 0.1))
    assert set(between) == set(first) - set(scene_mod.SLOW)
    assert set(by_ns(frame_of(w, scene, 0.25 * 12))) == set(first)


def test_multirotor_vehicles_show_their_thrust_along_their_body_z():
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from swarmlift.scenario import read_raw, with_changes
    from swarmlift_ros.scenarios import resolve
    sc = with_changes(read_raw(resolve('case1_obstacle')), {'vehicle.model': 'multirotor'})
    w = World(sc)
    tilt = 0.4
    w.view.R_v[1] = [[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]]
    w.view.thrust[1] = 25.0
    scene = scene_mod.Scene(sc, w.engine.tensions(w.x))
    st = w.view
    data = scene.frame(0.0, w.engine.node_positions(w.x), st.r_P, st.R, np.zeros(w.n, bool),
                       w.tensions, np.zeros((w.n, 3)), np.zeros((w.n, 3)), w.thrust_forces())
    arrows = [m for m in deserialize_message(data, MarkerArray).markers if m.ns == 'thrust']
    assert len(arrows) == w.n
    a, b = arrows[1].points
    d = np.array([b.x - a.x, b.y - a.y, b.z - a.z])
    np.testing.assert_allclose(d, scene_mod.FORCE_SCALE * 25.0 * st.R_v[1][:, 2], atol=1e-12)
    # the paper's point masses have no vehicle to show
    assert World(load_scenario('case1_obstacle')).thrust_forces() is None


def test_a_delivery_shows_its_ground_under_the_payload_and_its_goal_on_it():
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker, MarkerArray
    sc = load_scenario('delivery')
    w = World(sc)
    scene = scene_mod.Scene(sc, w.engine.tensions(w.x))
    markers = {(m.ns, m.id): m for m in deserialize_message(frame_of(w, scene, 0.0),
                                                            MarkerArray).markers}
    ground = markers['ground', 0]
    assert ground.type == Marker.CUBE and ground.pose.position.z < sc.ground.height
    reach = ground.scale.x / 2
    for xy in (sc.mission.start_centre[:2], sc.mission.goal[:2]):
        assert np.all(np.abs(np.asarray(xy) - [ground.pose.position.x,
                                               ground.pose.position.y]) < reach)
    goal = markers['goal', 0].pose.position
    assert [goal.x, goal.y, goal.z] == sc.mission.target.tolist()   # where it is set down
    assert ('ground', 0) not in {(m.ns, m.id) for m in deserialize_message(
        frame_of(*_world('case1_obstacle')), MarkerArray).markers}


def _world(name):
    sc = load_scenario(name)
    w = World(sc)
    return w, scene_mod.Scene(sc, w.engine.tensions(w.x)), 0.0
