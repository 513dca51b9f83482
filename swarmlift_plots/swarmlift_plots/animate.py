"""Draw a run's 3D scene from its bag into an animation or one still frame.

animate: an animation (GIF, or MP4 where ffmpeg is installed) or one still frame (PNG) of a
run, drawn from its bag's 3D scene (``/swarm/markers``, swarmlift_ros.scene): what Foxglove
shows, without Foxglove.

    scripts/animate BAG|RUN_DIR [--out FILE.gif|.mp4] [--fps F] [--speed X] [--from T] [--to T]
    scripts/animate BAG|RUN_DIR --frame T --out FILE.png
    scripts/animate BAG|RUN_DIR --renderer mujoco [...]

With ``--renderer mujoco`` the run is drawn by MuJoCo's own renderer instead (offscreen, on the
CPU: swarmlift_plots.render_mujoco), from the bag's states and its scenario's MuJoCo model.

It draws the markers by their type, whatever their namespace: spheres and sphere lists, line
strips with their per-vertex colours, arrows, the cylinder (its rim and axis), and the agents'
labels; the view is fixed over the animation (the scene's extent). A frame every 1/F s of the
animation shows the scene X times as fast as the run (sim time), with the sim time on it.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import shutil
import sys
import time

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from swarmlift.exitcodes import ExitCode
from swarmlift.files import (
    atomic_path,
    folder_problem,
    make_folder,
    write_failed,
)
from swarmlift_bags.bag import bag_path, open_reader, reading, require_finished
from swarmlift_ros import scene as kinds

TOPIC = '/swarm/markers'


class NoScene(ValueError):
    """A bag without the 3D scene (recorded with --topics, or with marker_rate 0)."""


def scene_frames(bag: pathlib.Path, start: float = 0.0, end: float = math.inf,
                 every: float = 0.0) -> list[tuple[float, list]]:
    """Return (sim time, markers) of the bag's scene frames between start and end.

    A frame is taken at the first message at or after each multiple of ``every`` s from start
    (every message when 0). Its markers are all those shown then, as a viewer keeps them: a
    message carries only what changed (scene.SLOW every scene.TRAIL_EVERY s), so the markers
    of the messages in the TRAIL_EVERY s before a frame are held by (namespace, id).
    """
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray
    require_finished(bag)
    out: list[tuple[float, list]] = []
    held: dict[tuple[str, int], object] = {}
    due = start
    # a little more than one slow period: the slow markers of the frame before are held too
    lead = 2 * kinds.TRAIL_EVERY
    with open(bag, 'rb') as f:
        for _, _, message in open_reader(f).iter_messages(topics=[TOPIC], log_time_order=True):
            t = message.log_time * 1e-9
            if t > end + 1e-9:
                break
            if t < due - lead - 1e-9:
                continue
            for m in deserialize_message(message.data, MarkerArray).markers:
                held[m.ns, m.id] = m
            if t < start - 1e-9 or t < due - 1e-9:
                continue
            out.append((t, list(held.values())))
            while every > 0 and due <= t + 1e-9:
                due += every
    if not out:
        raise NoScene(f'{bag}: no {TOPIC} in the bag between {start:g} and {end:g} s (a bag '
                      'recorded with --topics, or a sim with marker_rate 0)')
    return out


def _xyz(points) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points]).reshape(-1, 3)


def _rgba(c) -> tuple:
    return (c.r, c.g, c.b, c.a)


def extent(frames) -> tuple[np.ndarray, float]:
    """Centre and half-size of a cube holding every point of every frame."""
    pts = [np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]])
           for _, markers in frames for m in markers if not _detection(m)] + \
        [_xyz(m.points) for _, markers in frames for m in markers]
    allp = np.vstack([p for p in pts if len(p)])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.05, 1.0)


def _detection(m) -> bool:
    """Return whether a marker is an obstacle's detection sphere (a radius, not a body)."""
    return m.type == kinds.SPHERE and m.scale.x >= 2.0


