"""Nothing lost, nothing left behind, no input that ends a mission (issue 11).

The first part needs no ROS: scenario files, durations, the failure schedule, run files and
bags. The second starts the system with the user's scripts and attacks it: bad start requests,
a flood of foreign commands, a killed sim, a killed and restarted recorder, a slow observer
rate, and a busy machine at startup.
"""

import json
import os
import pathlib
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import ROOT, agent_ticks, launch
from swarmlift import scenario
from swarmlift.scenario import FailureKind, FailureSchedule, ScenarioError

HELPERS = ROOT / 'tests' / 'helpers'
NOMINAL = ROOT / 'swarmlift' / 'scenarios' / 'nominal.yaml'


def _scenario(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(f'extends: {NOMINAL}\n{text}')
    return path


# --- scenario files ---------------------------------------------------------------------------
def test_a_key_given_twice_is_an_error_naming_it_and_both_lines(tmp_path):
    path = tmp_path / 'dup.yaml'
    path.write_text(f'extends: {NOMINAL}\nphysics:\n  k_t: 10073.0\n  m: 1.3\n  k_t: 5.0\n')
    with pytest.raises(ScenarioError) as err:
        scenario.load(path)
    assert 'k_t: given twice in one mapping (lines 3 and 5)' in str(err.value)
    assert str(path) in str(err.value)
    # the same key in two different mappings is fine
    path.write_text(f'extends: {NOMINAL}\nphysics: {{n: 7}}\nmission: {{duration: 5.0}}\n'
                    'sim: {loss_timeout: 0.5}\ncontrol: {k_z: 2.0}\n')
    assert scenario.load(path).physics.n == 7


def test_overlapping_failures_of_one_agent_are_refused(tmp_path):
    path = _scenario(tmp_path, 'failures:\n  - {agent: 1, at: 30}\n'
                     '  - {agent: 1, at: 10, restart_at: 20}\n  - {agent: 1, at: 15}\n'
                     '  - {agent: 2, at: 10, restart_at: 20}\n  - {agent: 2, at: 20}\n')
    with pytest.raises(ScenarioError) as err:
        scenario.load(path)
    # agent 1: lost 10-20 (entry 1), 15 falls inside, and from 15 on it is lost for good;
    # agent 2 back at 20 and lost again at 20: fine
    assert err.value.errors == [
        'failures[2]: agent 1 is already lost at 15.0 (failures[1]: from 10.0 until 20.0)',
        'failures[0]: agent 1 is already lost at 30.0 (failures[2]: from 15.0 for good)']


def test_one_failure_schedule_for_both_runners(tmp_path):
    sc = scenario.load(_scenario(tmp_path, 'failures:\n  - {agent: 1, at: 3.0}\n'
                                 '  - {agent: 1, at: 1.0, restart_at: 2.0}\n'))
    sched = FailureSchedule(sc.failures)
    assert [(e.t, e.agent, e.kind) for e in sched.due(10.0)] == [
        (1.0, 1, FailureKind.LOSE), (2.0, 1, FailureKind.RESTART), (3.0, 1, FailureKind.LOSE)]
    assert not sched
    # in-process: lost from 1 to 2 s, flying again, lost for good from 3 s (before: the second
    # entry cleared the loss of the first on every tick, so the agent flew after 3 s)
    from swarmlift import inprocess
    lost = inprocess.run(sc, duration=4.0).traj['lost'][:, 0]
    t = np.arange(lost.size) * 0.1
    want = ((t >= 1.0 - 1e-9) & (t < 2.0 - 1e-9)) | (t >= 3.0 - 1e-9)
    np.testing.assert_array_equal(lost, want)


@pytest.mark.parametrize('argv', [['--duration', '-1'], ['--duration', '0'],
                                  ['--duration', 'nan']])
def test_simulate_refuses_durations_that_are_not_positive(argv):
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', *argv],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stdout[-500:]
    assert 'simulate: error: --duration must be a finite number of seconds > 0' in res.stderr


@pytest.mark.parametrize('argv, needle', [
    (['--duration', '0'], '--duration must be a finite number of seconds > 0, got 0.0'),
    (['--duration', '-1'], '--duration must be a finite number of seconds > 0, got -1.0'),
    (['--kill-agent', '9', '1'], '--kill-agent: agent 9 does not exist (1..7)'),
    (['--restart-agent', '1', '-2'], '--restart-agent 1: the time must be >= 0 s, got -2.0'),
    (['--payload-rate', '0'], '--payload-rate must be in (0, 100] Hz'),
    (['--marker-rate', '-1'], '--marker-rate must be 0 (off) or in (0, 100] Hz'),
    (['--max-speed', '0'], '--max-speed must be > 0 (sim s per wall s), got 0.0'),
    (['--max-speed', '2', '--realtime'], '--max-speed paces a lock-step run'),
])
def test_run_mission_refuses_bad_arguments_before_starting_anything(argv, needle, tmp_path):
    run_dir = tmp_path / 'run'
    res = subprocess.run([sys.executable, '-m', 'swarmlift_bringup.launcher', 'nominal', *argv,
                          '--run-dir', str(run_dir)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert not run_dir.exists()  # nothing started, nothing written


@pytest.mark.parametrize('script', ['run_mission', 'sim_node'])
def test_a_run_folder_that_holds_files_or_cannot_be_written_is_refused(script, tmp_path):
    """--run-dir of an earlier run (a new run overwrote its bag and logs), of a file, or where
    nothing can be made (a traceback): exit 2 with the reason, the earlier run untouched. An
    empty folder, or one to be made, is taken."""
    earlier = tmp_path / 'earlier'
    earlier.mkdir()
    (earlier / 'run.mcap').write_bytes(b'the earlier run')
    (tmp_path / 'a_file').write_text('x')
    for run_dir, needle in ((earlier, 'holds files already'), (tmp_path / 'a_file', 'a file'),
                            ('/proc/no_such/run', 'cannot write in')):
        res = subprocess.run([str(ROOT / 'scripts' / script), 'nominal', '--duration', '1',
                              '--run-dir', str(run_dir)], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == 2 and needle in res.stderr, (run_dir, res.stderr)
        assert 'Traceback' not in res.stderr
    assert list(earlier.iterdir()) == [earlier / 'run.mcap']
    assert (earlier / 'run.mcap').read_bytes() == b'the earlier run'
    from swarmlift_sandbox.runfolder import new_folder_problem
    assert new_folder_problem(tmp_path / 'new' / 'run') is None
    assert not (tmp_path / 'new').exists()   # checked, not made: a later check may refuse
    (tmp_path / 'new' / 'run').mkdir(parents=True)
    assert new_folder_problem(tmp_path / 'new' / 'run') is None   # empty: taken
    assert 'is not a folder' in new_folder_problem(tmp_path / 'a_file' / 'run')


# --- run files ----------------------------------------------------------------------------------
def test_a_mission_that_is_still_starting_is_not_running(tmp_path):
    from swarmlift_sandbox.isolation import namespaces
    from swarmlift_sandbox.runfolder import RunFolder
    run = tmp_path / 'run'
    run.mkdir()
    folder = RunFolder(run)
    assert folder.running() is None  # nothing yet
    (run / 'env.json').write_text(json.dumps({'launcher_pid': os.getpid(),
                                              'namespaces': namespaces()}))
    assert folder.running() is None  # env.json, no pids.json yet: no crash
    (run / 'pids.json').write_text('{"sim": 1')  # a torn file
    assert folder.running() is None
    (run / 'pids.json').write_text('{"sim": 1}')
    assert folder.running()['launcher_pid'] == os.getpid()  # now it runs
    (run / 'env.json').write_text(json.dumps({'launcher_pid': os.getpid(),
                                              'namespaces': {'net': 'net:[1]'}}))
    assert folder.running() is None  # a PID that is not the launcher's any more


def test_start_and_kill_targets_are_checked_before_asking(tmp_path):
    from swarmlift_bringup.agentctl import target_name
    assert target_name('3', 7) == ('agent_3', '')
    assert target_name('recorder', 7) == ('recorder', '')
    assert target_name('99', 7)[0] is None and 'agents 1..7' in target_name('99', 7)[1]
    assert target_name('0', 7)[0] is None
    assert target_name('x', 7)[0] is None
    res = subprocess.run([str(ROOT / 'scripts' / 'start_agent'), '3', '--run-dir',
                          str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and 'no running mission' in res.stderr


# --- bags ---------------------------------------------------------------------------------------
def _write_bag(path, finish: bool, scenario_text: str = 'name: x\n'):
    from swarmlift_bags.bag import BagWriter
    bag = BagWriter(path, custom_data={'swarmlift.scenario': scenario_text})
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [])
    for i in range(50):
        bag.write('/clock', bytes([0, 1, 0, 0]) + i.to_bytes(4, 'little') + bytes(4),
                  i * 10**7, i * 10**7)
    bag.flush()
    if finish:
        bag.finish()
    else:
        bag._file.flush()  # as a SIGKILL leaves it: no summary, no footer
        bag._file.close()


def test_a_killed_bag_keeps_its_scenario_and_says_how_to_recover(tmp_path):
    from swarmlift_bags.bag import UnfinishedBag, custom_data, is_finished, recover
    text = NOMINAL.read_text()
    _write_bag(tmp_path / 'done.mcap', True, text)
    _write_bag(tmp_path / 'killed.mcap', False, text)
    assert is_finished(tmp_path / 'done.mcap')
    assert not is_finished(tmp_path / 'killed.mcap')
    with pytest.raises(UnfinishedBag, match='scripts/recover'):
        custom_data(tmp_path / 'killed.mcap')
    counts = recover(tmp_path / 'killed.mcap', tmp_path / 'fixed.mcap')
    assert counts == {'/clock': 50}
    assert is_finished(tmp_path / 'fixed.mcap')
    # the scenario, written first, survives the kill and the recovery
    assert custom_data(tmp_path / 'fixed.mcap')['swarmlift.scenario'] == text
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(tmp_path / 'killed.mcap')],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert 'never finished' in res.stderr and 'scripts/recover' in res.stderr
    assert 'Traceback' not in res.stderr


def test_recover_refuses_what_is_no_bag_and_never_overwrites_its_own_input(tmp_path):
    """scripts/recover on a file that is no MCAP file (it wrote an empty "recovered" bag and
    exited 0), on itself as the output (it truncated the bag it read), without arguments or
    on a missing file: exit 2, one line, no traceback. An empty file (a recorder killed before
    its first write) is still a bag with nothing in it; summary and replay name a non-bag too."""
    def script(*argv):
        return subprocess.run([str(ROOT / 'scripts' / argv[0]), *map(str, argv[1:])],
                              capture_output=True, text=True, timeout=120)

    text_file = tmp_path / 'notes.mcap'
    text_file.write_text('not a bag\n')
    for argv in (('recover', text_file), ('summary', text_file), ('replay', text_file)):
        res = script(*argv)
        assert res.returncode == 2 and 'not an MCAP bag' in res.stderr, (argv, res.stderr)
        assert 'Traceback' not in res.stderr
    assert not (tmp_path / 'notes.recovered.mcap').exists()
    _write_bag(tmp_path / 'killed.mcap', False, NOMINAL.read_text())
    before = (tmp_path / 'killed.mcap').read_bytes()
    res = script('recover', tmp_path / 'killed.mcap', tmp_path / 'killed.mcap')
    assert res.returncode == 2 and 'would overwrite' in res.stderr, res.stderr
    assert (tmp_path / 'killed.mcap').read_bytes() == before
    res = script('recover', tmp_path / 'killed.mcap')   # the default name, beside it
    assert res.returncode == 0 and '50 messages on 1 topics' in res.stdout, res.stderr
    assert (tmp_path / 'killed.recovered.mcap').is_file()
    for argv in (('recover',), ('recover', tmp_path / 'missing.mcap')):
        res = script(*argv)
        assert res.returncode == 2 and 'Traceback' not in res.stderr, (argv, res.stderr)
    (tmp_path / 'empty.mcap').write_bytes(b'')
    res = script('recover', tmp_path / 'empty.mcap')
    assert res.returncode == 0 and '0 messages' in res.stdout, res.stderr


def test_a_second_writer_is_refused_and_a_damaged_bag_is_named_as_such(tmp_path, short_bag):
    """scripts/record --out of a bag that exists (the mission's own, say: the two writers
    damaged it, and summary printed an mcap traceback) is refused before anything starts; a
    recorder's writer never opens an existing file. A finished bag with damaged chunks (each
    chunk's CRC is checked as it is read: before, garbage was decoded, and a replay slept on a
    garbage log time) is named as damaged by summary, plot, replay and animate: exit 2."""
    from mcap.reader import make_reader

    from swarmlift_bags.bag import BagWriter
    bag = tmp_path / 'run.mcap'
    _write_bag(bag, True, NOMINAL.read_text())
    before = bag.read_bytes()
    res = subprocess.run([str(ROOT / 'scripts' / 'record'), '--out', str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and f'--out {bag}: exists already' in res.stderr, res.stderr
    assert bag.read_bytes() == before
    with pytest.raises(FileExistsError):
        BagWriter(bag, overwrite=False)
    assert bag.read_bytes() == before
    # one byte changed in the records of every chunk; the summary section is intact
    data = bytearray(short_bag.read_bytes())
    with open(short_bag, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    for c in chunks:
        data[c.chunk_start_offset + c.chunk_length - 20] ^= 0xFF
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    for argv in (['summary'], ['plot'], ['replay', '--rate', '100'], ['animate']):
        res = subprocess.run([str(ROOT / 'scripts' / argv[0]), str(damaged), *argv[1:]],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 2 and 'a damaged MCAP file' in res.stderr, (argv, res.stderr)
        # a zstd chunk (the default) fails its decompression, or else its CRC
        assert ('crc validation failed' in res.stderr or 'decompression error' in res.stderr) \
            and 'Traceback' not in res.stderr, argv


def test_outputs_that_cannot_be_written_and_topics_not_in_the_bag_are_refused(short_bag,
                                                                              tmp_path):
    """plot --out-dir, animate --out and simulate --out where nothing can be written (a
    traceback; simulate's after the whole run), and replay --topics of a topic the bag does
    not have (it published nothing, exit 0): exit 2 with the reason, before the work."""
    nowhere = '/proc/no_such_folder'
    for argv, needle in (
            (['plot', short_bag, '--out-dir', nowhere], f'cannot write in {nowhere}'),
            (['animate', short_bag, '--out', f'{nowhere}/a.gif'], f'cannot write in {nowhere}'),
            (['simulate', 'nominal', '--duration', '150', '--out', f'{nowhere}/run.npz'],
             f'cannot write in {nowhere}'),
            (['replay', short_bag, '--topics', '/no_such_topic', '/clock'],
             '--topics: /no_such_topic: not in the bag (it has /agent_1/cmd')):
        t0 = time.monotonic()
        res = subprocess.run([str(ROOT / 'scripts' / argv[0]), *map(str, argv[1:])],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 2 and needle in res.stderr, (argv, res.stderr)
        assert 'Traceback' not in res.stderr, argv
        if argv[0] == 'simulate':   # refused at once, not after 150 s of sim
            assert time.monotonic() - t0 < 20, time.monotonic() - t0
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', '--duration', '0.1',
                          '--out', str(tmp_path / 'new' / 'run.npz'), '--quiet'],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and (tmp_path / 'new' / 'run.npz').is_file(), res.stderr


def test_a_sigterm_ends_a_replay_in_a_long_gap_between_messages(procs, short_bag):
    """At --rate 0.0001 the bag's 10 ms gaps last 100 s: a SIGTERM (rclpy's handler shuts the
    context down, it raises nothing) ended the replay only once the gap was slept."""
    child = procs.start('replay', [str(ROOT / 'scripts' / 'replay'), str(short_bag), '--rate',
                                   '0.0001'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ready, _, _ = select.select([child.popen.stdout], [], [], 90)   # its first line, bounded
    first = child.popen.stdout.readline().decode() if ready else ''
    assert 'topics at 0.0001 times the recorded pace' in first, first   # publishers up: plays
    time.sleep(1.0)   # into the first gap
    assert child.alive()
    procs.signal('replay', signal.SIGTERM)
    out = child.popen.communicate(timeout=10)[0].decode()
    assert 'replay: interrupted after' in out, out


# --- the system, attacked -----------------------------------------------------------------------
def _wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.1)


def _pids(run_dir):
    try:
        return json.loads((run_dir / 'pids.json').read_text())
    except (OSError, ValueError):
        return {}


def _sim_time(run_dir):
    from swarmlift_sandbox.runfolder import RunFolder
    return RunFolder(run_dir).status().get('sim_time', 0.0)


def _bag_events(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _, _, _, m in reader.iter_decoded_messages(topics=['/sim/events'])]


def _script(name, *args, run_dir):
    return subprocess.run([str(ROOT / 'scripts' / name), *map(str, args), '--run-dir',
                           str(run_dir)], capture_output=True, text=True, timeout=60)


@pytest.mark.ros
@pytest.mark.slow
def test_bad_requests_and_a_command_flood_never_end_the_mission(procs, tmp_path):
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '25'], run_dir)
    _wait_for(lambda: len(_pids(run_dir)) == 9, 60, 'the processes')
    flood = procs.start('intruder', [sys.executable, str(HELPERS / 'foreign_commands.py'),
                                     '400', '0'], stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT)
    for target in (99, 0):
        res = _script('start_agent', target, run_dir=run_dir)
        assert res.returncode == 2 and f'there is no agent {target}' in res.stderr, res.stderr
    res = _script('start_agent', 3, run_dir=run_dir)
    assert res.returncode == 1 and 'agent_3 is running (pid' in res.stderr, res.stderr
    # a request written by hand, past the script's checks: answered, the mission goes on
    (run_dir / 'requests' / 'start_agent_99').touch()
    _wait_for(lambda: (run_dir / 'requests' / 'start_agent_99.reply').exists(), 10, 'a reply')
    reply = json.loads((run_dir / 'requests' / 'start_agent_99.reply').read_text())
    assert not reply['ok'] and 'no such process' in reply['message']
    assert child.alive()
    flood.popen.communicate(timeout=120)
    out, _ = child.popen.communicate(timeout=600)
    assert child.popen.returncode == 0, out.decode()[-3000:]
    data = json.loads((run_dir / 'summary.json').read_text())
    rejected = data['summary']['commands_rejected']
    # 1200 sent as fast as they go; the command topic keeps the last 10 (KEEP_LAST) for a
    # reader that falls behind, so the sim sees and rejects some of them (10 when the whole
    # flood came before the sim read any)
    assert 1 <= rejected == sum(data['rejected_by_reason'].values()) <= 1200
    # the flood reaches the bag as a few events that count it all, not a message for each
    rejections = [m for m in _bag_events(run_dir / 'run.mcap') if m.kind == 3]
    assert sum(m.count for m in rejections) == rejected
    assert 1 <= len(rejections) <= 10, [(m.header.stamp.sec, m.count) for m in rejections]


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_sim_ends_the_mission_with_its_own_exit_code(procs, tmp_path):
    from swarmlift_bags.bag import is_finished
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '60'], run_dir)
    _wait_for(lambda: len(_pids(run_dir)) == 9, 60, 'the processes')
    time.sleep(4.0)
    os.kill(_pids(run_dir)['sim'], signal.SIGKILL)
    t0 = time.monotonic()
    out, _ = child.popen.communicate(timeout=60)
    text = out.decode()
    assert child.popen.returncode == 4, text[-2000:]
    assert time.monotonic() - t0 < 20
    assert 'the sim died (killed by SIGKILL)' in text and 'no summary' in text
    assert is_finished(run_dir / 'run.mcap')  # the recorder was stopped, its bag finished
    assert f'bag: {run_dir / "run.mcap"}' in text
    assert not (run_dir / 'summary.json').exists()


@pytest.mark.ros
@pytest.mark.slow
def test_a_stopped_sim_calls_nobody_lost_and_sigint_works_when_it_was_ignored(procs, tmp_path):
    """A sim that did not run for 1 s (SIGSTOP: a busy machine at its worst) takes the
    answers that came meanwhile before it calls anyone silent (it called all seven lost in a
    campaign's --verify-distributed on a slow machine); and a launcher started with SIGINT
    ignored (``cmd &`` in a script, a CI step) still stops on SIGINT."""
    run_dir = tmp_path / 'run'
    cmd = f'trap "" INT; exec {ROOT}/scripts/run_mission nominal --no-record --run-dir {run_dir}'
    child = procs.start('launcher', ['bash', '-c', cmd], stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT)
    _wait_for(lambda: _sim_time(run_dir) >= 3.0, 120, 'the mission flying')
    sim = _pids(run_dir)['sim']
    for _ in range(3):   # longer than the loss timeout (0.5 s)
        os.kill(sim, signal.SIGSTOP)
        time.sleep(1.0)
        os.kill(sim, signal.SIGCONT)
        time.sleep(1.0)
    os.kill(child.pid, signal.SIGINT)
    out, _ = child.popen.communicate(timeout=60)
    assert child.popen.returncode == 130 and 'interrupted' in out.decode(), out.decode()[-2000:]
    events = [json.loads(line) for line in (run_dir / 'events.jsonl').read_text().splitlines()]
    assert [e for e in events if e['kind'] in (1, 2)] == [], events


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_recorder_restarts_and_its_bag_is_recovered_and_summarized(procs, tmp_path):
    run_dir = tmp_path / 'run'
    # at most 1.5x real time: the restarted recorder takes seconds to reach the sim, and an
    # uncapped mission at 3.4x completed 2.3 s after its start (a clean clone at e3864ef)
    child = launch(procs, 'launcher', ['nominal', '--duration', '20', '--max-speed', '1.5'],
                   run_dir)
    _wait_for(lambda: _sim_time(run_dir) >= 4.0, 120, 'the mission to fly')
    # by default every process runs under SCHED_OTHER (SCHED_BATCH cuts the pace to a third on
    # a busy machine: --scheduling batch only when asked, tests/test_system.py)
    pids = _pids(run_dir)
    recorder = pids['recorder']
    for pid in (recorder, pids['sim'], pids['agent_3']):
        assert {os.sched_getscheduler(int(tid)) for tid in os.listdir(f'/proc/{pid}/task')} \
            == {os.SCHED_OTHER}
    os.kill(recorder, signal.SIGKILL)
    time.sleep(1.5)
    res = _script('start_agent', 'recorder', run_dir=run_dir)
    assert res.returncode == 0 and 'writing run.1.mcap' in res.stdout, res.stderr
    # the run folder's status says when the new recorder's bag reaches the sim (the chaos
    # test waits on it before its next fault)
    from swarmlift_sandbox.runfolder import RunFolder
    new_pid = int(res.stdout.split('(pid ')[1].split(')')[0])
    folder = RunFolder(run_dir)
    _wait_for(lambda: folder.recorder_reach(new_pid) >= 0, 60,
              'the new recorder to reach the sim')
    assert folder.recorder_reach(new_pid) <= _sim_time(run_dir) + 0.5
    out, _ = child.popen.communicate(timeout=600)
    text = out.decode()
    assert child.popen.returncode == 3, text[-3000:]  # complete, a bag had to be recovered
    assert 'run.mcap was never finished' in text and 'run.recovered.mcap' in text
    assert '--- run summary' in text
    assert f'bag: {run_dir / "run.1.mcap"}' in text  # the restarted recorder's, finished
    # the folder's bag (metadata.yaml) is the first recorder's, recovered, not the successor's
    side = yaml.safe_load((run_dir / 'metadata.yaml').read_text())
    assert side['rosbag2_bagfile_information']['relative_file_paths'] == ['run.recovered.mcap']
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'),
                          str(run_dir / 'run.recovered.mcap')], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'run summary: nominal' in res.stdout


def test_a_recorder_does_not_import_the_compiled_physics():
    """A restarted recorder must reach the sim fast (the Ctrl-C above waits for it): it reads the
    scenario, whose parameters live apart from the numba kernels (some 0.4 s of import)."""
    out = subprocess.run([sys.executable, '-c', 'import sys, swarmlift_bags.recorder; '
                          'print(sorted(m for m in sys.modules if m.split(".")[0] == "numba"))'],
                         capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == '[]', out.stdout[:300]


@pytest.mark.ros
@pytest.mark.slow
def test_a_ctrl_c_waits_for_a_recorder_started_moments_before_to_reach_the_sim(procs,
                                                                               tmp_path):
    """A recorder restarted moments before a Ctrl-C (its imports and discovery take seconds
    on a busy machine) left a bag with nothing of the sim, which scripts/summary refuses (the
    chaos campaign's seed 517); the launcher now waits for it, bounded."""
    from swarmlift_bags.summary import bag_summary
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '120'], run_dir)
    _wait_for(lambda: _sim_time(run_dir) >= 3.0, 120, 'the mission to fly')
    os.kill(_pids(run_dir)['recorder'], signal.SIGKILL)
    time.sleep(1.0)
    res = _script('start_agent', 'recorder', run_dir=run_dir)
    assert res.returncode == 0 and 'writing run.1.mcap' in res.stdout, res.stderr
    child.popen.send_signal(signal.SIGINT)   # as soon as the launcher started it
    out, _ = child.popen.communicate(timeout=120)
    text = out.decode()
    assert child.popen.returncode == 130, text[-3000:]
    assert 'has not reached the sim: waiting up to' in text, text[-3000:]
    assert 'the recorder reached the sim' in text, text[-3000:]
    summary = bag_summary(run_dir / 'run.1.mcap')   # raises on a bag without the sim
    assert summary is not None


@pytest.mark.ros
@pytest.mark.slow
def test_a_slow_payload_rate_does_not_stall_the_recorded_lockstep_run(procs, tmp_path):
    # the recorder paces on /payload/state too: at 1 Hz its bag lags up to 1 s behind the
    # sim, more than the recorder lead of 0.5 s
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--duration', '6', '--payload-rate', '1'],
                   run_dir)
    out, _ = child.popen.communicate(timeout=120)
    assert child.popen.returncode == 0, out.decode()[-3000:]


def _cpu_hogs(procs, count=2):
    """Busy loops started in the test's own session, so the scheduler does not shield the
    mission from them."""
    return [procs.start(f'hog{i}', [sys.executable, '-c', 'while True: pass'])
            for i in range(count)]


@pytest.mark.ros
@pytest.mark.slow
# (Under two CPU hogs a slow recorder lost a few commands while the per-tick writers kept 10
# samples and the sim ran up to 0.5 s ahead of it: 1 in 4 clean-clone runs, 3 and 4 of 501 on
# two topics. They keep 256 since: qos.WRITER_DEPTH.)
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


def test_the_suite_has_a_shared_memory_of_its_own():
    # /dev/shm of the namespace is a tmpfs of its own, in a mount namespace of its own: what a
    # killed process leaves there goes with the namespace
    from swarmlift_sandbox import isolation
    assert isolation.namespaces()['mnt'] != os.environ[isolation.OUTER_MNT]
    mounts = [line.split() for line in pathlib.Path('/proc/self/mountinfo').read_text()
              .splitlines()]
    shm = [m for m in mounts if m[4] == '/dev/shm']
    sep = shm[-1].index('-')  # the last mount on /dev/shm is the one seen
    assert shm[-1][sep + 1:sep + 3] == ['tmpfs', 'swarmlift-shm'], shm


def test_a_hung_shutdown_ends_within_the_exit_deadline():
    # a process whose shutdown hangs where no Python handler runs (a blocking C call) is
    # ended by the deadline, from the kernel
    code = ('import time, ctypes; from swarmlift_ros.process import arm_exit_deadline; '
            'arm_exit_deadline(0.5); ctypes.CDLL(None).sleep(30)')
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, '-c', code], timeout=20,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert res.returncode == -signal.SIGALRM
    assert time.monotonic() - t0 < 5.0


def test_leave_flushes_what_was_said_and_ends_without_the_teardown():
    # process.leave: what was printed and logged gets out, the code is kept, and nothing of the
    # interpreter's teardown runs (where rclpy's nodes, and their participants, would go)
    code = ('import atexit, logging, sys, time; from swarmlift_ros.process import leave; '
            'atexit.register(lambda: (print("teardown ran", flush=True), time.sleep(30))); '
            'logging.basicConfig(stream=sys.stderr); print("said before"); '
            'logging.getLogger("x").warning("logged before"); leave(3)')
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=20, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert res.returncode == 3, res.stderr
    assert res.stdout == 'said before\n' and 'logged before' in res.stderr
    assert time.monotonic() - t0 < 5.0


# a node's main run under an atexit handler that says so: the handler runs only if the process
# ends through the interpreter's teardown, where its DDS participant would be deleted
_UNDER_ATEXIT = ('import atexit, runpy, sys; '
                 'atexit.register(lambda: print("interpreter teardown", flush=True)); '
                 'sys.argv = sys.argv[1:]; '
                 'runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)')


def _ended_by_sigint(argv, ready, timeout=60.0):
    """Run ``python -m argv...`` under _UNDER_ATEXIT until ``ready()`` holds (or its output
    has ``ready``), then SIGINT it: (exit code, its output)."""
    proc = subprocess.Popen([sys.executable, '-c', _UNDER_ATEXIT, *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = []
    try:
        if callable(ready):
            _wait_for(ready, timeout, f'{argv[0]} up')
        else:
            deadline = time.monotonic() + timeout
            while not any(ready in line for line in out):
                line = proc.stdout.readline()
                assert line and time.monotonic() < deadline, f'{argv[0]}: {"".join(out)}'
                out.append(line)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, ''.join(out) + rest


@pytest.mark.ros
def test_the_nodes_end_their_processes_without_deleting_their_participants(tmp_path):
    # Fast DDS's participant deletion can spin for good at the end of a mission (an agent that
    # burned a core for its whole exit deadline and ended -14: process.leave); the agent, the
    # sim (as the launcher and as scripts/sim_node start it) and the recorder end without it
    code, out = _ended_by_sigint(['agent_node.agent_ros', '--ros-args', '-r',
                                  '__ns:=/agent_1'], 'agent 1 up in /agent_1')
    assert code == 0 and 'interpreter teardown' not in out, out
    run_dir = tmp_path / 'run'
    code, out = _ended_by_sigint(['swarmlift_bringup.nodes', 'sim', 'nominal', '--duration',
                                  '1', '--run-dir', str(run_dir)], 'waiting for agents')
    assert code == 130 and 'interpreter teardown' not in out, out
    code, out = _ended_by_sigint(['sim_node.sim_ros', '--ros-args', '--params-file',
                                  str(run_dir / 'sim.yaml')], 'waiting for agents')
    assert code == 130 and 'interpreter teardown' not in out, out
    bag = tmp_path / 'r.mcap'
    code, out = _ended_by_sigint(['swarmlift_bags.recorder', '--out', str(bag),
                                  '--folder-metadata', 'no'], bag.exists)
    assert code == 0 and 'recorder: wrote' in out and 'interpreter teardown' not in out, out


def test_a_child_that_will_not_end_is_killed_after_its_parent_dies():
    # a child that ignores SIGTERM and hangs in C code (as a node stuck in Fast DDS did), under
    # a parent that is SIGKILLed: its guard tells it, then ends it within the deadline
    from conftest import _reap
    hang = ('import signal, ctypes; signal.signal(signal.SIGTERM, signal.SIG_IGN); '
            'signal.signal(signal.SIGINT, signal.SIG_IGN); print("up", flush=True); '
            'ctypes.CDLL(None).sleep(60)')
    parent_code = ('import sys, time; from swarmlift_sandbox.children import ChildProcesses; '
                   'c = ChildProcesses(); '
                   f'ch = c.start("hang", [sys.executable, "-c", {hang!r}], deadline=1.0); '
                   'print(ch.pid, ch.popen.pid, flush=True); time.sleep(60)')
    parent = subprocess.Popen([sys.executable, '-c', parent_code], stdout=subprocess.PIPE,
                              text=True)
    pid, guard_pid = map(int, parent.stdout.readline().split())
    time.sleep(0.5)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    t0 = time.monotonic()

    def alive(p):
        try:
            return pathlib.Path(f'/proc/{p}/stat').read_text().split()[2] != 'Z'
        except OSError:
            return False

    while (alive(pid) or alive(guard_pid)) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
        _reap()
    assert not alive(pid) and not alive(guard_pid), 'the hung child outlived its deadline'
    assert time.monotonic() - t0 < 5.0


def _python_prints(code: str) -> list[str]:
    """The words a fresh Python process running ``code`` prints (its stderr if it fails)."""
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout.split()


@pytest.mark.ros
def test_the_monitor_takes_all_that_waits_not_one_message_a_loop():
    """A launcher that fell behind reads the sim's latest time at its next loop: with one
    message a loop its sim time lagged by the /clock queue, which stamped the hosts test's link
    counters with a stale time."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from swarmlift_bringup.launcher import Monitor
    from swarmlift_ros import qos
    from swarmlift_sandbox import isolation
    isolation.require_isolated('the test')
    monitor = Monitor(lambda line: None, with_clock=True)
    node = rclpy.create_node('clock_source')
    try:
        pub = node.create_publisher(Clock, '/clock', qos.CLOCK)
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() < 1 or monitor._clock_sub.get_publisher_count() < 1:
            assert time.monotonic() < deadline, 'the monitor never matched the clock'
            time.sleep(0.05)
        for tick in range(1, 11):     # the depth of qos.CLOCK
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = tick, 0
            pub.publish(msg)
        deadline = time.monotonic() + 20
        while monitor.sim_time == 0.0:    # the first, once they arrived
            assert time.monotonic() < deadline, 'no /clock came'
            time.sleep(0.5)
            monitor.spin(0.1)
        assert monitor.sim_time == 10.0
    finally:
        node.destroy_node()
        monitor.close()


def test_an_error_out_of_a_call_that_ctrl_c_cut_is_the_interrupt():
    """process.interruptible: after SIGINT or SIGTERM (stop_on_signals), the RuntimeError that
    pybind11 makes of a KeyboardInterrupt inside rclpy's take is the interrupt (the chaos test
    saw a Ctrl-C'd launcher exit 1 with it); before any, an error stays an error."""
    code = (
        'import os, signal\n'
        'from swarmlift_ros import process\n'
        'def boom():\n'
        '    raise RuntimeError("Unable to convert call argument")\n'
        'process.stop_on_signals()\n'
        'assert process.interruptible(lambda: 5) == 5\n'
        'try:\n'
        '    process.interruptible(boom)\n'
        'except RuntimeError:\n'
        '    print("error before")\n'
        'try:\n'
        '    os.kill(os.getpid(), signal.SIGTERM)\n'
        'except KeyboardInterrupt:\n'
        '    print("interrupted")\n'
        'try:\n'
        '    process.interruptible(boom)\n'
        'except KeyboardInterrupt:\n'
        '    print("interrupt after")\n')
    assert _python_prints(code) == ['error', 'before', 'interrupted', 'interrupt', 'after']


def test_a_node_that_crashes_in_c_leaves_its_stacks_in_its_log():
    code = ('import ctypes; from swarmlift_ros.process import dump_stacks_on_signal; '
            'dump_stacks_on_signal(); ctypes.string_at(0)')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=30, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert res.returncode == -signal.SIGSEGV
    assert 'Segmentation fault' in res.stderr and 'most recent call first' in res.stderr, \
        res.stderr


def test_a_process_age_counts_from_its_start():
    from swarmlift_ros.process import age
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'])
    try:
        time.sleep(1.0)
        assert 0.95 <= age(child.pid) < 5.0
        assert age() > age(child.pid)   # this process started first
    finally:
        child.kill()
        child.wait()


def test_set_scheduling_puts_every_thread_of_the_process_under_the_policy():
    """process.set_scheduling: the threads running now and those they start later (as the
    middleware starts its own), and back; a policy it does not know is an error that names
    the known ones. (The sim and agents of a lock-step mission: tests/test_system.py.)"""
    code = (
        'import os, threading\n'
        'from swarmlift_ros import process\n'
        'def policies():\n'
        '    tids = os.listdir("/proc/self/task")\n'
        '    return sorted({os.sched_getscheduler(int(t)) for t in tids})\n'
        'stop = threading.Event()\n'
        'before = threading.Thread(target=stop.wait); before.start()\n'
        'print(process.set_scheduling("batch"))\n'
        'later = threading.Thread(target=stop.wait); later.start()\n'
        'print(policies() == [os.SCHED_BATCH])\n'
        'process.set_scheduling("normal")\n'
        'print(policies() == [os.SCHED_OTHER])\n'
        'stop.set()\n'
        'try:\n'
        '    process.set_scheduling("fifo")\n'
        'except ValueError as exc:\n'
        '    print("refused" if "normal, batch" in str(exc) else exc)\n')
    assert _python_prints(code) == ['2', 'True', 'True', 'refused']


def test_the_sim_refuses_a_scheduling_or_tick_path_it_does_not_know():
    """sim_node's settings name what they accept; the sim's and the process module's lists of
    policies are the same."""
    from sim_node import settings
    from sim_node.sim_ros import PARAMETERS
    from swarmlift_ros import process
    assert settings.SCHEDULING == tuple(process.SCHEDULING)
    values = {name: default for name, (default, _) in PARAMETERS.items()} | {
        'scenario': 'nominal', 'mode': 'lockstep'}
    assert settings.SimSettings.from_values(values).scheduling == 'normal'
    assert settings.SimSettings.from_values(values | {'scheduling': 'batch'}).scheduling == \
        'batch'
    for key, bad, said in (('scheduling', 'fifo', 'normal, batch'),
                           ('tick_path', 'raw', 'fast, typed')):
        with pytest.raises(settings.SettingsError, match=f'{key} must be one of {said}'):
            settings.SimSettings.from_values(values | {key: bad})
