"""Read a recorded run back: its trajectory and its run summary from the bag alone.

The trajectory has swarmlift.metrics' layout; ``scripts/summary BAG`` prints the summary.

The bag carries the merged scenario in its rosbag2 metadata (``custom_data``), the payload
ground truth on ``/payload/state``, every agent's position on its ``/agent_<k>/state``, its
p(t) on ``/agent_<k>/cmd``, and losses, rejections and the real-time factor on
``/sim/events``. The samples are the ticks the sim's own recorder samples (the scenario's
output rate), so the summary is the one the launcher printed.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import re
import sys

import numpy as np
import yaml

from swarmlift import goals as goals_mod
from swarmlift import metrics, trajectory
from swarmlift.attitude import quaternion_to_rotation
from swarmlift.exitcodes import ExitCode
from swarmlift.scenario import Scenario, build
from swarmlift_bags import coverage
from swarmlift_bags.bag import SCENARIO_KEY, bag_path, custom_data, open_reader, reading
from swarmlift_ros.topics import SimEventKind as SimEvent

AGENT_TOPIC = re.compile(r'^/agent_(\d+)/(state|cmd)$')


def bag_scenario(path: str | pathlib.Path) -> Scenario:
    """Return the scenario a bag carries in its metadata."""
    custom = custom_data(path)
    if SCENARIO_KEY not in custom:
        raise ValueError(f'{path}: no swarmlift scenario in the bag metadata (custom_data); '
                         'a recorder started by hand stores it with --scenario')
    return build(yaml.safe_load(custom[SCENARIO_KEY]), str(path))


@dataclasses.dataclass
class _Read:
    """What load_bag takes of a bag's messages, by tick."""

    payload: dict = dataclasses.field(default_factory=dict)   # tick: PayloadState
    agents: dict = dataclasses.field(default_factory=dict)    # tick: (n, 3) positions
    centres: dict = dataclasses.field(default_factory=dict)   # tick: {agent: p(t)}
    events: list = dataclasses.field(default_factory=list)    # (t, kind, agent, detail)
    goals: dict = dataclasses.field(default_factory=dict)     # seq: swarmlift.goals.Goal
    rejected: int = 0
    rtf: float = math.nan


def _read_messages(path, sc, every: int) -> _Read:
    """Read the payload, agent and event messages of a bag, every ``every`` ticks."""
    n = sc.physics.n
    got = _Read()
    with open(path, 'rb') as f:
        from mcap_ros2.decoder import DecoderFactory  # decodes by the schemas the bag holds
        reader = open_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=['/payload/state', '/sim/events', '/mission/goals'] +
                [f'/agent_{k}/{kind}' for k in range(1, n + 1) for kind in ('state', 'cmd')]):
            topic = channel.topic
            if topic == '/payload/state':
                if msg.tick % every == 0:
                    got.payload[msg.tick] = msg
            elif topic == '/mission/goals':
                got.goals[msg.seq] = goals_mod.Goal.of_flat(
                    msg.seq, msg.tick, msg.stops, msg.stop_count, msg.set_down, msg.cancel)
            elif topic == '/sim/events':
                stamp = msg.header.stamp
                got.events.append((stamp.sec + stamp.nanosec * 1e-9, msg.kind, msg.agent_id,
                                   msg.detail))
                if msg.kind == SimEvent.COMMAND_REJECTED:
                    got.rejected += msg.count
                elif msg.kind == SimEvent.MISSION_COMPLETE:
                    got.rtf = msg.real_time_factor
            else:
                k, kind = AGENT_TOPIC.match(topic).groups()
                k = int(k) - 1
                if msg.tick % every:
                    continue
                if kind == 'state':
                    got.agents.setdefault(msg.tick, np.full((n, 3), np.nan))[k] = \
                        (msg.position.x, msg.position.y, msg.position.z)
                else:
                    got.centres.setdefault(msg.tick, {})[k] = np.array(
                        (msg.centre.x, msg.centre.y, msg.centre.z))
    return got


def _trajectory(sc, got: _Read, ticks: list[int]) -> dict:
    """Build the trajectory of the ticks read, with who was lost at each."""
    n, tn = sc.physics.n, sc.physics.t_n
    lost_now = np.zeros(n, dtype=bool)
    ev_sorted = sorted(e for e in got.events if e[1] in (SimEvent.AGENT_LOST,
                                                         SimEvent.AGENT_RECOVERED))
    traj = {k: [] for k in trajectory.KEYS}
    anchors_b = sc.physics.anchors
    ei = 0
    for tick in ticks:
        t = tick * sc.control_period
        # an event stamped with tick j's time changes what the samples after tick j hold
        while ei < len(ev_sorted) and round(ev_sorted[ei][0] / sc.control_period) < tick:
            _, kind, agent, _ = ev_sorted[ei]
            lost_now[agent - 1] = kind == SimEvent.AGENT_LOST
            ei += 1
        m = got.payload[tick]
        o = m.pose.orientation
        R = quaternion_to_rotation(o.x, o.y, o.z, o.w)
        r_P = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        cables = np.array([[q.x, q.y, q.z] for q in m.cable_points]).reshape(n, tn, 3)
        r_a = got.agents[tick]
        nodes = np.concatenate([(r_P + anchors_b @ R.T)[:, None], cables, r_a[:, None]],
                               axis=1)
        p = trajectory.first_live(lost_now, got.centres.get(tick, {}), np.full(3, np.nan))
        traj['t'].append(t)
        traj['r_P'].append(r_P)
        traj['R'].append(R)
        traj['w'].append([m.twist.angular.x, m.twist.angular.y, m.twist.angular.z])
        traj['r_a'].append(r_a)
        traj['nodes'].append(nodes)
        traj['p'].append(p)
        traj['tensions'].append(list(m.cable_tensions))
        traj['lost'].append(lost_now.copy())
    return {k: np.asarray(v) for k, v in traj.items()}


