"""The chaos test, bounded: three missions under random faults, chosen by seed so
that between them they kill agents (restarted or not), stop agents shorter and much longer
than the loss timeout, stop the recorder for seconds (the sim waits: its bag misses nothing),
kill and restart the recorder, and end by completing, by Ctrl-C and by
a SIGKILL of the launcher, flown two at a time. ``scripts/chaos`` checks its invariants after the
runs (see swarmlift_experiments.chaos); the test fails on any violation, and if the seeds stop
covering every kind of fault and ending."""

import json
import os
import subprocess

import pytest

from conftest import ROOT

SEEDS = ['11', '12', '33']


def test_the_record_check_tells_stalls_from_missing_or_foreign_events():
    from swarmlift_experiments.chaos.record import LOST as L
    from swarmlift_experiments.chaos.record import RECOVERED as R
    from swarmlift_experiments.chaos.record import match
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
    its bag: a recorder killed (or a launcher ended) seconds after its start, before the sim
    reached it, leaves a bag that cannot be summarized."""
    import argparse
    import threading
    import time

    from swarmlift_experiments.chaos import drive
    monkeypatch.setattr(drive, 'RECORDER_CATCHUP', 1.0)
    run = drive.Run(5, 7, argparse.Namespace(duration=40.0), tmp_path)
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


def test_a_leftover_of_a_batch_is_named_once_and_ended(tmp_path, monkeypatch):
    """Runs flown at once share the driver's descendants: a process in no run's namespaces is
    named once, by the first run, with the batch's seeds, and ended."""
    import argparse
    import time

    from swarmlift_experiments.chaos import check, drive
    from swarmlift_sandbox.children import running
    monkeypatch.setattr(check, 'LEFTOVER_WAIT', 0.5)
    runs = [drive.Run(seed, 7, argparse.Namespace(duration=40.0), tmp_path) for seed in (4, 5)]
    stray = subprocess.Popen(['sleep', '60'])
    try:
        check._check_leftovers(runs, set(os.listdir('/dev/shm')))
        deadline = time.monotonic() + 5
        while running(stray.pid) and time.monotonic() < deadline:   # the SIGKILL on its way
            time.sleep(0.02)
        ended = not running(stray.pid)
    finally:
        stray.kill()
        stray.wait(5)
    first, second = runs[0].violations, runs[1].violations
    assert any(str(stray.pid) in v and 'seeds 4, 5' in v for v in first), first
    assert not any(str(stray.pid) in v for v in second), second
    assert all('names no namespaces' in v for v in second) and second   # no env.json written
    assert ended, 'the check left the stray process running'


def test_the_faults_are_drawn_for_the_scenarios_swarm(tmp_path):
    """A swarm of three: every fault's agent is one of the three, and they are all the agents
    the run counts flying (not the seven of the default scenario)."""
    import argparse

    from swarmlift_experiments.chaos import drive
    for seed in range(1, 40):
        run = drive.Run(seed, 3, argparse.Namespace(duration=40.0), tmp_path)
        assert all(1 <= f.agent <= 3 for f in run.faults if f.kind.endswith('_agent')), \
            (seed, run.faults)
    run.folder.path.mkdir()
    run.folder.events.write_text('')
    assert run.flying() == [1, 2, 3] and sorted(run.expected) == [1, 2, 3]


@pytest.mark.parametrize('argv, said', [
    (['--jobs', '0'], '--jobs must be >= 1'),
    (['--seeds', '3', '3'], 'names a seed twice'),
    (['--scenario', 'nope'], 'chaos: error: nope: no such file and no shipped scenario'),
])
def test_chaos_refuses_bad_jobs_a_seed_named_twice_and_a_bad_scenario(argv, said):
    res = subprocess.run([str(ROOT / 'scripts' / 'chaos'), *argv], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and said in res.stderr, res.stderr


@pytest.mark.ros
@pytest.mark.alone   # it flies two missions at a time itself
# No rerun: a restarted recorder that never reaches the sim within RECORDER_CATCHUP is a
# violation of its own, not a flake (the campaigns of docs/chaos.md found none).
def test_chaos_leaves_nothing_behind_and_the_record_matches(tmp_path):
    # the faults come by sim time, their outcomes take wall time: uncapped, a faster system
    # flies further meanwhile (30 s missions at 3x real time: a fault was skipped as too
    # late); at 1.5x a 40 s mission gives every machine 27 s of wall time (at 2x, seed 33's
    # restart of agent 6 at 35 s left its SIGKILL ending no time: the mission completed)
    # two at a time: paced, one leaves a core idle (one by one 111 s, two at a time 99 s, also
    # under two CPU hogs); three at once with two hogs starved a restarted recorder past
    # RECORDER_CATCHUP, more load than the test is for
    res = subprocess.run([str(ROOT / 'scripts' / 'chaos'), '--seeds', *SEEDS, '--duration',
                          '40', '--max-speed', '1.5', '--jobs', '2', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=900)
    print(res.stdout)
    report = json.loads((tmp_path / 'chaos.json').read_text())
    assert res.returncode == 0 and report['violations'] == 0, res.stdout + res.stderr[-3000:]
    assert {r['ending'] for r in report['results']} == {'complete', 'sigint', 'sigkill'}
    assert {'kill agent', 'restart agent', 'stop agent short', 'stop agent long',
            'kill recorder', 'restart recorder', 'stop recorder', 'SIGINT launcher',
            'SIGKILL launcher'} <= set(report['kinds']), report['kinds']
