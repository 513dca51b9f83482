"""Start and stop the OS processes of a run, each in a process group of its own.

Each is ended by its PGID, and runs under a guard (swarmlift_sandbox.guard) that bounds its
end whoever its parent is.

Nothing here ever signals a process it did not start. ``ChildProcesses.start`` refuses to start
a process unless this one is isolated (``swarmlift_sandbox.isolation``), so no ROS process of the
repo can reach the network.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import IO, Mapping, Sequence

from swarmlift_sandbox import guard
from swarmlift_sandbox.isolation import require_isolated
from swarmlift_sandbox.prctl import die_with_parent

# wall s a child has to end once it was told to (by its guard, also when the launcher is dead)
DEADLINE = 10.0


def _guard_dies_with_parent() -> None:
    """Have the guard get PARENT_DIED when its parent dies (run in the guard before exec).

    So a killed launcher or test never leaves its processes behind (the guard tells its child).
    """
    die_with_parent(guard.PARENT_DIED)


def _guarded_pid(guard_pid: int, timeout: float = 10.0) -> int:
    """Return the PID of the guard's child, once the guard has started it."""
    path = pathlib.Path(f'/proc/{guard_pid}/task/{guard_pid}/children')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            kids = path.read_text().split()
        except OSError:
            kids = []
        if kids:
            return int(kids[0])
        time.sleep(0.002)
    raise RuntimeError(f'the guard {guard_pid} started no child within {timeout} s')


def _fields(stat: str) -> list[str]:
    """Return the fields of a /proc/PID/stat line after the command (which may hold ')')."""
    return stat.rsplit(')', 1)[1].split()


def cpu_seconds(pid: int) -> float:
    """Return the CPU seconds (user + system, every thread) process ``pid`` used; 0 if ended."""
    try:
        fields = _fields(pathlib.Path(f'/proc/{pid}/stat').read_text())
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def running(pid: int) -> bool:
    """Return whether process ``pid`` runs (a zombie has ended, though its PID is taken)."""
    try:
        return _fields(pathlib.Path(f'/proc/{pid}/stat').read_text())[0] != 'Z'
    except OSError:
        return False


def descendants(pid: int | None = None) -> set[int]:
    """Return the PIDs of every live descendant of ``pid`` (default: this process).

    Zombies do not count. With PR_SET_CHILD_SUBREAPER set, orphans of its children do.
    """
    root = os.getpid() if pid is None else pid
    parent = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            stat = pathlib.Path('/proc', entry, 'stat').read_text()
        except OSError:
            continue
        fields = _fields(stat)   # state, then the parent's PID
        if fields[0] != 'Z':
            parent[int(entry)] = int(fields[1])
    found: set[int] = set()
    frontier = {root}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - found
        found |= frontier
    return found


def reap() -> None:
    """Collect every child of this process that has ended (orphans a subreaper inherits)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


@dataclass
class Child:
    """One child process of a run, started under its guard."""

    name: str
    popen: subprocess.Popen   # the guard
    argv: list[str]
    pid: int                  # the process itself, leader of its process group

    def alive(self) -> bool:
        """Return whether the child's guard still runs."""
        return self.popen.poll() is None


@dataclass
class ChildProcesses:
    """Hold the child processes of one run by name, each leading a process group.

    Each child leads a process group of its own, so a signal reaches what it started too. Use as a
    context manager; ``stop_all`` ends every child.
    """

    children: dict[str, Child] = field(default_factory=dict)

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str] | None = None,
              stdout: IO | int | None = None, stderr: IO | int | None = None,
              deadline: float = DEADLINE) -> Child:
        """Start ``argv`` as child ``name`` under a guard, in a process group of its own."""
        require_isolated(f'process {name!r}')
        if name in self.children and self.children[name].alive():
            pid = self.children[name].pid
            raise RuntimeError(f'process {name!r} is already running (pid {pid})')
        full_env = dict(os.environ)
        if env:
            full_env.update(env)
        # -S: the guard needs the standard library and this package (on PYTHONPATH) only, and
        # the venv's site hooks cost it most of its start (there are ten guards a mission)
        guarded = [sys.executable, '-S', '-m', 'swarmlift_sandbox.guard', repr(float(deadline)),
                   '--', *argv]
        popen = subprocess.Popen(guarded, env=full_env, stdout=stdout, stderr=stderr,
                                 stdin=subprocess.DEVNULL, start_new_session=True,
                                 preexec_fn=_guard_dies_with_parent)
        try:
            pid = _guarded_pid(popen.pid)
        except RuntimeError:
            popen.kill()
            popen.wait()
            raise
        child = Child(name, popen, list(argv), pid)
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
        """End the children ``names`` together: SIGINT, then SIGTERM, then SIGKILL.

        End the children ``names`` together: SIGINT once to each (a second one would break
        into its shutdown), ``timeout`` s for all, then SIGTERM and 2 s, then SIGKILL; last,
        SIGKILL each group, which may hold grandchildren that outlived their leader.
        """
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
            for pgid in (self.children[name].pid, self.children[name].popen.pid):
                try:
                    os.killpg(pgid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass

    def stop_all(self, timeout: float = 5.0) -> None:
        """End every child (stop_many on all)."""
        self.stop_many(list(self.children), timeout)

    def __enter__(self) -> 'ChildProcesses':
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()
