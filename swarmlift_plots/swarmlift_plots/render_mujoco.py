"""Draw a run from its bag with MuJoCo's own renderer, offscreen on the CPU.

The bag carries its scenario: the MuJoCo model of it (swarmlift.engines.mujoco.mjcf, with the
vehicles and agents drawn larger than life) is posed at every frame from the bag's payload
states (pose, cable elements, vehicle attitudes) and agent positions, whichever engine flew
the run. MuJoCo renders through EGL (``MUJOCO_GL=egl``, the default here: Mesa's software
driver suffices) or OSMesa (``MUJOCO_GL=osmesa``); without either there is no offscreen
context, and scripts/animate's default renderer (matplotlib) still works.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import time

import numpy as np

from swarmlift.files import atomic_path

WIDTH, HEIGHT = 800, 600


class NoRenderer(RuntimeError):
    """MuJoCo cannot open an offscreen context here; the message says what is missing."""


HELP = ('it needs EGL (libEGL, e.g. Mesa: apt-get install libegl1) or OSMesa '
        '(MUJOCO_GL=osmesa, apt-get install libosmesa6)')


def _mujoco():
    os.environ.setdefault('MUJOCO_GL', 'egl')   # before mujoco is imported: it reads it once
    try:
        import mujoco
    except (RuntimeError, OSError) as exc:   # its GL back end is chosen at import
        raise NoRenderer(f'MuJoCo cannot render here (MUJOCO_GL='
                         f'{os.environ.get("MUJOCO_GL")}: {exc}); {HELP}') from None
    return mujoco


def frames_of(bag: pathlib.Path, start: float, end: float, every: float):
    """Return the scenario and (t, pose) frames of a bag: a pose holds r_P, R, r_a, nodes, R_v.

    A frame is taken at the first state at or after each multiple of ``every`` s from start
    (every state when 0).
    """
    from rclpy.serialization import deserialize_message

    from payload_msgs.msg import PayloadState
    from swarmlift_bags.bag import open_reader
    from swarmlift_bags.summary import bag_scenario, load_bag
    period = bag_scenario(bag).control_period
    traj, info = load_bag(bag, every=max(1, int(round(every / period))))
    sc = info['scenario']
    attitudes = {}   # tick -> each vehicle's quaternion (w first)
    if sc.vehicle.multirotor:
        with open(bag, 'rb') as f:
            for _, _, msg in open_reader(f).iter_messages(topics=['/payload/state']):
                m = deserialize_message(msg.data, PayloadState)
                attitudes[m.tick] = np.array([[q.w, q.x, q.y, q.z]
                                              for q in m.vehicle_attitudes])
    out, due = [], start
    for i, t in enumerate(traj['t']):
        if t < due - 1e-9 or t > end + 1e-9:
            continue
        out.append((float(t), {'r_P': traj['r_P'][i], 'R': traj['R'][i], 'r_a': traj['r_a'][i],
                               'nodes': traj['nodes'][i],
                               'R_v': attitudes.get(int(round(t / period)))}))
        while every > 0 and due <= t + 1e-9:   # every 0: every state in the window
            due += every
    if not out:
        raise ValueError(f'{bag}: no states between {start:g} and {end:g} s')
    return sc, out


class Painter:
    """The MuJoCo model of a scenario, posed and drawn one frame at a time."""

    def __init__(self, sc, width: int = WIDTH, height: int = HEIGHT) -> None:
        from swarmlift.engines.mujoco import matrix_to_quat, mjcf
        mujoco = self.mj = _mujoco()
        self._quat = matrix_to_quat   # (3, 3) -> w, x, y, z
        self.model = mujoco.MjModel.from_xml_string(mjcf(sc, visual=True))
        self.data = mujoco.MjData(self.model)
        self.sc = sc
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as exc:   # noqa: BLE001 - the GL backends raise many kinds
            raise NoRenderer(f'MuJoCo has no offscreen context (MUJOCO_GL='
                             f'{os.environ.get("MUJOCO_GL")}: {exc}); {HELP}') from None
        m = self.model
        self._adr = {j: int(m.joint(j).qposadr[0]) for j in
                     [m.joint(i).name for i in range(m.njnt)]}
        self.camera = mujoco.MjvCamera()
        self.camera.distance = 4.5 * (sc.payload_radius + sc.physics.cable_length)
        self.camera.azimuth, self.camera.elevation = 135.0, -16.0
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 1
        self.option.sitegroup[:] = 0

    def pose(self, frame: dict) -> None:
        """Set the model to one frame's pose (positions only) and compute its kinematics."""
        q, a = self.data.qpos, self._adr
        q[a['payload_x']:a['payload_x'] + 3] = frame['r_P']
        q[a['payload_rot']:a['payload_rot'] + 4] = self._quat(frame['R'])
        for k, r in enumerate(frame['r_a']):
            q[a[f'agent{k}_x']:a[f'agent{k}_x'] + 3] = r
            if frame['R_v'] is not None and f'agent{k}_rot' in a:
                q[a[f'agent{k}_rot']:a[f'agent{k}_rot'] + 4] = frame['R_v'][k]
            for j in range(self.sc.physics.t_n):
                if f'element{k}_{j}_x' in a:
                    q[a[f'element{k}_{j}_x']:a[f'element{k}_{j}_x'] + 3] = \
                        frame['nodes'][k, j + 1]
        self.mj.mj_kinematics(self.model, self.data)
        self.mj.mj_tendon(self.model, self.data)

    def draw(self, frame: dict) -> np.ndarray:
        """Return one frame's picture (height, width, 3) uint8, the camera on the payload."""
        self.pose(frame)
        self.camera.lookat[:] = frame['r_P']
        if self.sc.ground is not None:   # the ground in sight: halfway down to it
            self.camera.lookat[2] = 0.5 * (frame['r_P'][2] + self.sc.ground.height)
        self.renderer.update_scene(self.data, self.camera, self.option)
        return self.renderer.render()


