"""The paper's figures from a trajectory (swarmlift.trajectory), as PNG files.

payload_trajectory.png  payload CoM path in 3D with x-y, y-z and x-z projections (Fig. 19)
swarm_trajectory.png    every agent's path, same views (Fig. 20)
attitude.png            azimuth and elevation of the payload vs time (Fig. 21)
angular_velocity.png    payload body rates vs time (Fig. 22)
cable_tensions.png      tension of each cable at its anchor vs time
"""

from __future__ import annotations

import math
import pathlib

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from swarmlift import trajectory
from swarmlift.attitude import angles
from swarmlift.exitcodes import ExitCode
from swarmlift.files import atomic_path, write_failed


def _views(fig, paths, labels, goal, obstacles, title):
    ax3 = fig.add_subplot(2, 2, 1, projection='3d')
    axes = [fig.add_subplot(2, 2, i) for i in (2, 3, 4)]
    views = [((0, 1), 'x [m]', 'y [m]', 'x-y'), ((1, 2), 'y [m]', 'z [m]', 'y-z'),
             ((0, 2), 'x [m]', 'z [m]', 'x-z')]
    for path, label in zip(paths, labels, strict=False):
        line, = ax3.plot(path[:, 0], path[:, 1], path[:, 2], lw=1.2, label=label)
        for ax, ((i, j), _, _, _) in zip(axes, views, strict=False):
            ax.plot(path[:, i], path[:, j], lw=1.2, color=line.get_color())
    for pts, marker, name in ((np.atleast_2d(goal), 'o', 'goal'), (obstacles, '*', 'obstacle')):
        if len(pts):
            ax3.scatter(pts[:, 0], pts[:, 1], pts[:, 2], marker=marker, s=80, color='k',
                        label=name)
            for ax, ((i, j), _, _, _) in zip(axes, views, strict=False):
                ax.scatter(pts[:, i], pts[:, j], marker=marker, s=80, color='k')
    ax3.set_xlabel('x [m]')
    ax3.set_ylabel('y [m]')
    ax3.set_zlabel('z [m]')
    ax3.set_title('3D')
    if len(paths) <= 8:
        ax3.legend(fontsize=7, loc='upper left')
    for ax, (_, xl, yl, name) in zip(axes, views, strict=False):
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
        ax.set_aspect('equal', adjustable='datalim')
    fig.suptitle(title)
    fig.tight_layout()


def write_figures(traj: dict, out_dir: str | pathlib.Path, goal: np.ndarray,
                  azimuth: float, elevation: float, obstacles: np.ndarray,
                  title: str = '') -> list[pathlib.Path]:
    """Write the PNGs into ``out_dir``; returns their paths."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = [
        ('payload_trajectory.png', _payload_figure(traj, goal, obstacles, title)),
        ('swarm_trajectory.png', _swarm_figure(traj, goal, obstacles, title)),
        ('attitude.png', _attitude_figure(traj, azimuth, elevation, title)),
        ('angular_velocity.png', _series_figure(
            traj['t'], traj['w'], [f'omega_{c}' for c in 'xyz'], 'body rate [rad/s]',
            f'Payload angular velocity {title}', fontsize=8)),
        ('cable_tensions.png', _series_figure(
            traj['t'], traj['tensions'],
            [f'cable {k + 1}' for k in range(traj['tensions'].shape[1])],
            'tension at anchor [N]', f'Cable tensions {title}', fontsize=7, ncol=4, lw=0.8)),
    ]
    written = []
    try:
        for name, fig in figures:
            with atomic_path(out / name) as tmp:   # never a half-written figure
                fig.savefig(tmp, dpi=110)
            written.append(out / name)
    finally:
        for _, fig in figures:
            plt.close(fig)
    return written


def _payload_figure(traj: dict, goal, obstacles, title: str):
    """Return the three views of the payload CoM's path."""
    fig = plt.figure(figsize=(10, 8))
    _views(fig, [traj['r_P']], ['payload CoM'], goal, obstacles,
           f'Payload trajectory {title}'.strip())
    return fig


def _swarm_figure(traj: dict, goal, obstacles, title: str):
    """Return the three views of every agent's path."""
    fig = plt.figure(figsize=(10, 8))
    n = traj['r_a'].shape[1]
    _views(fig, [traj['r_a'][:, k] for k in range(n)], [f'agent {k + 1}' for k in range(n)],
           goal + [0, 0, 0], obstacles, f'Swarm trajectories {title}'.strip())
    return fig


def _attitude_figure(traj: dict, azimuth: float, elevation: float, title: str):
    """Return the payload's azimuth and elevation against the commanded ones."""
    az, el = angles(traj['R'])
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, series, want, name in ((axs[0], az, azimuth, 'azimuth'),
                                   (axs[1], el, elevation, 'elevation')):
        ax.plot(traj['t'], np.degrees(series), label=f'payload {name}')
        ax.axhline(math.degrees(want), color='k', ls='--', lw=0.8, label='desired')
        ax.set_ylabel(f'{name} [deg]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    # the azimuth of a level payload is undefined: show it only once the tilt exceeds 2 deg
    axs[0].set_ylim(-180, 180)
    axs[1].set_xlabel('t [s]')
    fig.suptitle(f'Payload azimuth and elevation {title}'.strip())
    fig.tight_layout()
    return fig


def _series_figure(t, values, labels: list[str], ylabel: str, title: str, fontsize: int,
                   ncol: int = 1, lw: float | None = None):
    """Return one plot of the columns of ``values`` over t."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, label in enumerate(labels):
        ax.plot(t, values[:, i], lw=lw, label=label)
    ax.set_xlabel('t [s]')
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=fontsize, ncol=ncol)
    ax.set_title(title.strip())
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    """Write the paper's figures of a run (``scripts/plot RUN``)."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(prog='plot', description='Write the paper figures as PNG.')
    ap.add_argument('run', help='a .npz from scripts/simulate --out, or a recorded .mcap bag')
    ap.add_argument('--out-dir', help='folder for the PNGs (default: beside the run, '
                    '<run>_plots/)')
    args = ap.parse_args(argv)
    src = pathlib.Path(args.run)
    if not src.exists():
        print(f'plot: error: {src} does not exist', file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        if src.is_dir() or src.suffix != '.npz':
            from swarmlift_bags.bag import bag_path
            src = bag_path(src)
        if src.suffix == '.npz':
            traj, info = trajectory.load(src)
        else:
            from swarmlift_bags.bag import reading
            from swarmlift_bags.summary import load_bag
            with reading(src):
                traj, info = load_bag(src)
    except (OSError, ValueError) as exc:
        print(f'plot: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    out = pathlib.Path(args.out_dir) if args.out_dir else src.with_name(src.stem + '_plots')
    from swarmlift.files import folder_problem
    problem = folder_problem(out)
    if problem:
        print(f'plot: error: --out-dir: {problem}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    try:
        written = write_figures(traj, out, info['goal'], info['azimuth'], info['elevation'],
                                info['obstacles'], info['title'])
    except OSError as exc:
        return write_failed('plot', out, exc)
    for path in written:
        print(path)
    return ExitCode.OK


if __name__ == '__main__':
    raise SystemExit(main())
