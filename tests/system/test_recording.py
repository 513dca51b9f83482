"""The recorder in a mission (swarmlift_bags.recorder): signals, kills and successors, recovery,
pacing, and every message from tick 0 on a busy machine."""

import os
import re
import signal
import subprocess
import sys
import time

import pytest
import yaml
from helpers.runs import (
    NOMINAL,
    TRIO,
    read_pids,
    run_script,
    sim_time_of,
    strict_json_problems,
    wait_for,
    write_bag,
)

from conftest import ROOT, agent_ticks, launch

# --- bags ---------------------------------------------------------------------------------------


def test_a_killed_bag_keeps_its_scenario_and_says_how_to_recover(tmp_path):
    from swarmlift_bags.bag import UnfinishedBag, custom_data, is_finished
    from swarmlift_bags.recovery import recover
    text = NOMINAL.read_text()
    write_bag(tmp_path / 'done.mcap', True, text)
    write_bag(tmp_path / 'killed.mcap', False, text)
    assert is_finished(tmp_path / 'done.mcap')
    assert not is_finished(tmp_path / 'killed.mcap')
    with pytest.raises(UnfinishedBag, match='scripts/recover'):
        custom_data(tmp_path / 'killed.mcap')
    found = recover(tmp_path / 'killed.mcap', tmp_path / 'fixed.mcap')
    assert found.counts == {'/clock': 50} and found.complete
    assert is_finished(tmp_path / 'fixed.mcap')
    # the scenario, written first, survives the kill and the recovery
    assert custom_data(tmp_path / 'fixed.mcap')['swarmlift.scenario'] == text
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(tmp_path / 'killed.mcap')],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert 'never finished' in res.stderr and 'scripts/recover' in res.stderr
    assert 'Traceback' not in res.stderr


# --- the system, attacked -----------------------------------------------------------------------


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_recorder_restarts_and_its_bag_is_recovered_and_summarized(procs, tmp_path):
    run_dir = tmp_path / 'run'
    # at most 1.5x real time: the restarted recorder takes seconds to reach the sim, which an
    # uncapped mission (3-4x) outruns to its end
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '20', '--max-speed', '1.5'],
                   run_dir)
    wait_for(lambda: sim_time_of(run_dir) >= 4.0, 120, 'the mission to fly')
    # by default every process runs under SCHED_OTHER (SCHED_BATCH cuts the pace to a third on
    # a busy machine: --scheduling batch only when asked, tests/system/test_missions.py)
    pids = read_pids(run_dir)
    recorder = pids['recorder']
    for pid in (recorder, pids['sim'], pids['agent_3']):
        assert {os.sched_getscheduler(int(tid)) for tid in os.listdir(f'/proc/{pid}/task')} \
            == {os.SCHED_OTHER}
    os.kill(recorder, signal.SIGKILL)
    time.sleep(1.5)
    res = run_script('start_agent', 'recorder', run_dir=run_dir)
    assert res.returncode == 0 and 'writing run.1.mcap' in res.stdout, res.stderr
    # the run folder's status says when the new recorder's bag reaches the sim (the chaos
    # test waits on it before its next fault)
    from swarmlift_sandbox.runfolder import RunFolder
    new_pid = int(res.stdout.split('(pid ')[1].split(')')[0])
    folder = RunFolder(run_dir)
    wait_for(lambda: folder.recorder_reach(new_pid) >= 0, 60,
              'the new recorder to reach the sim')
    assert folder.recorder_reach(new_pid) <= sim_time_of(run_dir) + 0.5
    out, _ = child.popen.communicate(timeout=600)
    text = out.decode()
    # complete, a bag had to be recovered, and the two bags miss what came between the kill
    # and the successor's start: said, with its span
    assert child.popen.returncode == 6, text[-3000:]
    assert 'run.mcap was never finished' in text and 'run.recovered.mcap' in text
    assert not (run_dir / '.run.mcap.reserve').exists()   # the killed recorder's 4 MiB
    assert 'messages missing from the bags' in text, text[-3000:]
    gaps = [g for g in yaml.safe_load((run_dir / 'status.json').read_text())['missing']
            if g['topic'] == '/payload/state']
    assert len(gaps) == 1 and 3.0 < gaps[0]['start'] < gaps[0]['end'] < 20.0, gaps
    assert '--- run summary' in text
    assert f'bag: {run_dir / "run.1.mcap"}' in text  # the restarted recorder's, finished
    # the folder's bag (metadata.yaml) is the first recorder's, recovered, not the successor's
    side = yaml.safe_load((run_dir / 'metadata.yaml').read_text())
    assert side['rosbag2_bagfile_information']['relative_file_paths'] == ['run.recovered.mcap']
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'),
                          str(run_dir / 'run.recovered.mcap')], capture_output=True, text=True,
                         timeout=300)
    # summarized, as far as the killed recorder's bag goes, and said to end there, before the
    # run's own duration (--duration, not the scenario's)
    assert res.returncode == 6 and 'the mission never ended in this bag' in res.stdout, \
        res.stdout + res.stderr
    assert ' s of 20 s, and no mission-complete' in res.stdout, res.stdout
    assert 'run summary: trio' in res.stdout


