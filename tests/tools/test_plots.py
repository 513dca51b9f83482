"""Figures from runs and bags (swarmlift_plots): the paper's plots and the animations of the 3D
scene."""

import os
import pathlib
import subprocess

import numpy as np
import pytest


def test_simulate_writes_trajectories_and_plot_makes_figures(tmp_path):
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[2]
    out = tmp_path / 'run.npz'
    res = subprocess.run([str(root / 'scripts' / 'simulate'), 'case1_obstacle', '--duration',
                          '3', '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert '--- run summary: case1_obstacle (in-process) ---' in res.stdout
    data = np.load(out)
    assert data['t'].shape == (31,) and data['nodes'].shape == (31, 7, 4, 3)  # 10 Hz
    res = subprocess.run([str(root / 'scripts' / 'plot'), str(out), '--out-dir',
                          str(tmp_path / 'png')], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert len(list((tmp_path / 'png').glob('*.png'))) == 5
    bad = subprocess.run([str(root / 'scripts' / 'simulate'), 'no_such'], capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and 'shipped' in bad.stderr


ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.ros
@pytest.mark.slow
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


@pytest.mark.ros
@pytest.mark.slow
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


@pytest.mark.ros
@pytest.mark.slow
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


def test_animate_draws_arrows_and_labels_over_the_dots_they_start_in():
    """A vehicle's thrust and command arrows start inside its dot, under its label: they are
    drawn after the dots and the labels, not by matplotlib's depth sort, which hid them."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker

    from swarmlift_plots import animate

    def marker(kind, points=(), text=''):
        m = Marker(type=kind, text=text)
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
        m.scale.x = m.scale.y = m.scale.z = 0.5
        m.color.a = 1.0
        return m

    arrow = marker(Marker.ARROW, [(0, 0, 0), (0, 0, 2)])
    label = marker(Marker.TEXT_VIEW_FACING, text='1')
    dots = marker(Marker.SPHERE_LIST, [(0, 0, 0), (1, 1, 1)])
    fig = plt.figure()
    ax = fig.add_subplot(projection='3d')
    try:
        animate.draw(ax, 0.0, [arrow, label, dots], np.zeros(3), 3.0)
        assert ax.computed_zorder is False
        kinds = [type(a).__name__ for a in ax.get_children()
                 if type(a).__name__ in ('Path3DCollection', 'Text3D', 'Line3DCollection')]
        assert kinds == ['Path3DCollection', 'Text3D', 'Line3DCollection'], kinds
    finally:
        plt.close(fig)


@pytest.mark.ros
@pytest.mark.slow
def test_mujocos_renderer_draws_a_run_from_its_bag(case1_bag, tmp_path):
    """scripts/animate --renderer mujoco: the scenario's MuJoCo model posed from the bag's
    states (its anchors where the bag's cables start, its agents where the bag's are), drawn
    offscreen into a still with the payload in the middle and into a GIF of a stretch."""
    from PIL import Image

    from swarmlift_plots import render_mujoco
    run_dir, _ = case1_bag
    sc, frames = render_mujoco.frames_of(run_dir / 'run.mcap', 30.0, 31.0, 0.5)
    assert [round(t, 2) for t, _ in frames] == [30.0, 30.5, 31.0]
    painter = render_mujoco.Painter(sc, 320, 240)
    for _, frame in frames:
        painter.pose(frame)
        sites = np.array([painter.data.site(f'anchor{k}').xpos for k in range(sc.physics.n)])
        np.testing.assert_allclose(sites, frame['nodes'][:, 0], atol=1e-9)
        agents = np.array([painter.data.body(f'agent{k}').xpos for k in range(sc.physics.n)])
        np.testing.assert_allclose(agents, frame['r_a'], atol=1e-12)
    tool = str(ROOT / 'scripts' / 'animate')
    res = subprocess.run([tool, str(run_dir), '--renderer', 'mujoco', '--frame', '30', '--out',
                          str(tmp_path / 'f.png')], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and 't = 30.00 s' in res.stdout, res.stdout + res.stderr
    with Image.open(tmp_path / 'f.png') as im:
        rgb = np.asarray(im.convert('RGB')).astype(int)
    h, w, _ = rgb.shape
    blue = (rgb[..., 2] > rgb[..., 0] + 40) & (rgb[..., 2] > 120)   # the payload's colour
    centre = blue[h // 3:2 * h // 3, w // 3:2 * w // 3]
    assert centre.mean() > 0.3 and blue.mean() < 0.5, (centre.mean(), blue.mean())
    res = subprocess.run([tool, str(run_dir), '--renderer', 'mujoco', '--from', '10', '--to',
                          '11', '--fps', '4', '--speed', '1', '--out', str(tmp_path / 'a.gif')],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    with Image.open(tmp_path / 'a.gif') as gif:
        assert gif.n_frames == 5   # 10.0, 10.25, ... 11.0 s
    # no GL back end to render with: one line of what to install, no file
    res = subprocess.run([tool, str(run_dir), '--renderer', 'mujoco', '--frame', '30', '--out',
                          str(tmp_path / 'g.png')], capture_output=True, text=True, timeout=300,
                         env={**os.environ, 'MUJOCO_GL': 'nowhere'})
    assert res.returncode == 2 and 'it needs EGL' in res.stderr and \
        'Traceback' not in res.stderr, res.stderr
    assert not (tmp_path / 'g.png').exists()
