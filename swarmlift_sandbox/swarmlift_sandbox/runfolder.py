"""Keep the run folder of a mission: its paths, and the files others talk to the launcher by.

Other processes (scripts/kill_agent, start_agent, record, the chaos test) talk to a running
launcher through these files; this module is the one home of their paths.

    runs/<scenario>-<time>-<pid>/     (runs/: see runs_root; runs/latest points at the newest)
        scenario.yaml  sim.yaml  agent_<k>.yaml   parameter files
        <process>.log                             one log per process
        env.json       the mission's ROS environment, namespaces, launcher pid, swarm size
        pids.json      the processes running now ({} once the launcher has stopped them)
        status.json    sim time, agents live, and the live recorder's pid and where its bag
                       reaches (-1: nothing of the sim yet), as the launcher last heard
                       (twice a second, while sim time moves)
        links.jsonl    --hosts: each agent link's byte and packet counters, with the sim time
                       (twice a second)
        requests/      start requests (start_agent_<k>, start_recorder) and their replies
        events.jsonl   the sim's events (lost, recovered, complete) as they happen
        trajectory.npz summary.json                the sim's record, when the mission completed
        run.mcap (run.<i>.mcap for restarted recorders)   the bags

This module does not import rclpy.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import time

from swarmlift.files import folder_problem, json_text, write_atomic
from swarmlift_sandbox import isolation

RUNS_ENV = 'SWARMLIFT_RUNS'
# bytes a run folder's filesystem must have free to start: a short recorded mission (a few MB
# of bag) and the recorder's reserve (recording.BAG_RESERVE, 4 MiB); without a bag, its records
MIN_FREE_RECORDED = 16 << 20
MIN_FREE = 1 << 20
REPLY = '.reply'


def runs_root() -> pathlib.Path:
    """Return where run folders go: $SWARMLIFT_RUNS, else runs/ in the current directory.

    Where the user runs the command, as ``ros2 bag record`` writes its bag there.
    """
    return pathlib.Path(os.environ.get(RUNS_ENV) or 'runs')


def new_folder_problem(path: str | os.PathLike, need: int = 0) -> str | None:
    """Return what keeps ``path`` from being a new run's folder, or None.

    A folder that holds files already is refused, as ``ros2 bag record`` refuses an existing output
    folder: a new run would overwrite an earlier one's bag, logs and record; so is a filesystem
    with less than ``need`` bytes free. Makes nothing.
    """
    p = pathlib.Path(path)
    if p.exists() and not p.is_dir():
        return f'--run-dir {p}: a file, not a folder'
    if p.is_dir() and any(p.iterdir()):
        return f'--run-dir {p}: holds files already (an earlier run?); give a new or empty ' \
            'folder'
    problem = folder_problem(p, need)
    return f'--run-dir {p}: {problem}' if problem else None


def folder_label(name: str) -> str:
    """Return a scenario name as one safe component of a folder name."""
    label = re.sub(r'[^A-Za-z0-9._-]', '_', name).lstrip('.')[:64]
    return label or 'scenario'


def latest() -> pathlib.Path:
    """Return the link to the newest run folder."""
    return runs_root() / 'latest'


class RunFolder:
    """The run folder of one mission, and every file in it."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(path)

    @classmethod
    def new(cls, scenario_name: str) -> 'RunFolder':
        """Return a new run folder of a scenario under runs/, named by the time and this PID.

        The scenario's name is a label, never a path: what is not a letter, digit, '.', '_'
        or '-' becomes '_', and no leading dot is kept.
        """
        stamp = time.strftime('%Y%m%d-%H%M%S')
        return cls(runs_root() / f'{folder_label(scenario_name)}-{stamp}-{os.getpid()}')

    def create(self) -> None:
        """Make the folder and its requests folder."""
        self.requests.mkdir(parents=True, exist_ok=True)

    def mark_latest(self) -> None:
        """Point runs/latest here (only for folders under runs/)."""
        link = latest()
        if self.path.parent.resolve() != link.parent.resolve():
            return
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(self.path.name)

    def __truediv__(self, name: str) -> pathlib.Path:
        return self.path / name

    # --- the files -----------------------------------------------------------------------
    @property
    def scenario(self) -> pathlib.Path:
        """Return the path of the merged scenario the run flies."""
        return self.path / 'scenario.yaml'

    @property
    def sim_params(self) -> pathlib.Path:
        """Return the path of the sim's parameter file."""
        return self.path / 'sim.yaml'

    def agent_params(self, k: int) -> pathlib.Path:
        """Return the path of agent k's parameter file."""
        return self.path / f'agent_{k}.yaml'

    def log(self, name: str) -> pathlib.Path:
        """Return the path of a process's log."""
        return self.path / f'{name}.log'

    @property
    def requests(self) -> pathlib.Path:
        """Return the folder of start requests and their replies."""
        return self.path / 'requests'

    @property
    def events(self) -> pathlib.Path:
        """Return the path of the sim's events."""
        return self.path / 'events.jsonl'

    @property
    def summary(self) -> pathlib.Path:
        """Return the path of the sim's run summary."""
        return self.path / 'summary.json'

    @property
    def trajectory(self) -> pathlib.Path:
        """Return the path of the sim's trajectory."""
        return self.path / 'trajectory.npz'

    def bag(self, index: int = 0) -> pathlib.Path:
        """Return the bag of the index-th recorder of the run (0: the first, run.mcap)."""
        return self.path / ('run.mcap' if index == 0 else f'run.{index}.mcap')

    def bags(self) -> list[pathlib.Path]:
        """Return every bag of the run, the first recorder's first."""
        return sorted((p for p in self.path.glob('run*.mcap') if '.recovered' not in p.name),
                      key=lambda p: (len(p.name), p.name))

    # --- live state ------------------------------------------------------------------------
    def write_pids(self, pids: dict[str, int]) -> None:
        """Write the processes running now."""
        write_atomic(self.path / 'pids.json', json_text(pids, indent=1))

    def pids(self) -> dict[str, int] | None:
        """Return the processes running now; None when the file is missing or unreadable."""
        try:
            data = json.loads((self.path / 'pids.json').read_text() or '{}')
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def write_status(self, status: dict) -> None:
        """Write the launcher's status (sim time, agents live, the recorder's reach)."""
        write_atomic(self.path / 'status.json', json_text(status))

    @property
    def links(self) -> pathlib.Path:
        """Return the path of the agent links' counter samples."""
        return self.path / 'links.jsonl'

    def add_links(self, sample: dict) -> None:
        """Add one sample of the agent links' counters."""
        with open(self.links, 'a') as f:
            f.write(json_text(sample) + '\n')

    def read_links(self) -> list[dict]:
        """Return the agent links' counter samples so far."""
        try:
            lines = self.links.read_text().splitlines()
        except OSError:
            return []
        return [json.loads(ln) for ln in lines if ln.endswith('}')]

    def status(self) -> dict:
        """Return the launcher's last status ({} when there is none)."""
        try:
            return json.loads((self.path / 'status.json').read_text())
        except (OSError, ValueError):
            return {}

    def recorder_reach(self, pid: int) -> float:
        """Return the sim s the bag of recorder ``pid`` reaches, as the status last said.

        -1 while it has nothing of the sim, or the status names no recorder or another one.
        """
        rec = self.status().get('recorder') or {}
        return rec.get('reaches', -1.0) if rec.get('pid') == pid else -1.0

    def write_env(self, env: dict) -> None:
        """Write the mission's environment: its namespaces and ROS settings."""
        write_atomic(self.path / 'env.json', json_text(env, indent=1))

    def env(self) -> dict | None:
        """Return the mission's environment, or None."""
        try:
            data = json.loads((self.path / 'env.json').read_text())
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def running(self) -> dict | None:
        """Return the mission's environment while its launcher runs, else None.

        It is the env.json of the mission while its launcher has processes up (None also while
        the launcher still writes its run files). The launcher is recognized by its network
        namespace, so a reused PID is not taken for it.
        """
        env, pids = self.env(), self.pids()
        if not env or not pids:
            return None
        try:
            alive = isolation.namespaces(env['launcher_pid'])['net'] == env['namespaces']['net']
        except (OSError, KeyError, TypeError):
            return None
        return env if alive else None

    def join(self, argv: list[str]) -> None:
        """Replace this process with ``argv`` inside this folder's running mission.

        Its namespaces and ROS environment; IsolationError when it is not running.
        """
        env = self.running()
        if env is None:
            raise isolation.IsolationError(f'no running mission in {self.path}')
        isolation.exec_joined(env['launcher_pid'], env, argv)

    def read_events(self) -> list[dict]:
        """Return the sim's events so far (a line cut short by a kill is skipped)."""
        try:
            lines = self.events.read_text().splitlines()
        except OSError:
            return []
        out = []
        for line in lines:
            try:
                out.append(json.loads(line))
            except ValueError:
                continue
        return out

    # --- kills on purpose -------------------------------------------------------------------
    @property
    def kills(self) -> pathlib.Path:
        """Return the path of the kills made on purpose (scripts/kill_agent, the chaos driver)."""
        return self.path / 'kills.jsonl'

    def note_kill(self, name: str, pid: int, signum: int) -> None:
        """Note, before sending it, that ``signum`` to process ``name`` is meant.

        The launcher tells such a kill from one from outside (the OOM killer, another user).
        """
        with open(self.kills, 'a') as f:
            f.write(json_text({'name': name, 'pid': pid, 'signal': signum}) + '\n')

    def noted_kills(self) -> set[tuple[str, int]]:
        """Return (name, pid) of every process whose kill was noted as meant."""
        try:
            lines = self.kills.read_text().splitlines()
        except OSError:
            return set()
        out = set()
        for line in lines:
            try:
                rec = json.loads(line)
                out.add((str(rec['name']), int(rec['pid'])))
            except (ValueError, KeyError, TypeError):
                continue
        return out

    # --- requests to the launcher ----------------------------------------------------------
    def request_start(self, name: str) -> pathlib.Path:
        """Ask the running launcher to start process ``name``; return its reply's path.

        ``name`` is agent_<k> or recorder.
        """
        reply = self.requests / f'start_{name}{REPLY}'
        reply.unlink(missing_ok=True)
        (self.requests / f'start_{name}').touch()
        return reply

    def pending_requests(self) -> list[tuple[str, pathlib.Path]]:
        """(process name, request file) of every start request not yet answered."""
        return [(p.name[len('start_'):], p) for p in sorted(self.requests.glob('start_*'))
                if not p.name.endswith(REPLY) and not p.name.startswith('.')]

    def answer(self, request: pathlib.Path, ok: bool, message: str,
               pid: int | None = None) -> None:
        """Answer a start request with its outcome."""
        write_atomic(request.with_name(request.name + REPLY),
                     json_text({'ok': ok, 'message': message, 'pid': pid}))
        request.unlink(missing_ok=True)