def test_a_recorder_does_not_import_the_compiled_physics():
    """A restarted recorder must reach the sim fast (the Ctrl-C above waits for it): it reads the
    scenario, whose parameters live apart from the numba kernels (some 0.4 s of import)."""
    out = subprocess.run([sys.executable, '-c', 'import sys, swarmlift_bags.recorder; '
                          'print(sorted(m for m in sys.modules if m.split(".")[0] == "numba"))'],
                         capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == '[]', out.stdout[:300]


@pytest.mark.ros
@pytest.mark.slow
def test_a_slow_payload_rate_does_not_stall_the_recorded_lockstep_run(procs, tmp_path):
    # the recorder paces on /payload/state too: at 1 Hz its bag lags up to 1 s behind the
    # sim, more than the recorder lead of 0.5 s
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '6', '--payload-rate', '1'],
                   run_dir)
    out, _ = child.popen.communicate(timeout=120)
    assert child.popen.returncode == 0, out.decode()[-3000:]


def _cpu_hogs(procs, count=2):
    """Busy loops started in the test's own session, so the scheduler does not shield the
    mission from them."""
    return [procs.start(f'hog{i}', [sys.executable, '-c', 'while True: pass'])
            for i in range(count)]


@pytest.mark.ros
@pytest.mark.alone   # its own two CPU hogs are the load it is for
# (A recorder slowed by the hogs is up to recorder_lead behind the sim: the per-tick writers
# keep qos.WRITER_DEPTH samples so that what it missed is still there to send again.)
def test_the_bag_has_every_command_from_tick_0_on_a_busy_machine(procs, tmp_path):
    _cpu_hogs(procs)
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '5'], run_dir)
    out, _ = child.popen.communicate(timeout=600)
    assert child.popen.returncode == 0, out.decode()[-3000:]
    ticks = agent_ticks(run_dir / 'run.mcap')
    assert len(ticks) == 14
    short = {topic: sorted(set(range(501)) - set(got)) for topic, got in ticks.items()
             if set(got) != set(range(501))}
    assert not short, f'ticks missing per topic: {short}'   # (which ones: where they went)
    # in log-time order, which is the stamp's (the sim time of the tick, 0 included: a command
    # of tick 0 its writer sent again at the recorder's asking came after tick 39's); a tick
    # twice is an answer the agent repeated for a state the sim sent again, and only commands
    # repeat
    unordered = {topic: [(i, got[i - 1], got[i]) for i in range(1, len(got))
                         if got[i] < got[i - 1]] for topic, got in ticks.items()
                 if got != sorted(got)}
    assert not unordered, unordered   # (index, tick before, tick)
    again = {topic: len(got) - 501 for topic, got in ticks.items() if len(got) != 501}
    assert all(topic.endswith('/cmd') for topic in again), again


