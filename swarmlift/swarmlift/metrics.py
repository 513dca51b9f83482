"""Summarize a mission from its trajectory alone.

The same function serves the in-process runner, the sim node and a bag. Never imports
rclpy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from swarmlift import plan
from swarmlift.attitude import angles, normal_of


class _Numbers:
    """A record of numbers that goes to JSON and back (a NaN is written null)."""

    def as_dict(self) -> dict:
        """Return the record as a mapping of field to value."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict):
        """Return the record of a mapping ``as_dict`` made, read back from JSON (null: NaN)."""
        return cls(**{k: math.nan if v is None else v for k, v in data.items()})


@dataclass
class Summary(_Numbers):
    """The numbers a run is judged by."""

    final_position_error: float      # m
    final_azimuth_deg: float
    final_elevation_deg: float
    final_tilt_error_deg: float      # angle between body z and the desired normal
    max_angular_rate: float          # rad/s
    settle_time_position: float      # s, within 0.5 m for good (NaN: never)
    settle_time_attitude: float      # s, within 2 deg for good (NaN: never)
    min_obstacle_to_payload: float   # m (NaN: no obstacle)
    min_obstacle_to_agents: float
    min_obstacle_to_cables: float
    min_agent_separation: float      # m
    agents_lost: int
    commands_rejected: int
    real_time_factor: float          # sim seconds per wall second (NaN: not measured)
    duration: float                  # s of sim time covered

    def lines(self) -> list[str]:
        """Return the summary as the lines the commands print."""
        f = self
        return [
            f'final payload position error   {f.final_position_error:8.3f} m',
            f'final azimuth / elevation      {f.final_azimuth_deg:8.2f} / '
            f'{f.final_elevation_deg:.2f} deg',
            f'final tilt error               {f.final_tilt_error_deg:8.2f} deg',
            f'max payload angular rate       {f.max_angular_rate:8.3f} rad/s',
            f'settle time 0.5 m / 2 deg      {f.settle_time_position:8.1f} / '
            f'{f.settle_time_attitude:.1f} s',
            f'min obstacle distance payload  {f.min_obstacle_to_payload:8.2f} m',
            f'min obstacle distance agents   {f.min_obstacle_to_agents:8.2f} m',
            f'min obstacle distance cables   {f.min_obstacle_to_cables:8.2f} m',
            f'min agent separation           {f.min_agent_separation:8.2f} m',
            f'agents lost                    {f.agents_lost:8d}',
            f'commands rejected              {f.commands_rejected:8d}',
            f'real-time factor               {f.real_time_factor:8.1f}',
            f'sim time                       {f.duration:8.1f} s',
        ]



def cylinder_distance(points: np.ndarray, r_P: np.ndarray, R: np.ndarray, radius: float,
                      length: float) -> np.ndarray:
    """Return the distance (m) of world points to the solid payload cylinder.

    Points are (..., 3); the cylinder lies along body z, centred at the CoM; 0 inside. r_P (3,), R
    (3, 3).
    """
    q = (points - r_P) @ R
    dr = np.maximum(np.hypot(q[..., 0], q[..., 1]) - radius, 0.0)
    dh = np.maximum(np.abs(q[..., 2]) - length / 2, 0.0)
    return np.hypot(dr, dh)


