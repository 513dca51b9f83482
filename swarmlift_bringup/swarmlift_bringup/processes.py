"""Name a mission's processes, build their command lines, bound their stops, read their exits.

The processes of a mission: their names, their command lines from the run folder, how long
each has to stop, and what an exit code says.
"""

from __future__ import annotations

import signal
import sys

from swarmlift.scenario import Scenario
from swarmlift_sandbox.runfolder import RunFolder

RECORDER = 'recorder'
VIEWER = 'viewer'   # the relay to --foxglove's server (swarmlift_viewer.viewer)
DISCOVERY_SERVER = 'discovery_server'
GROUND_STATION = 'ground_station'   # the Transport action's server (ground_station.py)
# wall s the recorder has from SIGINT to its end before SIGTERM (its drain takes up to 10 s)
RECORDER_STOP = 14.0
# wall s the recorder has to end once told to before its guard SIGKILLs it (past RECORDER_STOP)
RECORDER_DEADLINE = 20.0


def agent_argv(run: RunFolder, k: int, cmd_subscribers: int | None = None) -> list[str]:
    """Return the command line of agent k's node."""
    extra = [] if cmd_subscribers is None else ['-p', f'cmd_subscribers:={cmd_subscribers}']
    return [sys.executable, '-m', 'agent_node.agent_ros', '--ros-args', '-r',
            f'__ns:=/agent_{k}', '--params-file', str(run.agent_params(k)), *extra]


def sim_argv(run: RunFolder) -> list[str]:
    """Return the command line of the sim node."""
    return [sys.executable, '-m', 'sim_node.sim_ros', '--ros-args', '--params-file',
            str(run.sim_params)]


def ground_station_argv(run: RunFolder, auth_key_file: str = '') -> list[str]:
    """Return the command line of the ground station's node."""
    return [sys.executable, '-m', 'swarmlift_bringup.ground_station', '--ros-args', '-p',
            f'scenario:={run.scenario}', '-p', f'auth_key_file:={auth_key_file}',
            '-p', 'use_sim_time:=true']


def recorder_argv(run: RunFolder, sc: Scenario, compress: bool, index: int,
                  viewer_socket: str = '', scheduling: str = 'normal') -> list[str]:
    """Return the command line of the index-th recorder of the run."""
    return [sys.executable, '-m', 'swarmlift_bags.recorder', '--out', str(run.bag(index)),
            '--swarm-size', str(sc.physics.n), '--scenario', str(run.scenario)] + \
        ([] if compress else ['--no-compress']) + \
        (['--viewer-socket', viewer_socket] if viewer_socket else []) + \
        ['--folder-metadata', 'yes' if index == 0 else 'no', '--scheduling', scheduling]


def describe_exit(code: int | None) -> str:
    """Return how a process ended, in words."""
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'
