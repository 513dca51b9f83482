"""Write what a mission leaves in its run folder, and stop cleanly when the disk refuses it."""

from __future__ import annotations

import contextlib
import copy
import os
import pathlib
import shutil

import yaml

from sim_node.settings import Mode
from swarmlift import files
from swarmlift.exitcodes import ExitCode
from swarmlift_bringup.node_params import agent_params, sim_params
from swarmlift_bringup.processes import RECORDER
from swarmlift_sandbox import auth, isolation

# bytes below which the launcher stops the mission as on Ctrl-C: the ends (a bag's last chunk
# and summary from the recorder's own reserve, pids.json and status.json in place) need no more
LOW_SPACE = 1 << 20


class RunFilesMixin:
    """The supervisor's files: parameters, key, pids and status, each write checked."""

    # --- files and processes -----------------------------------------------------------------
    def _unmake_folder(self) -> None:
        """Remove what the launcher wrote of a run that never started.

        Its folder was new or empty: new_folder_problem.
        """
        with contextlib.suppress(OSError):
            if self.made_folder:
                shutil.rmtree(self.run_dir)
            else:
                for child in self.run_dir.iterdir():
                    shutil.rmtree(child) if child.is_dir() else child.unlink()

    def _write_files(self) -> None:
        sc, run = self.sc, self.run_folder
        run.create()
        mode = (Mode.REALTIME if self.cfg.realtime else Mode.LOCKSTEP).value
        # the scenario as merged and validated: what the sim runs and the bag keeps, with the
        # run's duration, so that a bag read alone knows when its mission was to end
        raw = copy.deepcopy(sc.raw)
        raw.setdefault('mission', {})['duration'] = float(self.duration)
        run.scenario.write_text(yaml.safe_dump(raw, sort_keys=False))
        key = self.key_file = self._key_file()
        run.sim_params.write_text(yaml.safe_dump(sim_params(
            sc, run.scenario, run.path, mode, self.duration, self.cfg.clock_rate,
            self.cfg.payload_rate, self.cfg.record, auth_key_file=key,
            tick_path=self.cfg.tick_path, max_speed=self.cfg.max_speed or 0.0,
            marker_rate=self.cfg.marker_rate, scheduling=self.cfg.scheduling,
            recorder_wait=self.cfg.recorder_wait,
            # what the launcher does at a sim time needs it to hear the clock from tick 0
            wait_for_launcher=bool(self.schedule or self.link_events))))
        readers = 2 if self.cfg.record else 1  # the sim (and the recorder) read every cmd
        for k in range(1, self.n + 1):
            run.agent_params(k).write_text(yaml.safe_dump(agent_params(
                sc, k, readers, key, self.cfg.tick_path, self.cfg.scheduling)))
        env = {**os.environ, **self.host_env}   # the sim host's: what a joiner runs with
        run.write_env({k: env[k] for k in isolation.ROS_KEYS if k in env} |
                      {'launcher_pid': os.getpid(), 'swarm_size': self.n,
                       'hosts': self.hosts is not None,
                       'namespaces': isolation.namespaces()})
        run.mark_latest()

    def _key_file(self) -> str:
        """Return the run's key file: the operator's, else a new one in the run folder.

        The operator's is --auth-key; a new secret is written with mode 600; '' with --no-auth.
        """
        if not self.cfg.auth:
            return ''
        if self.cfg.auth_key:
            return str(pathlib.Path(self.cfg.auth_key).resolve())
        return str(auth.write_secret(self.run_folder.path / 'auth.key'))

    def _write_pids(self) -> None:
        self._guarded(self.run_folder / 'pids.json', self.run_folder.write_pids,
                      {name: c.pid for name, c in self.procs.children.items() if c.alive()})

    def _guarded(self, path, write, *args) -> bool:
        """Run ``write(*args)`` of ``path``; a disk that refuses it stops the mission.

        The refusal becomes ``self.fault``, which stops the mission, instead of a traceback.
        Returns whether it was written.
        """
        try:
            write(*args)
            return True
        except OSError as exc:
            if not files.disk_fault(exc):
                raise
            if self.fault is None:
                self.fault = files.fault_message(path, exc)
            return False

    def _space_fault(self) -> str | None:
        """Why the run folder's filesystem is too full to go on (None: it is not)."""
        free = files.free_bytes(self.run_dir)
        if 0 <= free < LOW_SPACE:
            return f'out of space: {files.megabytes(free)} free on the filesystem of ' \
                f'{self.run_dir} (at least {files.megabytes(LOW_SPACE)} must stay free)'
        return None

    def _child_fault(self) -> str | None:
        """Why a child stopped because the disk refused its file (None: none did)."""
        for name, what in (('sim', 'its events, trajectory or summary'),
                           (RECORDER, 'its bag')):
            child = self.procs.children.get(name)
            if child is not None and not child.alive() and \
                    child.popen.returncode == ExitCode.WRITE_FAILED:
                return f'the {name} could not write {what} in {self.run_dir} ' \
                    f'({files.megabytes(files.free_bytes(self.run_dir))} free; see ' \
                    f'{self.run_folder.log(name)})'
        return None