def _rotation(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def draw(ax, t: float, markers, centre: np.ndarray, half: float, title: str = '') -> None:
    """One scene frame on a 3D axes, each marker by its type."""
    ax.cla()
    # drawn in order, labels and then arrows last: a vehicle's thrust and command arrows
    # start inside its dot, under its label, and would hide under matplotlib's depth sort
    ax.computed_zorder = False
    ring = np.linspace(0, 2 * np.pi, 33)
    last = {kinds.TEXT_VIEW_FACING: 1, kinds.ARROW: 2}
    for m in sorted(markers, key=lambda m: last.get(m.type, 0)):
        color = _rgba(m.color)
        pos = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        pts = _xyz(m.points)
        if _detection(m):   # its equator
            r = m.scale.x / 2
            ax.plot(pos[0] + r * np.cos(ring), pos[1] + r * np.sin(ring),
                    np.full_like(ring, pos[2]), color=color[:3], alpha=0.5, lw=0.8)
        elif m.type == kinds.SPHERE_LIST:
            cols = [_rgba(c) for c in m.colors] or [color]
            ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], c=cols, s=120 * m.scale.x,
                       depthshade=False)
        elif m.type == kinds.SPHERE:
            ax.scatter([pos[0]], [pos[1]], [pos[2]], color=color, s=200 * m.scale.x,
                       depthshade=False)
        elif m.type == kinds.LINE_STRIP and len(pts) > 1:
            cols = [_rgba(c) for c in m.colors]
            width = max(0.6, 25 * m.scale.x)
            if cols:
                for i in range(len(pts) - 1):
                    ax.plot(*pts[i:i + 2].T, color=cols[i][:3], alpha=cols[i][3], lw=width)
            else:
                ax.plot(*pts.T, color=color[:3], alpha=color[3], lw=width)
        elif m.type == kinds.ARROW and len(pts) == 2:
            d = pts[1] - pts[0]
            ax.quiver(*pts[0], *d, color=color[:3], alpha=color[3], arrow_length_ratio=0.2,
                      lw=1.5)
        elif m.type == kinds.CYLINDER:
            R = _rotation(m.pose.orientation)
            r, h = m.scale.x / 2, m.scale.z / 2
            circle = np.stack([r * np.cos(ring), r * np.sin(ring), np.zeros_like(ring)], 1)
            for z in (-h, h):
                rim = pos + (circle + [0, 0, z]) @ R.T
                ax.plot(*rim.T, color=color[:3], alpha=max(color[3], 0.6), lw=1.5)
            for a in ring[:-1:4]:
                gen = pos + np.array([[r * np.cos(a), r * np.sin(a), -h],
                                      [r * np.cos(a), r * np.sin(a), h]]) @ R.T
                ax.plot(*gen.T, color=color[:3], alpha=color[3], lw=0.8)
        elif m.type == kinds.TEXT_VIEW_FACING:
            ax.text(pos[0], pos[1], pos[2], m.text, fontsize=7, color='k')
        elif m.type == kinds.CUBE:   # the ground: its top, where the view shows it
            top = pos[2] + m.scale.z / 2
            x0, x1 = max(pos[0] - m.scale.x / 2, centre[0] - half), \
                min(pos[0] + m.scale.x / 2, centre[0] + half)
            y0, y1 = max(pos[1] - m.scale.y / 2, centre[1] - half), \
                min(pos[1] + m.scale.y / 2, centre[1] + half)
            if x0 < x1 and y0 < y1:
                xs, ys = np.meshgrid([x0, x1], [y0, y1])
                ax.plot_surface(xs, ys, np.full_like(xs, top), color=color[:3],
                                alpha=color[3] * 0.6, shade=False)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(centre[2] - half, 0.0), max(centre[2] - half, 0.0) + 2 * half)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_title(f'{title}  t = {t:6.2f} s'.strip())


def _parser() -> argparse.ArgumentParser:
    """Return the command line's parser."""
    ap = argparse.ArgumentParser(prog='animate', description=__doc__.splitlines()[0])
    ap.add_argument('bag', help='a bag, or a run folder (its run.mcap)')
    ap.add_argument('--out', help='FILE.gif or FILE.mp4 (ffmpeg), or FILE.png with --frame '
                    '(default: beside the bag, animation.gif or frame_<T>.png)')
    ap.add_argument('--fps', type=float, default=10.0, help='frames per second (default 10)')
    ap.add_argument('--speed', type=float, default=2.0,
                    help='sim s per second of animation (default 2)')
    ap.add_argument('--from', dest='start', type=float, default=0.0, help='sim s (default 0)')
    ap.add_argument('--to', dest='end', type=float, default=math.inf,
                    help='sim s (default: the end)')
    ap.add_argument('--frame', type=float, metavar='T', help='one still frame at sim time T')
    ap.add_argument('--dpi', type=int, default=90)
    ap.add_argument('--renderer', choices=('matplotlib', 'mujoco'), default='matplotlib',
                    help="matplotlib: the bag's 3D scene (default); mujoco: MuJoCo's renderer "
                    'of the scenario posed from the states (EGL or OSMesa)')
    return ap


