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
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from swarmlift import trajectory  # noqa: E402
from swarmlift.attitude import angles  # noqa: E402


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
    t = traj['t']
    written = []

    def save(fig, name):
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig = plt.figure(figsize=(10, 8))
    _views(fig, [traj['r_P']], ['payload CoM'], goal, obstacles,
           f'Payload trajectory {title}'.strip())
    save(fig, 'payload_trajectory.png')

    fig = plt.figure(figsize=(10, 8))
    n = traj['r_a'].shape[1]
    _views(fig, [traj['r_a'][:, k] for k in range(n)], [f'agent {k + 1}' for k in range(n)],
           goal + [0, 0, 0], obstacles, f'Swarm trajectories {title}'.strip())
    save(fig, 'swarm_trajectory.png')

    az, el = angles(traj['R'])
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, series, want, name in ((axs[0], az, azimuth, 'azimuth'),
                                   (axs[1], el, elevation, 'elevation')):
        ax.plot(t, np.degrees(series), label=f'payload {name}')
        ax.axhline(math.degrees(want), color='k', ls='--', lw=0.8, label='desired')
        ax.set_ylabel(f'{name} [deg]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    # the azimuth of a level payload is undefined: show it only once the tilt exceeds 2 deg
    axs[0].set_ylim(-180, 180)
    axs[1].set_xlabel('t [s]')
    fig.suptitle(f'Payload azimuth and elevation {title}'.strip())
    fig.tight_layout()
    save(fig, 'attitude.png')

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(('x', 'y', 'z')):
        ax.plot(t, traj['w'][:, i], label=f'omega_{name}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('body rate [rad/s]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f'Payload angular velocity {title}'.strip())
    fig.tight_layout()
    save(fig, 'angular_velocity.png')

    fig, ax = plt.subplots(figsize=(8, 4))
    for k in range(traj['tensions'].shape[1]):
        ax.plot(t, traj['tensions'][:, k], lw=0.8, label=f'cable {k + 1}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('tension at anchor [N]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    ax.set_title(f'Cable tensions {title}'.strip())
    fig.tight_layout()
    save(fig, 'cable_tensions.png')
    return written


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
        return 2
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
        return 2
    out = pathlib.Path(args.out_dir) if args.out_dir else src.with_name(src.stem + '_plots')
    from swarmlift.files import folder_problem
    problem = folder_problem(out)
    if problem:
        print(f'plot: error: --out-dir: {problem}', file=sys.stderr)
        return 2
    for path in write_figures(traj, out, info['goal'], info['azimuth'], info['elevation'],
                              info['obstacles'], info['title']):
        print(path)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