@pytest.mark.ros
@pytest.mark.alone   # what its recorders take in a wall second is what it checks
def test_recorder_finishes_on_sigint_sigterm_and_recovers_after_sigkill(procs, tmp_path):
    import os

    from rosbags.highlevel import AnyReader

    from swarmlift_bags.recovery import recover
    run_dir = tmp_path / 'run'
    # the test ends the mission itself; paced, so that what the recorders see in a wall
    # second is the same on any machine (uncapped, a CI machine flew 4 s of sim time while
    # the killed recorder matched the payload topic: 182 payload states in its bag)
    child = launch(procs, 'launcher', ['nominal', '--duration', '150', '--max-speed', '2',
                                       '--no-record'], run_dir)

    def recorder(name):
        return procs.start(f'rec_{name}', [
            sys.executable, '-m', 'swarmlift_bags.recorder', '--out',
            str(tmp_path / f'{name}.mcap')],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

    def stopped(name, rec):
        out, _ = rec.popen.communicate(timeout=30)
        assert rec.popen.returncode == 0, out
        assert b'/payload/state' in out  # the per-topic counts, and when each began
        import re
        firsts = [float(t) for t in re.findall(rb'first +([0-9.]+) s after start', out)]
        assert len(firsts) == out.count(b'\n  /') and 0 < min(firsts) < 120, out

    from swarmlift_sandbox.runfolder import RunFolder
    deadline = time.monotonic() + 90
    while RunFolder(run_dir).status().get('sim_time', 0.0) < 1.0:  # the mission flies
        assert time.monotonic() < deadline
        time.sleep(0.2)

    def fly(seconds, *recording):
        """Until the sim paces on each recorder (its bag has every pacing topic, the payload
        state among them: a file's size said nothing of that, 149 payload states were seen
        after 4 s), then until the mission has flown this much further."""
        deadline = time.monotonic() + 120
        pids = [procs.children[f'rec_{name}'].pid for name in recording]
        while not all(any(f'recorder {pid}: ' in ln and 'its bag is waited for' in ln
                          for ln in (run_dir / 'sim.log').read_text().splitlines())
                      for pid in pids):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        t0 = RunFolder(run_dir).status().get('sim_time', 0.0)
        deadline = time.monotonic() + 120
        while RunFolder(run_dir).status().get('sim_time', 0.0) < t0 + seconds:
            assert time.monotonic() < deadline
            time.sleep(0.2)

    # SIGTERM: a finished file
    term = recorder('term')
    fly(4.0, 'term')
    procs.signal('rec_term', signal.SIGTERM)
    stopped('term', term)
    # SIGINT and SIGKILL at the same moment: the killed one against the finished one
    rec_int, rec_kill = recorder('int'), recorder('kill')
    fly(6.0, 'int', 'kill')
    procs.signal('rec_kill', signal.SIGKILL)
    procs.signal('rec_int', signal.SIGINT)
    stopped('int', rec_int)
    rec_kill.popen.wait(timeout=10)
    # the sim notes the killed recorder's silence after recorder_timeout (1 s) of it; the
    # mission ends only then (the SIGINTed recorder's drain ends in about 1 s now)
    deadline = time.monotonic() + 60
    while not any(f'recorder {rec_kill.pid}: ' in ln and 'no longer waited for' in ln
                  for ln in (run_dir / 'sim.log').read_text().splitlines()):
        assert time.monotonic() < deadline, (run_dir / 'sim.log').read_text()[-2000:]
        time.sleep(0.2)
    os.kill(child.pid, signal.SIGINT)
    child.popen.communicate(timeout=60)
    def last_tick(path):
        with AnyReader([path]) as r:  # finished and indexed
            conns = [c for c in r.connections if c.topic == '/payload/state']
            assert sum(c.msgcount for c in conns) > 200
            return max(r.deserialize(raw, c.msgtype).tick for c, _, raw in r.messages(conns))

    last = {name: last_tick(tmp_path / f'{name}.mcap') for name in ('int', 'term')}
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    with open(tmp_path / 'kill.mcap', 'rb') as f, pytest.raises(McapError):
        make_reader(f).get_summary()  # never finished: no footer, no summary
    got = recover(tmp_path / 'kill.mcap', tmp_path / 'fixed.mcap')
    with AnyReader([tmp_path / 'fixed.mcap']) as r:
        assert sum(c.msgcount for c in r.connections) == got.total
    fixed = last_tick(tmp_path / 'fixed.mcap')
    # Lost: what came after the last chunk flush (0.25 s wall) plus what DDS still held for the
    # recorder. Back-pressure bounds the second: the lock-step sim runs at most recorder_lead
    # (0.5 s) ahead of the slowest recorder, and stops there until a killed one has been silent
    # for recorder_timeout. The sim logs the sim time at which it stopped waiting for the
    # killed recorder: the sim time of the kill. Bound: 1.5 s of sim time (150 ticks).
    # (The recorder stopped with SIGINT drains for up to 2 s more, so it ends later.)
    kill_name = f'recorder {rec_kill.pid}: '
    line = next(ln for ln in (run_dir / 'sim.log').read_text().splitlines()
                if kill_name in ln and 'no longer waited for' in ln)
    at_kill = round(float(line.rsplit('t = ', 1)[1].split()[0]) * 100)
    print(f'SIGKILL lost the last {at_kill - fixed} ticks (of {at_kill})')
    assert at_kill - 150 <= fixed <= at_kill <= last['int'], (fixed, at_kill, last)


@pytest.mark.slow
@pytest.mark.ros
def test_a_recorder_with_nothing_left_to_take_ends_at_once_on_sigint(procs, tmp_path):
    """Its drain waits for 0.3 s without a message of the swarm: the reports on /diagnostics
    (its own, ten a second) do not count (they did: every recorder's end took DRAIN_MAX)."""
    from swarmlift_bags.recording import DRAIN_MAX
    rec = procs.start('rec', [sys.executable, '-m', 'swarmlift_bags.recorder', '--out',
                              str(tmp_path / 'idle.mcap')],
                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not (tmp_path / 'idle.mcap').exists():
        assert time.monotonic() < deadline
        time.sleep(0.1)
    time.sleep(1.0)   # it reports, and takes its own reports
    t0 = time.monotonic()
    procs.signal('rec', signal.SIGINT)
    out, _ = rec.popen.communicate(timeout=30)
    took = time.monotonic() - t0
    assert rec.popen.returncode == 0, out
    # it took its own reports (the topic is in its bag) and wrote none of them
    assert re.search(rb'/diagnostics +0 ', out), out
    assert took < DRAIN_MAX / 2, took    # 10.6 s before the fix, 0.9 here after


@pytest.mark.ros
@pytest.mark.slow
def test_recorder_progress_is_the_oldest_pacing_topic():
    # back-pressure: the sim waits for the slowest queue of a recorder, never for commands
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from payload_msgs.msg import AgentState
    from swarmlift_bags.recording import paces_the_sim
    from swarmlift_ros.msgtypes import leading_stamp
    assert leading_stamp(serialize_message(Clock(clock=Time(sec=12, nanosec=500_000_000)))) \
        == 12.5
    state = AgentState()
    state.header.stamp = Time(sec=3, nanosec=10_000_000)
    assert leading_stamp(serialize_message(state)) == pytest.approx(3.01, abs=1e-12)
    assert paces_the_sim('/agent_12/state') and paces_the_sim('/clock')
    assert not paces_the_sim('/agent_1/cmd') and not paces_the_sim('/sim/events')
    # the recorder's progress on a pacing topic is the stamp it logs the message at
    from swarmlift_bags.recording import swarm_topics
    from swarmlift_ros.msgtypes import stamp_offset
    paced = {topic: type_name for topic, type_name in swarm_topics(3).items()
             if paces_the_sim(topic)}
    assert len(paced) == 5 and all(stamp_offset(t) == 4 for t in paced.values())


# --- a stalled recorder -------------------------------------------------------------------------


def _payload_ticks(bag) -> list[int]:
    """The tick of every /payload/state message of a bag, read by rosbags (independent)."""
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic == '/payload/state']
        return [r.deserialize(raw, c.msgtype).tick for c, _, raw in r.messages(conns)]


def _stop_recorder(run_dir, when, seconds: float, sim_seconds: float = 0.0) -> int:
    """SIGSTOP the mission's recorder once ``when(folder)`` holds, SIGCONT it ``seconds`` later.

    With ``sim_seconds``, also not before the sim has flown that many sim s on: a pace that
    a busy machine sets cannot then decide whether the writers' history still holds what
    the recorder missed.
    """
    from swarmlift_sandbox.runfolder import RunFolder
    folder = RunFolder(run_dir)
    wait_for(lambda: (folder.pids() or {}).get('recorder') and when(folder), 120,
             'the moment to stop the recorder')
    pid = folder.pids()['recorder']
    os.kill(pid, signal.SIGSTOP)
    stopped_at = folder.status().get('sim_time', 0.0)
    time.sleep(seconds)
    if sim_seconds:
        wait_for(lambda: folder.status().get('sim_time', 0.0) >= stopped_at + sim_seconds,
                 120, f'the sim to fly {sim_seconds} s on past a stopped recorder')
    os.kill(pid, signal.SIGCONT)
    return pid


@pytest.mark.ros
@pytest.mark.slow
def test_a_recorder_stopped_for_5_s_before_and_after_pacing_starts_misses_no_tick(
        procs, tmp_path):
    """Stopped (SIGSTOP) for 5 s right after the sim matched it, before its first report, and
    again for 5 s mid-run, under two CPU hogs: the lock-step sim waits for it while its
    process lives, and it gets what it missed when it comes back. The bag once held 1436 of
    2001 payload states (a hole of 5.7 s) and the run said nothing."""
    _cpu_hogs(procs)
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '12'], run_dir)

    def flying(folder):
        log = run_dir / 'sim.log'
        return log.exists() and 'agents are in: flying' in log.read_text()
    _stop_recorder(run_dir, flying, 5.0)
    _stop_recorder(run_dir, lambda f: ((f.status().get('recorder') or {}).get('reaches') or
                                       -1) >= 4.0, 5.0)
    out, _ = child.popen.communicate(timeout=300)
    text = out.decode()
    assert child.popen.returncode == 0, text[-3000:]
    assert sorted(set(_payload_ticks(run_dir / 'run.mcap'))) == list(range(1201))
    assert yaml.safe_load((run_dir / 'status.json').read_text())['missing'] == []
    assert 'no longer waited for' not in (run_dir / 'sim.log').read_text()
    # the agents' end (SIGTERM) is quiet: rcl said "publisher's context is invalid" for each
    # line logged after the signal
    for log in run_dir.glob('agent_*.log'):
        assert 'context is invalid' not in log.read_text(), log
    # nominal has no obstacle: its summary's obstacle distances are NaN, written as null
    assert not strict_json_problems(run_dir)
    assert yaml.safe_load((run_dir / 'summary.json').read_text())['summary'][
        'min_obstacle_to_payload'] is None