def load_bag(path: str | pathlib.Path, every: int | None = None) -> tuple[dict, dict]:
    """Return the trajectory and info of a recorded run.

    Sampled at the scenario's output rate (or every ``every`` ticks); info has goal, azimuth,
    elevation, obstacles, title, rejected, rtf, scenario (with the goals the run was given,
    swarmlift.goals: in-process, it flies the recorded run) and events. A bag that holds no whole
    output period (a recorder killed soon after it started) is sampled at every tick it holds.
    """
    sc = bag_scenario(path)
    every = sc.every(sc.output_rate) if every is None else every
    got = _read_messages(path, sc, every)
    if got.goals:   # the run's goals, the scenario's among them, as the sim stamped them
        sc = dataclasses.replace(sc, goals=tuple(got.goals[s] for s in sorted(got.goals)))
    ticks = sorted(t for t in got.payload if t in got.agents)
    if not ticks and every > 1:
        return load_bag(path, every=1)
    if not ticks:
        raise ValueError(f'{path}: no payload and agent states of the same tick')
    traj = _trajectory(sc, got, ticks)
    info = trajectory.mission_info(sc) | {'rejected': got.rejected, 'rtf': got.rtf,
                                          'scenario': sc, 'events': got.events}
    return traj, info


def bag_summary(path: str | pathlib.Path) -> metrics.Summary:
    """Return the run summary of a bag."""
    return bag_report(path)[0]


def bag_report(path: str | pathlib.Path, delivery: list | None = None
               ) -> tuple[metrics.Summary, list[str]]:
    """Return the run summary of a bag, and what the bag says of its own completeness.

    The lines: the mission's end when the bag holds none (its sim was killed, or its recorder
    stopped first), and what the bag misses of the topics sent every period (its metadata's
    coverage, up to the mission's end when it holds it). A list given as ``delivery`` gets a
    delivery's report (swarmlift.metrics.Delivery), when the run is one.
    """
    traj, info = load_bag(path)
    sc = info['scenario']
    summary = metrics.summarize_run(sc, traj, commands_rejected=info['rejected'],
                                    real_time_factor=info['rtf'])
    if delivery is not None and (sc.mission.delivery or sc.goals):
        delivery.append(metrics.delivery(sc, traj))
    ends = [t for t, kind, _, _ in info['events'] if kind == SimEvent.MISSION_COMPLETE]
    lines = []
    if not ends:
        lines.append(f'the mission never ended in this bag: it holds the run up to t = '
                     f'{traj["t"][-1]:.2f} s of {info["scenario"].duration:g} s, and no '
                     'mission-complete event (was the sim killed, or the recorder stopped '
                     'first?)')
    held = coverage.read_coverage(custom_data(path))
    gaps = [] if held is None else coverage.missing([held], ends[-1] if ends else None)
    if gaps:
        lines.append(coverage.describe(gaps).replace('the bags', 'this bag'))
    return summary, lines


def main(argv: list[str] | None = None) -> int:
    """Print the run summary of a bag (``scripts/summary BAG``)."""
    import argparse
    ap = argparse.ArgumentParser(prog='summary', description='The run summary from a bag.',
                                 epilog='exit codes: 0 the bag holds the whole mission; 2 bad '
                                 'input; 6 the bag misses messages, or the mission never ended '
                                 'in it (said in "note:" lines)')
    ap.add_argument('bag', help='a run.mcap written by the recorder, or its run folder')
    args = ap.parse_args(argv)
    try:
        args.bag = bag_path(args.bag)
        with reading(args.bag):
            report: list = []
            s, notes = bag_report(args.bag, report)
            name = bag_scenario(args.bag).name
    except (OSError, ValueError) as exc:
        print(f'summary: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    print(f'--- run summary: {name} (from {args.bag}) ---')
    for line in s.lines() + [ln for d in report for ln in d.lines()]:
        print(line)
    for note in notes:
        print(f'note: {note}')
    return int(ExitCode.INCOMPLETE) if notes else 0


if __name__ == '__main__':
    sys.exit(main())