def segment_distance(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of point o (3,) to segments a-b (..., 3)."""
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
    s = np.clip(np.sum((o - a) * ab, axis=-1) / denom, 0.0, 1.0)
    closest = a + s[..., None] * ab
    return np.linalg.norm(o - closest, axis=-1)


def _settle_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    bad = np.flatnonzero(err > tol)
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == len(t) - 1:
        return math.nan
    return float(t[bad[-1] + 1])


def summarize_run(sc, traj: dict, commands_rejected: int = 0,
                  real_time_factor: float = math.nan) -> Summary:
    """Return the summary of a run of scenario ``sc``.

    ``sc`` is a swarmlift.scenario.Scenario; the one call of the in-process runner, the sim
    node and a bag's summary.
    """
    m = sc.mission
    goal, azimuth, elevation = m.goal, m.azimuth, m.elevation
    if m.delivery or sc.goals:   # where the last plan ends: on the ground, if set down
        goal, normal = plan.target(m, sc.goals, sc.control_period, centre_of(sc))
        goal = np.array(goal)
        azimuth, elevation = math.atan2(normal[1], normal[0]), math.asin(min(normal[2], 1.0))
    return summarize(traj, goal, azimuth, elevation,
                     sc.obstacles, sc.payload_radius, sc.payload_length,
                     commands_rejected=commands_rejected, real_time_factor=real_time_factor)


def summarize(traj: dict, goal: np.ndarray, azimuth: float, elevation: float,
              obstacles: np.ndarray, payload_radius: float, payload_length: float,
              commands_rejected: int = 0, real_time_factor: float = math.nan) -> Summary:
    """Return the summary of a trajectory flown towards a goal and attitude."""
    t = traj['t']
    pos_err = np.linalg.norm(traj['r_P'] - goal, axis=1)
    az, el = angles(traj['R'])
    nd = normal_of(azimuth, elevation)
    tilt = np.degrees(np.arccos(np.clip(traj['R'][:, :, 2] @ nd, -1.0, 1.0)))
    r_a = traj['r_a']
    n = r_a.shape[1]
    d = np.linalg.norm(r_a[:, :, None, :] - r_a[:, None, :, :], axis=3)
    d[:, np.arange(n), np.arange(n)] = np.inf
    obst_p = obst_a = obst_c = math.nan
    if len(obstacles):
        obst_p = obst_a = obst_c = math.inf
        nodes = traj['nodes']
        for o in obstacles:
            for i in range(len(t)):
                obst_p = min(obst_p, float(cylinder_distance(o, traj['r_P'][i], traj['R'][i],
                                                             payload_radius, payload_length)))
            obst_a = min(obst_a, float(np.linalg.norm(r_a - o, axis=2).min()))
            obst_c = min(obst_c, float(segment_distance(o, nodes[:, :, :-1],
                                                        nodes[:, :, 1:]).min()))
    return Summary(
        final_position_error=float(pos_err[-1]),
        final_azimuth_deg=float(np.degrees(az[-1])),
        final_elevation_deg=float(np.degrees(el[-1])),
        final_tilt_error_deg=float(tilt[-1]),
        max_angular_rate=float(np.linalg.norm(traj['w'], axis=1).max()),
        settle_time_position=_settle_time(t, pos_err, 0.5),
        settle_time_attitude=_settle_time(t, tilt, 2.0),
        min_obstacle_to_payload=obst_p, min_obstacle_to_agents=obst_a,
        min_obstacle_to_cables=obst_c,
        min_agent_separation=float(d.min()),
        agents_lost=int(np.any(traj['lost'], axis=0).sum()),
        commands_rejected=int(commands_rejected),
        real_time_factor=float(real_time_factor),
        duration=float(t[-1] - t[0]),
    )


@dataclass
class Delivery(_Numbers):
    """The numbers a delivery (swarmlift.plan) is judged by, beside its Summary."""

    lift_peak_tension_ratio: float   # the largest anchor tension from the lift's start to
    #                                  the end of the first move, over the hover share m_P g / n
    set_down_error: float            # m, x-y: where the payload rests, from the goal
    set_down_tilt_deg: float         # the resting payload's body z from the vertical
    touch_down_speed: float          # m/s, the payload's vertical speed as it meets the ground
    landed_clearance: float          # m: the nearest live agent to the payload's cylinder, at
    #                                  the end (a lost one lies where it fell)
    landed_separation: float         # m: the two nearest live agents at the end
    agents_landed: int               # live agents within 0.1 m of the ground at the end

    def lines(self) -> list[str]:
        """Return the report as the lines the commands print."""
        f = self
        return [
            f'lift-off peak tension / share  {f.lift_peak_tension_ratio:8.2f}',
            f'set-down error / tilt          {f.set_down_error:8.3f} m / '
            f'{f.set_down_tilt_deg:.2f} deg',
            f'touch-down speed               {f.touch_down_speed:8.3f} m/s',
            f'landed: clear of payload       {f.landed_clearance:8.2f} m',
            f'landed: agent separation       {f.landed_separation:8.2f} m',
            f'agents landed                  {f.agents_landed:8d}',
        ]



def centre_of(sc):
    """Return p and dp/dt of Eq. 65 at t, as the agents of ``sc`` integrate it."""
    from swarmlift.controller import AgentController
    ctrl = AgentController(sc.control, sc.mission, sc.control_period)
    return ctrl.centre_at


def delivery(sc, traj: dict) -> Delivery:
    """Return the delivery report of a run of scenario ``sc``; NaN where a phase is absent.

    The lift-offs are those of every plan the run flew (the mission's and its goals'); the
    set-down that of the last.
    """
    m, ph = sc.mission, sc.physics
    plans = plan.pieces(m, sc.goals, sc.control_period, centre_of(sc))
    t, r_P, R = traj['t'], traj['r_P'], traj['R']
    share = ph.m_P * ph.g / ph.n
    peak = math.nan
    ends = [a for a, _ in plans[1:]] + [math.inf]
    during = np.zeros(len(t), dtype=bool)
    for (start, pl), end in zip(plans, ends, strict=True):
        if pl.lift_off and pl.segments and start <= pl.t_lift < end:
            first = pl.segments[0]
            during |= (t >= pl.t_lift) & (t <= first.t1 + pl.timing.dwell)
    if during.any():
        peak = float(traj['tensions'][during].max() / share)
    err = tilt = speed = clear = sep = math.nan
    landed = 0
    ground = m.rest_height - 0.5 * sc.payload_length
    pl = plans[-1][1] if plans else None
    if pl is not None and pl.set_down and pl.segments:
        goal = plan.target(m, sc.goals, sc.control_period, centre_of(sc))[0]
        err = float(np.hypot(r_P[-1, 0] - goal[0], r_P[-1, 1] - goal[1]))
        tilt = float(np.degrees(np.arccos(np.clip(R[-1, 2, 2], -1.0, 1.0))))
        # the payload's lowest point: its centre less the half-extent of its tilted cylinder
        bz = R[:, 2, :]   # rows: the world z of the body axes
        low = r_P[:, 2] - 0.5 * sc.payload_length * np.abs(bz[:, 2]) - \
            sc.payload_radius * np.hypot(bz[:, 0], bz[:, 1])
        down = np.flatnonzero((t >= pl.segments[-1].t0) & (low <= ground + 0.01))
        if down.size:
            vz = np.gradient(r_P[:, 2], t)
            i = down[0]
            speed = float(np.abs(vz[max(i - 2, 0):i + 1]).max())
        r_a = traj['r_a'][-1][~np.asarray(traj['lost'][-1], dtype=bool)]   # the live ones
        on = np.abs(r_a[:, 2] - ground) < 0.1
        landed = int(on.sum())
        clear = float(cylinder_distance(r_a, r_P[-1], R[-1], sc.payload_radius,
                                        sc.payload_length).min())
        d = np.linalg.norm(r_a[:, None] - r_a[None], axis=2) + np.diag(np.full(len(r_a), np.inf))
        sep = float(d.min()) if len(r_a) > 1 else math.nan
    return Delivery(peak, err, tilt, speed, clear, sep, landed)


def summary_lines(data: dict) -> list[str]:
    """Return the lines of a summary.json's mapping: the summary, and a delivery's report."""
    lines = Summary.from_dict(data['summary']).lines()
    if data.get('delivery'):
        lines += Delivery.from_dict(data['delivery']).lines()
    return lines
