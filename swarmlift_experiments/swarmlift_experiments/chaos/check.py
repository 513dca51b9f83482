"""Check the invariants a chaos run must keep.

A bounded end, nothing left behind, bags that are finished or recoverable, and a record of
losses that the faults explain.
"""

from __future__ import annotations

import os
import pathlib
import signal
import time

from swarmlift_experiments.chaos.drive import Run
from swarmlift_experiments.chaos.record import match
from swarmlift_sandbox.children import descendants, reap

LEFTOVER_WAIT = 25.0            # wall s for orphans to end (the guards, recorder: 20 s)
# sim s a killed recorder's bag may end before the kill: its last chunk (flushed every 0.25
# wall s, at the chaos runs' 1.5x) and the sim's recorder_lead (0.5 s) ahead of it
KILL_LOSS = 2.0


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


def _cmdline(pid: int) -> str:
    try:
        return pathlib.Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ')[:80] \
            .decode(errors='replace')
    except OSError:
        return '?'


def invariants(batch: list[tuple[Run, int | None]], shm_before: set[str]) -> None:
    """Check every invariant of runs that flew at once and have all ended; add what fails.

    ``batch`` holds each run with its launcher's exit code; ``shm_before`` is /dev/shm as it
    was before the batch began.
    """
    for run, code in batch:
        _check_exit(run, code)
    _check_leftovers([run for run, _ in batch], shm_before)
    for run, _ in batch:
        _check_bags(run)
        _check_missing(run)
        _check_record(run)


def _check_exit(run: Run, code: int | None) -> None:
    # a killed recorder's bag is recovered (3), and misses what came before its successor (6)
    completed = {3, 6} if run.recorder_killed else {0}
    want = {'complete': completed, 'sigint': {130},
            'sigkill': {-signal.SIGKILL}}[run.ending]
    if run.ending != 'complete' and not run.ended_by_us:
        want = completed  # the mission completed before its ending was due
    elif run.ending == 'sigint':
        want = want | completed  # it completed while the Ctrl-C was on its way
    if code not in want:
        run.violations.append(f'launcher exit {code}, expected {sorted(want)}')


def _check_leftovers(runs: list[Run], shm_before: set[str]) -> None:
    # A process in a run's namespaces is that run's; any other descendant of ours, and a file
    # /dev/shm gained, could be any run's of the batch: the first run names them all.
    spaces = {run.seed: (run.folder.env() or {}).get('namespaces', {}) for run in runs}
    deadline = time.monotonic() + LEFTOVER_WAIT
    while True:
        reap()
        left = descendants()
        inside = {seed: in_namespaces(sp) if sp else set() for seed, sp in spaces.items()}
        if not left and not any(inside.values()) or time.monotonic() >= deadline:
            break
        time.sleep(0.2)
    for run in runs:
        if inside[run.seed]:
            names = {pid: _cmdline(pid) for pid in inside[run.seed]}
            run.violations.append(f'processes left after {LEFTOVER_WAIT:g} s: {names}')
        if not spaces[run.seed]:
            run.violations.append('the run folder names no namespaces (env.json)')
    whose = '' if len(runs) == 1 else f' (by one of seeds {", ".join(str(r.seed) for r in runs)})'
    stray = left - set().union(*inside.values())
    if stray:
        names = {pid: _cmdline(pid) for pid in stray}
        runs[0].violations.append(f'processes left after {LEFTOVER_WAIT:g} s{whose}: {names}')
    for pid in left:  # ours: end them, by PID
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    reap()
    gained = set(os.listdir('/dev/shm')) - shm_before
    if gained:
        runs[0].violations.append(f'/dev/shm gained {sorted(gained)}{whose}')


def _check_missing(run: Run) -> None:
    """Find holes a stopped recorder left: the sim waits for it, so it must leave none.

    What the bags miss must begin after the first kill of a recorder (its successor starts
    later); a hole before it is a stalled recorder's.
    """
    kills = [d['t'] for d in run.done if d['kind'] == 'kill recorder']
    first_kill = min(kills, default=float('inf'))
    early = [g for g in run.folder.status().get('missing') or []
             if g['start'] < first_kill - KILL_LOSS]
    if early:
        run.violations.append(f'the bags miss messages before any recorder was killed: '
                              f'{early}')


def _check_bags(run: Run) -> None:
    from swarmlift_bags.bag import is_finished
    from swarmlift_bags.recovery import recover
    from swarmlift_bags.summary import bag_summary
    for bag in run.folder.bags():
        target = bag
        if not is_finished(bag):
            target = bag.with_name(bag.stem + '.recovered.mcap')
            if not target.exists():  # the launcher did not live to recover it
                try:
                    recover(bag, target)
                except Exception as exc:  # noqa: BLE001 - a finding, not a crash
                    run.violations.append(f'{bag.name}: not recoverable: {exc}')
                    continue
        try:
            bag_summary(target)
        except Exception as exc:  # noqa: BLE001
            run.violations.append(f'{target.name}: no summary: {exc}')


def _check_record(run: Run) -> None:
    for k, got in run.record().items():
        consistent, stalls, complete = match(got, run.expected[k])
        run.stalls += stalls
        if not consistent or not (complete or run.cut_short):
            run.violations.append(f'agent {k}: the sim recorded {got}, the faults call '
                                   f'for {run.expected[k]}')
