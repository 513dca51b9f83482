"""Start and stop the OS processes of a run: each in its own process group, ended by its PGID.

Nothing here ever signals a process it did not start. ``ChildProcesses.start`` refuses to start
a process unless this one is isolated (``swarmlift_ros.isolation``), so no ROS process of the
repo can reach the network.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import IO, Mapping, Sequence

from swarmlift_ros.isolation import require_isolated

PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None, use_errno=True)


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the parent dies, so that a killed launcher
    or test never leaves its processes behind."""
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


@dataclass
class Child:
    name: str
    popen: subprocess.Popen
    argv: list[str]

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None


@dataclass
class ChildProcesses:
    """The child processes of one run, by name, each the leader of a process group of its own
    (so a signal reaches what it started too). Use as a context manager; ``stop_all`` ends
    every child."""

    children: dict[str, Child] = field(default_factory=dict)

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str] | None = None,
              stdout: IO | int | None = None, stderr: IO | int | None = None) -> Child:
        require_isolated(f'process {name!r}')
        if name in self.children and self.children[name].alive():
            pid = self.children[name].pid
            raise RuntimeError(f'process {name!r} is already running (pid {pid})')
        full_env = dict(os.environ)
        if env:
            full_env.update(env)
        popen = subprocess.Popen(list(argv), env=full_env, stdout=stdout, stderr=stderr,
                                 stdin=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=_die_with_parent)
        child = Child(name, popen, list(argv))
        self.children[name] = child
        return child

    def signal(self, name: str, sig: int) -> None:
        """Send ``sig`` to the process group of child ``name`` (if it still runs)."""
        child = self.children[name]
        if child.alive():
            try:
                os.killpg(child.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, name: str, timeout: float = 5.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL the child's group; return its exit code."""
        self.stop_many([name], timeout)
        return self.children[name].popen.poll()

    def stop_many(self, names: Sequence[str], timeout: float = 5.0) -> None:
        """End the children ``names`` together: SIGINT once to each (a second one would break
        into its shutdown), ``timeout`` s for all, then SIGTERM and 2 s, then SIGKILL; last,
        SIGKILL each group, which may hold grandchildren that outlived their leader."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            running = [n for n in names if self.children[n].alive()]
            if not running:
                break
            for name in running:
                self.signal(name, sig)
            deadline = time.monotonic() + wait
            for name in running:
                try:
                    self.children[name].popen.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for name in names:
            try:
                os.killpg(self.children[name].pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def stop_all(self, timeout: float = 5.0) -> None:
        self.stop_many(list(self.children), timeout)

    def __enter__(self) -> 'ChildProcesses':
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()
