"""Read the sim node's parameters once, checked together, into one object.

Pure (no rclpy): sim_ros declares the parameters and builds this from their values.
"""

from __future__ import annotations

import enum
import math
import pathlib
from dataclasses import dataclass

from swarmlift_ros import process


class Mode(enum.Enum):
    """How the sim paces its ticks."""

    LOCKSTEP = 'lockstep'   # deterministic: tick j+1 only once every live agent answered j
    REALTIME = 'realtime'   # paced by the wall clock, each agent's latest command held


# the per-tick topics: 'fast', our CDR codec (swarmlift_ros.wire) and a wait set without an
# executor (swarmlift_ros.waitset); 'typed', rclpy's serialization and executor (the fallback)
TICK_PATHS = ('fast', 'typed')
# the process's scheduling policy (swarmlift_ros.process.set_scheduling; 'normal' by default)
SCHEDULING = tuple(process.SCHEDULING)


class SettingsError(ValueError):
    """A parameter of the sim node has a value it cannot run with."""


@dataclass(frozen=True)
class SimSettings:
    """The sim node's settings, read from its parameters."""

    scenario: str
    mode: Mode
    duration: float          # sim s; 0: the scenario's
    loss_timeout: float      # wall s
    startup_timeout: float   # wall s
    marker_rate: float       # Hz; 0: off
    clock_rate: float        # Hz
    payload_rate: float      # Hz
    diagnostics_rate: float  # Hz
    wait_for_recorder: bool
    max_force: float         # N
    recorder_lead: float     # sim s; 0: never wait
    recorder_timeout: float  # wall s
    recorder_stall: float    # wall s
    run_dir: pathlib.Path | None
    auth_key_file: str       # '' : unsealed traffic (swarmlift_sandbox.auth)
    tick_path: str = 'fast'  # swarmlift_ros.wire codec and waitset, or 'typed' (rclpy's)
    max_speed: float = 0.0   # lock-step: at most this many sim s per wall s; 0: no cap
    trail: float = 20.0      # sim s of the scene's trails
    scheduling: str = 'normal'  # the process's policy (swarmlift_ros.process.SCHEDULING)
    wait_for_launcher: bool = False
    recorder_wait: float = 20.0   # wall s a silent recorder whose process lives is waited for

    @classmethod
    def from_values(cls, v: dict) -> 'SimSettings':
        """Return the settings of parameter values; raise SettingsError naming each bad one."""
        try:
            mode = Mode(v['mode'])
        except ValueError:
            raise SettingsError(f"mode must be 'lockstep' or 'realtime', got "
                                f"{v['mode']!r}") from None
        if v.get('tick_path', 'fast') not in TICK_PATHS:
            raise SettingsError(f"tick_path must be one of {', '.join(TICK_PATHS)}, got "
                                f"{v['tick_path']!r}")
        if v.get('scheduling', 'normal') not in SCHEDULING:
            raise SettingsError(f"scheduling must be one of {', '.join(SCHEDULING)}, got "
                                f"{v['scheduling']!r}")
        speed = v.get('max_speed', 0.0)
        if not math.isfinite(speed) or speed < 0:
            raise SettingsError(f'max_speed must be >= 0 (sim s per wall s; 0: as fast as the '
                                f'agents answer), got {speed!r}')
        if speed > 0 and mode is Mode.REALTIME:
            raise SettingsError('max_speed paces a lock-step run; a realtime run keeps pace '
                                'with the wall clock already')
        dur = v['duration']
        if not math.isfinite(dur) or dur < 0:
            raise SettingsError(f"duration must be >= 0 s (0: the scenario's), got {dur!r}")
        return cls(scenario=v['scenario'], mode=mode, duration=float(dur),
                   loss_timeout=v['loss_timeout'], startup_timeout=v['startup_timeout'],
                   marker_rate=v['marker_rate'], clock_rate=v['clock_rate'],
                   payload_rate=v['payload_rate'], diagnostics_rate=v['diagnostics_rate'],
                   wait_for_recorder=bool(v['wait_for_recorder']), max_force=v['max_force'],
                   recorder_lead=v['recorder_lead'], recorder_timeout=v['recorder_timeout'],
                   recorder_stall=v['recorder_stall'],
                   run_dir=pathlib.Path(v['run_dir']) if v['run_dir'] else None,
                   auth_key_file=v['auth_key_file'], tick_path=v.get('tick_path', 'fast'),
                   max_speed=float(speed), trail=float(v.get('trail', 20.0)),
                   scheduling=v.get('scheduling', 'normal'),
                   wait_for_launcher=bool(v.get('wait_for_launcher', False)),
                   recorder_wait=float(v.get('recorder_wait', 20.0)))

    @property
    def lockstep(self) -> bool:
        """Return whether the sim runs in lock step."""
        return self.mode is Mode.LOCKSTEP
