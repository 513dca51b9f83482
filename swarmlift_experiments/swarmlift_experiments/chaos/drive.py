"""Drive one chaos run: start the mission, inject its faults at their sim times, and end it."""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

from swarmlift_bringup.supervisor import RECORDER_CATCHUP
from swarmlift_experiments.chaos.plan import ENDING_AT, LAST_FAULT, LONG_STOP, Fault, plan
from swarmlift_experiments.chaos.record import (
    LOST,
    RECOVERED,
    match,
)
from swarmlift_ros.process import STACKS
from swarmlift_sandbox.runfolder import RunFolder

MIN_FLYING = 4 / 7   # of the swarm: a fault on an agent only while more fly (the payload carried)


class Run:
    """One mission under faults: what was done, and what the invariants found."""

    def __init__(self, seed: int, n: int, args: argparse.Namespace,
                 out: pathlib.Path) -> None:
        self.seed = seed
        self.n = n
        self.args = args
        self.folder = RunFolder(out / f'run-{seed}')
        self.faults, self.ending = plan(seed, n, args.duration)
        self.expected: dict[int, list[int]] = {k: [] for k in range(1, n + 1)}
        self.done: list[dict] = []   # {'t': sim s, 'kind': ..., 'target': ...}
        self.violations: list[str] = []
        self.stalls = 0
        self.cut_short = False  # the mission ended while a fault's outcome was awaited
        self.ended_by_us = False
        self.recorder_killed = False
        self.launcher: subprocess.Popen | None = None

    # --- driving -------------------------------------------------------------------------------
    def sim_time(self) -> float:
        """Return the mission's sim time, as the launcher's status says."""
        return float(self.folder.status().get('sim_time', 0.0))

    def flying(self) -> list[int]:
        """Agents the sim counts live, whose every expected event the sim has recorded."""
        out = []
        for k, got in self.record().items():
            consistent, _, complete = match(got, self.expected[k])
            if consistent and complete and (not got or got[-1] == RECOVERED):
                out.append(k)
        return out

    def record(self) -> dict[int, list[int]]:
        """Each agent's lost and recovered events, as the sim recorded them so far."""
        got: dict[int, list[int]] = {k: [] for k in range(1, self.n + 1)}
        for e in self.folder.read_events():
            if e['kind'] in (LOST, RECOVERED):
                got[e['agent']].append(e['kind'])
        return got

    def did(self, kind: str, target: str = '', detail: str = '') -> None:
        """Record a fault done, at the sim time it was done."""
        self.done.append({'t': round(self.sim_time(), 2), 'kind': kind, 'target': target,
                          'detail': detail})

    def wait(self, pred, timeout: float) -> bool:
        """Wait until ``pred()`` or ``timeout`` s; return whether it held."""
        deadline = time.monotonic() + timeout
        while not pred():
            if self.launcher.poll() is not None:
                self.cut_short = True
                return pred()
            if time.monotonic() >= deadline:
                return pred()
            time.sleep(0.05)
        return True

    def pid(self, name: str) -> int | None:
        """Return the PID of process ``name`` of the mission, or None."""
        return (self.folder.pids() or {}).get(name)

    def signal(self, name: str, sig: int) -> bool:
        """Signal process ``name`` by its PID; return whether it was sent."""
        pid = self.pid(name)
        if pid is None:
            return False
        if sig == signal.SIGKILL:   # as scripts/kill_agent does: meant, not from outside
            self.folder.note_kill(name, pid, sig)
        try:
            os.killpg(pid, sig)
        except ProcessLookupError:
            return False
        return True

    def start(self, name: str) -> int | None:
        """Return the pid of the process the launcher started on request, None if it did not."""
        reply = self.folder.request_start(name)
        if not self.wait(reply.exists, 10.0):
            self.violations.append(f'no reply to the start request of {name}')
            return None
        answer = json.loads(reply.read_text())
        return answer['pid'] if answer['ok'] else None

    def inject(self, f: Fault) -> None:
        """Inject one fault."""
        if f.kind == 'stop_recorder':   # the sim waits for it: its bag must miss nothing
            if self.signal('recorder', signal.SIGSTOP):
                time.sleep(f.stop_for)
                self.signal('recorder', signal.SIGCONT)
                self.did('stop recorder', 'recorder', f'{f.stop_for:.2f} s')
            return
        if f.kind == 'kill_recorder':
            if self.signal('recorder', signal.SIGKILL):
                self.recorder_killed = True
                self.did('kill recorder', 'recorder')
                time.sleep(f.restart_after)
                pid = self.start('recorder')
                if pid is not None:
                    self.did('restart recorder', 'recorder')
                    self.let_the_recorder_reach_the_sim(pid)
            return
        flying = self.flying()
        if len(flying) <= math.ceil(MIN_FLYING * self.n):
            return
        k = min(flying, key=lambda a: (a - f.agent) % self.n)
        name = f'agent_{k}'
        if f.kind == 'kill_agent':
            if not self.signal(name, signal.SIGKILL):
                return
            self.expected[k].append(LOST)
            self.did('kill agent', name)
            if f.restart_after:
                # restart once the sim has seen the loss (else nothing tells the two apart)
                lost = len(self.expected[k])
                self.wait(lambda: self._recorded(k) >= lost, 10.0)
                time.sleep(f.restart_after)
                if self.start(name) is not None:
                    self.expected[k].append(RECOVERED)
                    self.did('restart agent', name)
                    self.wait(lambda: self._recorded(k) >= lost + 1, 30.0)
        else:
            if not self.signal(name, signal.SIGSTOP):
                return
            time.sleep(f.stop_for)
            self.signal(name, signal.SIGCONT)
            long = f.stop_for >= LONG_STOP[0]
            self.did(f'stop agent {"long" if long else "short"}', name, f'{f.stop_for:.2f} s')
            if long:
                self.expected[k] += [LOST, RECOVERED]
                self.wait(lambda: self._recorded(k) >= len(self.expected[k]), 30.0)

    def let_the_recorder_reach_the_sim(self, pid: int) -> None:
        """Give a restarted recorder RECORDER_CATCHUP to reach the sim before going on.

        Right after its start, so before the next fault or the ending: the restarted
        recorder ``pid`` gets the launcher's RECORDER_CATCHUP to reach the sim (a bag with
        nothing of the sim has no tick to summarize, and a SIGKILL of the launcher cannot wait
        for it as a Ctrl-C does); one that does not is a finding.
        """
        def reached() -> bool:   # the launcher's word on this recorder: its bag has the sim
            return self.folder.recorder_reach(pid) >= 0
        if not self.wait(reached, RECORDER_CATCHUP) and not self.cut_short:
            self.violations.append(f'the restarted recorder had nothing of the sim after '
                                   f'{RECORDER_CATCHUP:g} s')

    def _recorded(self, k: int) -> int:
        """How many of agent k's expected events the sim has recorded so far."""
        got, want = self.record()[k], self.expected[k]
        for n in range(len(want), -1, -1):
            if match(got, want[:n])[2]:
                return n
        return 0

    def drive(self) -> int | None:
        """Drive the run: start the mission, inject its faults, end it; return the exit code."""
        shutil.rmtree(self.folder.path, ignore_errors=True)   # this seed's, of an earlier run
        cmd = [sys.executable, '-m', 'swarmlift_sandbox.isolation', '--', sys.executable, '-m',
               'swarmlift_bringup.launcher', self.args.scenario, '--duration',
               str(self.args.duration),
               '--run-dir', str(self.folder.path), '--quiet'] + \
            (['--max-speed', str(self.args.max_speed)] if self.args.max_speed else [])
        log = open(self.folder.path.parent / f'run-{self.seed}.out', 'wb')
        # its own session: a Ctrl-C of ours reaches the launcher alone, as a user's would
        self.launcher = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True)
        wall_budget = 120.0 + 3.0 * self.args.duration
        try:
            for f in self.faults:
                if not self.wait(lambda f=f: self.sim_time() >= f.at, wall_budget):
                    break
                if self.sim_time() > LAST_FAULT * self.args.duration:
                    break  # too late to see its outcome before the mission ends
                self.inject(f)
            if self.ending != 'complete':
                self.wait(lambda: self.sim_time() >= ENDING_AT * self.args.duration,
                          wall_budget)
                if self.launcher.poll() is None:
                    sig = signal.SIGINT if self.ending == 'sigint' else signal.SIGKILL
                    os.kill(self.launcher.pid, sig)
                    self.ended_by_us = True
                    self.did(f'{signal.Signals(sig).name} launcher', 'launcher')
            try:
                return self.launcher.wait(wall_budget)
            except subprocess.TimeoutExpired:
                self.violations.append(f'hang: the launcher still ran after {wall_budget:g} s '
                                       f'(the stacks of its nodes are in their logs)')
                for name, pid in self.folder.pids().items():   # evidence first
                    if name != 'recorder':
                        try:
                            os.kill(pid, STACKS)
                        except ProcessLookupError:
                            pass
                time.sleep(1.0)
                os.killpg(self.launcher.pid, signal.SIGKILL)
                return self.launcher.wait()
        finally:
            log.close()