def _out_problem(out: pathlib.Path, still: bool) -> str | None:
    """Return what keeps ``out`` from taking the animation (or the still frame), or None."""
    if out.suffix not in ('.gif', '.mp4', '.png') or (out.suffix == '.png') != still:
        return '--out must be a .gif or .mp4, or a .png with --frame'
    if out.suffix == '.mp4' and shutil.which('ffmpeg') is None:
        return '.mp4 needs ffmpeg (not found); write a .gif instead'
    problem = folder_problem(out.absolute().parent)
    return f'--out {out}: {problem}' if problem else None


def _write_animation(fig, ax, frames, out: pathlib.Path, args, centre, half, title) -> None:
    """Draw every frame into the .gif or .mp4 ``out``, with a progress line every 50."""
    from matplotlib.animation import FFMpegWriter, PillowWriter
    writer = PillowWriter(fps=args.fps) if out.suffix == '.gif' else FFMpegWriter(fps=args.fps)
    t0 = time.monotonic()
    with atomic_path(out) as tmp, writer.saving(fig, str(tmp), args.dpi):
        for i, (t, markers) in enumerate(frames):
            draw(ax, t, markers, centre, half, title)
            writer.grab_frame()
            if i % 50 == 49:
                print(f'animate: frame {i + 1}/{len(frames)} (t = {t:.1f} s, '
                      f'{time.monotonic() - t0:.0f} s)', flush=True)
    print(f'animate: {out}: {len(frames)} frames, {frames[0][0]:.1f}-{frames[-1][0]:.1f} s of '
          f'sim time at {args.speed:g}x, {args.fps:g} fps')


def _mujoco(bag: pathlib.Path, out: pathlib.Path, still: bool, args) -> int:
    """Draw the run with MuJoCo's renderer into ``out``; return the exit code."""
    from swarmlift_plots import render_mujoco
    with reading(bag):
        if still:
            sc, frames = render_mujoco.frames_of(bag, args.frame - 0.05, args.frame + 0.05, 0.0)
            frames = [min(frames, key=lambda f: abs(f[0] - args.frame))]
        else:
            sc, frames = render_mujoco.frames_of(bag, args.start, args.end,
                                                 args.speed / args.fps)
    make_folder(out)
    try:
        render_mujoco.write(sc, frames, out, args.fps,
                            progress=lambda line: print(line, flush=True))
    except render_mujoco.NoRenderer as exc:
        print(f'animate: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    except OSError as exc:
        return write_failed('animate', out, exc, ': no file written')
    what = f't = {frames[0][0]:.2f} s' if still else \
        f'{len(frames)} frames, {frames[0][0]:.1f}-{frames[-1][0]:.1f} s of sim time at ' \
        f'{args.speed:g}x, {args.fps:g} fps'
    print(f'animate: {out} (MuJoCo): {what}')
    return ExitCode.OK


def main(argv: list[str] | None = None) -> int:
    """Write the animation or the still frame; return the exit code."""
    args = _parser().parse_args(argv)
    for name in ('fps', 'speed'):
        if not getattr(args, name) > 0:
            print(f'animate: error: --{name} must be > 0', file=sys.stderr)
            return ExitCode.BAD_INPUT
    still = args.frame is not None
    try:
        bag = bag_path(args.bag)
        # the output is checked before the bag is read: reading a long run takes seconds
        out = pathlib.Path(args.out or bag.with_name(
            f'frame_{args.frame:g}.png' if still else 'animation.gif'))
        problem = _out_problem(out, still)
        if problem:
            print(f'animate: error: {problem}', file=sys.stderr)
            return ExitCode.BAD_INPUT
        if args.renderer == 'mujoco':
            return _mujoco(bag, out, still, args)
        with reading(bag):
            if still:
                frames = scene_frames(bag, args.frame - 0.05, args.frame + 0.05)
                frames = [min(frames, key=lambda f: abs(f[0] - args.frame))]
            else:
                frames = scene_frames(bag, args.start, args.end, every=args.speed / args.fps)
    except (OSError, ValueError) as exc:
        print(f'animate: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    make_folder(out)
    centre, half = extent(frames)
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection='3d')
    title = bag.resolve().parent.name
    try:
        if out.suffix == '.png':
            draw(ax, *frames[0], centre, half, title)
            with atomic_path(out) as tmp:
                fig.savefig(tmp, dpi=args.dpi)
            print(f'animate: {out} (t = {frames[0][0]:.2f} s)')
            return ExitCode.OK
        _write_animation(fig, ax, frames, out, args, centre, half, title)
    except OSError as exc:
        return write_failed('animate', out, exc, ': no file written')
    return ExitCode.OK


if __name__ == '__main__':
    sys.exit(main())
