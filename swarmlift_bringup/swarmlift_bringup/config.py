"""What one mission is asked to be: the launcher's typed configuration.

``MissionConfig`` holds every choice of a run that is not the scenario's: its length, pace,
faults, network, recording and output. ``scripts/run_mission`` builds it from its command line
(``from_args``); a Python caller builds it directly, with the defaults the command has. It is
frozen: the supervisor reads it, nothing changes it during a run. This module does not import
rclpy.
"""

from __future__ import annotations

import argparse
import dataclasses
import os

# (agent, sim s) pairs of the schedule flags
Timed = tuple[tuple[int, float], ...]


@dataclasses.dataclass(frozen=True)
class MissionConfig:
    """Every choice of a mission that is not its scenario's (run_mission's flags)."""

    duration: float | None = None        # sim s; None: the scenario's
    realtime: bool = False
    max_speed: float | None = None       # lock-step: at most this many sim s per wall s
    tick_path: str = 'fast'
    scheduling: str = 'normal'
    kill_agent: Timed = ()               # (agent, sim s): SIGKILL its process then
    restart_agent: Timed = ()
    cut_link: Timed = ()                 # --hosts: (agent, sim s) its link goes down
    restore_link: Timed = ()
    hosts: bool = False
    discovery: str = 'subnet'
    auth: bool = True
    auth_key: str | None = None
    record: bool = True
    compress: bool = True
    recorder_wait: float = 20.0          # wall s the sim waits for a stalled, live recorder
    run_dir: str | None = None           # None: runs/<scenario>-<time>-<pid>
    clock_rate: float = 10.0             # Hz
    payload_rate: float = 100.0          # Hz
    marker_rate: float = 30.0            # Hz; 0: no 3D scene
    foxglove: int | None = None          # the live view's port
    progress_every: float = 5.0          # wall s between two progress lines
    quiet: bool = False
    wait_for_goals: bool = False         # the ground station from the start; no goal of its own
    # the run's ROS domain, read once from this process's environment (the isolation sets it)
    domain_id: int = dataclasses.field(
        default_factory=lambda: int(os.environ.get('ROS_DOMAIN_ID', '0')))

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> 'MissionConfig':
        """Return the configuration of run_mission's parsed arguments."""
        names = {f.name for f in dataclasses.fields(cls)} - {'domain_id'}
        values = {name: getattr(args, name) for name in names if hasattr(args, name)}
        for name in ('kill_agent', 'restart_agent', 'cut_link', 'restore_link'):
            values[name] = tuple((int(k), float(t)) for k, t in values.get(name, ()))
        return cls(**values)
