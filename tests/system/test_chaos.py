"""The chaos test, bounded: three missions under random faults, chosen by seed so
that between them they kill agents (restarted or not), stop agents shorter and much longer
than the loss timeout, kill and restart the recorder, and end by completing, by Ctrl-C and by
a SIGKILL of the launcher. ``scripts/chaos`` checks its invariants after each run (see
swarmlift_experiments.chaos); the test fails on any violation, and if the seeds stop covering every
kind of fault and ending."""

import json
import subprocess

import pytest

from conftest import ROOT

SEEDS = ['11', '12', '33']


def test_the_record_check_tells_stalls_from_missing_or_foreign_events():
    from swarmlift_experiments.chaos.check import LOST as L
    from swarmlift_experiments.chaos.check import RECOVERED as R
    from swarmlift_experiments.chaos.check import match
    assert match([L, R], [L, R]) == (True, 0, True)
    assert match([L, R, L, R], [L, R]) == (True, 1, True)            # one stall after
    assert match([L, R, L, R, L, R], [L, R, L, R]) == (True, 1, True)
    assert match([L], [L, R]) == (True, 0, False)                    # still to come
    assert match([L, R, L], [L, R]) == (True, 0, False)              # a stall under way
    assert match([], [L]) == (True, 0, False)
    assert match([R], []) == (False, 0, False)                       # never lost
    assert match([L, R], [])[:2] == (True, 1)                        # a stall is no fault
    assert match([L, R, L, R, L], [L, R, L]) == (True, 1, True)      # a stall in between


def test_a_restarted_recorder_gets_its_time_to_reach_the_sim_and_one_that_does_not_is_found(
        tmp_path, monkeypatch):
    """The chaos driver waits, before its next fault or its ending, until the launcher's
    status.json says the recorder it restarted (that pid, not the one it killed) has the sim in
    its bag: seeds 617, 628 and 637 of a campaign at 176a1f5 killed one (or the launcher) 3-5 s
    after its start, before the sim had reached it, and its bag could not be summarized."""
    import argparse
    import threading
    import time

    from swarmlift_experiments.chaos import drive
    monkeypatch.setattr(drive, 'RECORDER_CATCHUP', 1.0)
    run = drive.Run(5, argparse.Namespace(duration=40.0), tmp_path)
    run.folder.path.mkdir()

    class Alive:
        def poll(self):
            return None
    run.launcher = Alive()
    # the status still names the killed recorder (41), whose bag had the sim
    run.folder.write_status({'sim_time': 3.0, 'recorder': {'pid': 41, 'reaches': 2.9}})
    threading.Timer(0.2, run.folder.write_status,
                    [{'sim_time': 3.1, 'recorder': {'pid': 42, 'reaches': -1.0}}]).start()
    threading.Timer(0.4, run.folder.write_status,
                    [{'sim_time': 3.5, 'recorder': {'pid': 42, 'reaches': 3.4}}]).start()
    t0 = time.monotonic()
    run.let_the_recorder_reach_the_sim(42)
    assert 0.3 < time.monotonic() - t0 < 0.9 and not run.violations   # waited, until it did
    run.folder.write_status({'sim_time': 4.0, 'recorder': None})    # it died
    t0 = time.monotonic()
    run.let_the_recorder_reach_the_sim(42)
    assert time.monotonic() - t0 >= 1.0 and len(run.violations) == 1, run.violations


@pytest.mark.ros
@pytest.mark.slow
# Once (seed 33, 1 of 4 clean-clone runs, over Fast DDS's shared memory) a restarted recorder
# never discovered the sim's participant: 15 s of the agents' commands and nothing of the
# sim's topics in its bag, so no summary. Not seen since loopback UDP (00fee12); since 4d7eca4
# the driver gives a restarted recorder RECORDER_CATCHUP (10 s) to reach the sim, and one that
# does not is a violation of its own. 80 campaign runs since, 10 of them under two CPU hogs:
# 0 violations (docs/chaos.md). No rerun.
def test_chaos_leaves_nothing_behind_and_the_record_matches(tmp_path):
    # the faults come by sim time, their outcomes take wall time: uncapped, a faster system
    # flies further meanwhile (30 s missions at 3x real time: a fault was skipped as too
    # late); at 1.5x a 40 s mission gives every machine 27 s of wall time (at 2x, seed 33's
    # restart of agent 6 at 35 s left its SIGKILL ending no time: the mission completed)
    res = subprocess.run([str(ROOT / 'scripts' / 'chaos'), '--seeds', *SEEDS, '--duration',
                          '40', '--max-speed', '1.5', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=900)
    print(res.stdout)
    report = json.loads((tmp_path / 'chaos.json').read_text())
    assert res.returncode == 0 and report['violations'] == 0, res.stdout + res.stderr[-3000:]
    assert {r['ending'] for r in report['results']} == {'complete', 'sigint', 'sigkill'}
    assert {'kill agent', 'restart agent', 'stop agent short', 'stop agent long',
            'kill recorder', 'restart recorder', 'SIGINT launcher',
            'SIGKILL launcher'} <= set(report['kinds']), report['kinds']
