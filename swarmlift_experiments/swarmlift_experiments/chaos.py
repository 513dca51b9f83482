"""scripts/chaos: missions under random faults, and the invariants checked after each one.

    scripts/chaos [--runs N] [--seed S | --seeds S ...] [--duration D] [--max-speed X]
                  [--load] [--out DIR]

Run i (seed S + i) starts ``scripts/run_mission`` in a network and mount namespace of its own
and, at random sim times drawn from its seed, SIGKILLs agents (and starts some again through
the launcher), SIGSTOPs agents for a moment shorter or much longer than the loss timeout
(then SIGCONT), SIGKILLs the recorder and starts it again; at the end it lets the mission
complete, or sends the launcher Ctrl-C, or SIGKILLs it. A restarted recorder gets the
launcher's ``RECORDER_CATCHUP`` to reach the sim before the next fault or the ending (as a
Ctrl-C gives it): a bag that never received the sim has no tick to summarize, and one that
has not reached it by then is a violation. With ``--load`` two busy loops run in
this process's session during every mission. Faults are aimed only at agents that fly (never
at one starting up), and never leave fewer than four flying.

After each run it checks:
- bounded: the launcher ends within its time, with the exit code its ending calls for;
- nothing left: no process of the run (this process is their subreaper, so orphans stay
  visible), and no process in the run's network or mount namespace; with the mount namespace
  goes its ``/dev/shm``, and this process's own ``/dev/shm`` gained nothing;
- bags: every bag is finished, or recoverable (``swarmlift_bags.bag.recover``) and then
  summarizable (``swarmlift_bags.summary``), and so is every finished one;
- the record: for every agent, the sim's lost and recovered events (``events.jsonl``) hold
  the ones the faults done call for, in order. Anything else must be a stall: a lost event
  followed at once by a recovered one, an agent silent for more than the loss timeout with no
  fault of ours (a busy machine does that, and the sim is right to say so); stalls are counted
  and reported apart, anything else is a violation.

Prints one line per run and the totals, writes ``chaos.json`` in ``--out``; exit 1 if any
invariant was violated. The processes it signals are the ones of its own runs, by PID.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from payload_msgs.msg import SimEvent
from swarmlift_bringup.launcher import RECORDER_CATCHUP
from swarmlift_ros.process import STACKS
from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import descendants, reap
from swarmlift_sandbox.prctl import become_subreaper
from swarmlift_sandbox.runfolder import RunFolder

LOST, RECOVERED = SimEvent.AGENT_LOST, SimEvent.AGENT_RECOVERED
SHORT_STOP = (0.05, 0.15)       # wall s: well under the loss timeout (0.5 s)
LONG_STOP = (1.5, 2.5)          # wall s: well over it
MIN_FLYING = 4
LAST_FAULT = 0.7                # of the mission: no fault later, its outcome must show
ENDING_AT = 0.8                 # of the mission: a Ctrl-C or SIGKILL ending is sent then (at
                                # 0.9 a lock-step run three times faster than real time often
                                # completed before the signal landed)
ENDINGS = ('complete', 'sigint', 'sigkill')
LEFTOVER_WAIT = 25.0            # wall s for orphans to end (the guards, recorder: 20 s)


@dataclasses.dataclass
class Fault:
    at: float                   # sim s
    kind: str                   # kill_agent, stop_agent, kill_recorder
    agent: int = 0
    restart_after: float = 0.0  # wall s; 0: not restarted
    stop_for: float = 0.0       # wall s


def plan(seed: int, n: int, duration: float) -> tuple[list[Fault], str]:
    """The faults of one run (sim times in the first 60 % of the mission) and its ending."""
    rng = random.Random(seed)
    faults = []
    for _ in range(rng.randint(3, 6)):
        at = rng.uniform(0.1, 0.6) * duration
        kind = rng.choices(['kill_agent', 'stop_agent', 'kill_recorder'], [3, 3, 1])[0]
        f = Fault(at, kind)
        if kind == 'kill_agent':
            f.restart_after = rng.choice([0.0, rng.uniform(1.0, 3.0)])
        elif kind == 'stop_agent':
            f.stop_for = rng.uniform(*rng.choice([SHORT_STOP, LONG_STOP]))
        else:
            f.restart_after = rng.uniform(0.5, 1.5)
        f.agent = rng.randint(1, n)  # a wish: the nearest flying agent is taken
        faults.append(f)
    return sorted(faults, key=lambda f: f.at), rng.choice(ENDINGS)


def match(got: list[int], expected: list[int]) -> tuple[bool, int, bool]:
    """(consistent, stalls, complete): whether ``got`` is ``expected`` with stalls (an extra
    LOST at once followed by RECOVERED) between its events, how many stalls (the fewest that
    explain it), and whether every expected event is there (consistent but not complete: the
    rest may still come, or a stall is under way)."""
    best: tuple[bool, int, bool] = (False, 0, False)

    def walk(i: int, j: int, stalls: int) -> None:
        nonlocal best
        if i == len(got):
            found = (True, stalls, j == len(expected))
            if (found[2], -found[1]) > (best[2], -best[1]) or not best[0]:
                best = found
            return
        if j < len(expected) and got[i] == expected[j]:
            walk(i + 1, j + 1, stalls)
        if got[i:i + 2] == [LOST, RECOVERED]:
            walk(i + 2, j, stalls + 1)
        elif got[i:] == [LOST]:  # a stall under way at the end
            found = (True, stalls, False)
            if not best[0]:
                best = found

    walk(0, 0, 0)
    return best


def in_namespaces(spaces: dict[str, str]) -> set[int]:
    """PIDs of processes in any of the given namespaces ({'net': 'net:[..]', ...})."""
    out = set()
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        for kind, ident in spaces.items():
            try:
                if os.readlink(f'/proc/{entry}/ns/{kind}') == ident:
                    out.add(int(entry))
            except OSError:
                pass
    return out


class Run:
    """One mission under faults: what was done, and what the invariants found."""

    def __init__(self, seed: int, args: argparse.Namespace, out: pathlib.Path) -> None:
        self.seed = seed
        self.args = args
        self.folder = RunFolder(out / f'run-{seed}')
        self.faults, self.ending = plan(seed, 7, args.duration)
        self.expected: dict[int, list[int]] = {k: [] for k in range(1, 8)}
        self.done: list[dict] = []   # {'t': sim s, 'kind': ..., 'target': ...}
        self.violations: list[str] = []
        self.stalls = 0
        self.cut_short = False  # the mission ended while a fault's outcome was awaited
        self.ended_by_us = False
        self.recorder_killed = False
        self.launcher: subprocess.Popen | None = None
        self.hogs: list[subprocess.Popen] = []

    # --- driving -------------------------------------------------------------------------------
    def sim_time(self) -> float:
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
        got: dict[int, list[int]] = {k: [] for k in range(1, 8)}
        for e in self.folder.read_events():
            if e['kind'] in (LOST, RECOVERED):
                got[e['agent']].append(e['kind'])
        return got

    def did(self, kind: str, target: str = '', detail: str = '') -> None:
        self.done.append({'t': round(self.sim_time(), 2), 'kind': kind, 'target': target,
                          'detail': detail})

    def wait(self, pred, timeout: float) -> bool:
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
        return (self.folder.pids() or {}).get(name)

    def signal(self, name: str, sig: int) -> bool:
        pid = self.pid(name)
        if pid is None:
            return False
        try:
            os.killpg(pid, sig)
        except ProcessLookupError:
            return False
        return True

    def start(self, name: str) -> int | None:
        """The pid of the process the launcher started on request, None if it did not."""
        reply = self.folder.request_start(name)
        if not self.wait(reply.exists, 10.0):
            self.violations.append(f'no reply to the start request of {name}')
            return None
        answer = json.loads(reply.read_text())
        return answer['pid'] if answer['ok'] else None

    def inject(self, f: Fault) -> None:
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
        if len(flying) <= MIN_FLYING:
            return
        k = min(flying, key=lambda a: (a - f.agent) % 7)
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
        """Right after its start, so before the next fault or the ending: the restarted
        recorder ``pid`` gets the launcher's RECORDER_CATCHUP to reach the sim (a bag with
        nothing of the sim has no tick to summarize, and a SIGKILL of the launcher cannot wait
        for it as a Ctrl-C does); one that does not is a finding."""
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
        if self.args.load:
            self.hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                         for _ in range(2)]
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
            for hog in self.hogs:
                hog.kill()
                hog.wait()
            log.close()

    # --- the invariants ------------------------------------------------------------------------
    def check(self, code: int | None, shm_before: set[str]) -> None:
        completed = {3} if self.recorder_killed else {0}
        want = {'complete': completed, 'sigint': {130},
                'sigkill': {-signal.SIGKILL}}[self.ending]
        if self.ending != 'complete' and not self.ended_by_us:
            want = completed  # the mission completed before its ending was due
        elif self.ending == 'sigint':
            want = want | completed  # it completed while the Ctrl-C was on its way
        if code not in want:
            self.violations.append(f'launcher exit {code}, expected {sorted(want)}')
        self._check_leftovers(shm_before)
        self._check_bags()
        self._check_record()

    def _check_leftovers(self, shm_before: set[str]) -> None:
        env = self.folder.env() or {}
        spaces = env.get('namespaces', {})
        deadline = time.monotonic() + LEFTOVER_WAIT
        while True:
            reap()
            left = descendants()
            inside = in_namespaces(spaces) if spaces else set()
            if not left and not inside or time.monotonic() >= deadline:
                break
            time.sleep(0.2)
        if left or inside:
            names = {pid: _cmdline(pid) for pid in left | inside}
            self.violations.append(f'processes left after {LEFTOVER_WAIT:g} s: {names}')
            for pid in left:  # ours: end them, by PID
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            reap()
        if not spaces:
            self.violations.append('the run folder names no namespaces (env.json)')
        gained = set(os.listdir('/dev/shm')) - shm_before
        if gained:
            self.violations.append(f'/dev/shm gained {sorted(gained)}')

    def _check_bags(self) -> None:
        from swarmlift_bags.bag import is_finished, recover
        from swarmlift_bags.summary import bag_summary
        for bag in self.folder.bags():
            target = bag
            if not is_finished(bag):
                target = bag.with_name(bag.stem + '.recovered.mcap')
                if not target.exists():  # the launcher did not live to recover it
                    try:
                        recover(bag, target)
                    except Exception as exc:  # noqa: BLE001 - a finding, not a crash
                        self.violations.append(f'{bag.name}: not recoverable: {exc}')
                        continue
            try:
                bag_summary(target)
            except Exception as exc:  # noqa: BLE001
                self.violations.append(f'{target.name}: no summary: {exc}')

    def _check_record(self) -> None:
        for k, got in self.record().items():
            consistent, stalls, complete = match(got, self.expected[k])
            self.stalls += stalls
            if not consistent or not (complete or self.cut_short):
                self.violations.append(f'agent {k}: the sim recorded {got}, the faults call '
                                       f'for {self.expected[k]}')


def _cmdline(pid: int) -> str:
    try:
        return pathlib.Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ')[:80] \
            .decode(errors='replace')
    except OSError:
        return '?'


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='chaos', description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=10)
    ap.add_argument('--seed', type=int, default=1, help='seed of the first run (then +1 each)')
    ap.add_argument('--seeds', type=int, nargs='+', help='run exactly these seeds')
    ap.add_argument('--duration', type=float, default=30.0, help='sim s of each mission')
    ap.add_argument('--scenario', default='nominal')
    ap.add_argument('--max-speed', type=float, metavar='X',
                    help='fly each mission at most X times real time (faults come by sim time, '
                    'their outcomes take wall time: a capped pace gives every machine the same '
                    'room for them)')
    ap.add_argument('--load', action='store_true', help='two CPU hogs during every mission')
    ap.add_argument('--out', help='folder of the runs (default: a new temporary folder)')
    args = ap.parse_args(argv)
    if args.max_speed is not None and not args.max_speed > 0:
        print('chaos: error: --max-speed must be > 0', file=sys.stderr)
        return 2
    if args.runs < 1 or not args.duration >= 10:
        print('chaos: error: --runs must be >= 1 and --duration >= 10 s', file=sys.stderr)
        return 2
    # each run nests a namespace of its own inside this one
    isolation.ensure_isolated(shared=False)
    become_subreaper()
    out = pathlib.Path(args.out) if args.out else pathlib.Path(tempfile.mkdtemp(prefix='chaos-'))
    out.mkdir(parents=True, exist_ok=True)
    seeds = args.seeds or [args.seed + i for i in range(args.runs)]
    args.runs = len(seeds)
    results = []
    faults = violations = stalls = 0
    t0 = time.monotonic()
    for i, seed in enumerate(seeds):
        shm_before = set(os.listdir('/dev/shm'))
        run = Run(seed, args, out)
        started = time.monotonic()
        code = run.drive()
        run.check(code, shm_before)
        faults += len(run.done)
        violations += len(run.violations)
        stalls += run.stalls
        results.append({'seed': seed, 'ending': run.ending, 'exit': code, 'done': run.done,
                        'violations': run.violations, 'stalls': run.stalls})
        verdict = 'ok' if not run.violations else 'VIOLATED: ' + '; '.join(run.violations)
        what = ', '.join(f'{d["t"]:.1f} s {d["kind"]} {d["target"]}'.rstrip() for d in run.done)
        stalled = f', {run.stalls} stalls' if run.stalls else ''
        print(f'chaos: run {i + 1}/{args.runs} seed {seed}: {len(run.done)} faults ({what}), '
              f'ending {run.ending}, exit {code}{stalled}, {time.monotonic() - started:.0f} s: '
              f'{verdict}', flush=True)
    kinds: dict[str, int] = {}
    for r in results:
        for d in r['done']:
            kinds[d['kind']] = kinds.get(d['kind'], 0) + 1
    summary = {'runs': args.runs, 'faults': faults, 'violations': violations, 'stalls': stalls,
               'kinds': kinds,
               'load': args.load, 'duration': args.duration, 'results': results}
    (out / 'chaos.json').write_text(json.dumps(summary, indent=1))
    print(f'chaos: {args.runs} runs, {faults} faults injected, {violations} invariant '
          f'violations, {stalls} stalls (an agent silent > loss timeout with no fault), '
          f'{time.monotonic() - t0:.0f} s; details in {out / "chaos.json"}')
    print('chaos: faults by kind: ' + ', '.join(f'{k} {v}' for k, v in sorted(kinds.items())))
    return 1 if violations else 0


if __name__ == '__main__':
    sys.exit(main())