@pytest.mark.ros
@pytest.mark.slow
def test_a_recorder_stopped_past_the_bound_ends_the_run_saying_what_its_bag_misses(
        procs, tmp_path):
    """Stopped for 5 s with --recorder-wait 1: the sim flies on after 1 s, and the run says
    what the bag misses (topics, spans, counts) in one line, in status.json, in the bag's
    metadata and in scripts/summary, and exits 6. The counts are the bag's own, read by
    rosbags."""
    from swarmlift_bags.bag import custom_data
    from swarmlift_bags.coverage import read_coverage
    run_dir = tmp_path / 'run'
    # long enough that the sim cannot end its mission while the recorder is stopped: its last
    # states and the mission's end would go with it, and the bag not say what it misses
    child = launch(procs, 'launcher', ['nominal', '--duration', '30', '--recorder-wait', '1'],
                   run_dir)
    # the sim flies on 6 sim s (600 payload states) past the stop: more than the writers keep
    # (qos.WRITER_DEPTH), so the bag misses some whatever the machine's pace
    _stop_recorder(run_dir, lambda f: ((f.status().get('recorder') or {}).get('reaches') or
                                       -1) >= 3.0, 5.0, sim_seconds=6.0)
    out, _ = child.popen.communicate(timeout=300)
    text = out.decode()
    assert child.popen.returncode == 6, text[-3000:]
    assert 'messages missing from the bags' in text and '/payload/state' in text, text[-3000:]
    missing = yaml.safe_load((run_dir / 'status.json').read_text())['missing']
    payload = [g for g in missing if g['topic'] == '/payload/state']
    ticks = set(_payload_ticks(run_dir / 'run.mcap'))
    assert payload and sum(g['missing'] for g in payload) == 3001 - len(ticks), (missing,
                                                                                 len(ticks))
    for g in payload:   # each span is where the bag has no payload state, and only there
        inside = {t for t in ticks if g['start'] * 100 < t < g['end'] * 100 - 0.5}
        assert not inside, g
    # the bag's own metadata counts what it holds, as rosbags does (the hole is inside it, or
    # its tail, as the sim's pace on the machine decides)
    held = read_coverage(custom_data(run_dir / 'run.mcap'))['/payload/state']
    assert held['count'] == len(ticks) and 'no longer waited for' in \
        (run_dir / 'sim.log').read_text()
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(run_dir / 'run.mcap')],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 6 and 'missing from this bag' in res.stdout, res.stdout