def write(sc, frames, out: pathlib.Path, fps: float, size=(WIDTH, HEIGHT),
          progress=print) -> None:
    """Draw every frame into ``out``: a .png (the first frame), .gif, or .mp4 (ffmpeg)."""
    painter = Painter(sc, *size)
    t0 = time.monotonic()
    pictures = []
    ffmpeg = None
    with atomic_path(out) as tmp:
        if out.suffix == '.mp4':
            ffmpeg = subprocess.Popen(
                [shutil.which('ffmpeg'), '-loglevel', 'error', '-y', '-f', 'rawvideo',
                 '-pix_fmt', 'rgb24', '-s', f'{size[0]}x{size[1]}', '-r', f'{fps:g}', '-i', '-',
                 '-pix_fmt', 'yuv420p', '-f', 'mp4', str(tmp)], stdin=subprocess.PIPE)
        for i, (t, frame) in enumerate(frames):
            picture = painter.draw(frame)
            if ffmpeg is not None:
                ffmpeg.stdin.write(picture.tobytes())
            else:
                pictures.append(picture)
            if i % 50 == 49:
                progress(f'animate: frame {i + 1}/{len(frames)} (t = {t:.1f} s, '
                         f'{time.monotonic() - t0:.0f} s)')
        from PIL import Image
        if ffmpeg is not None:
            ffmpeg.stdin.close()
            if ffmpeg.wait() != 0:
                raise OSError(f'ffmpeg failed writing {out}')
        elif out.suffix == '.png':
            Image.fromarray(pictures[0]).save(tmp, format='PNG')
        else:
            images = [Image.fromarray(p).quantize(colors=128) for p in pictures]
            images[0].save(tmp, format='GIF', save_all=True, append_images=images[1:],
                           duration=int(round(1000 / fps)), loop=0)
