"""The launcher (swarmlift_bringup.launcher): refusals before the start, run folders, start and
kill requests, a killed or stopped sim, Ctrl-C, and its monitor."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers.runs import (
    TRIO,
    TRIO_PROCESSES,
    bag_events,
    read_pids,
    run_script,
    sim_time_of,
    wait_for,
)

from conftest import ROOT, launch

HELPERS = ROOT / 'tests' / 'helpers'


@pytest.mark.parametrize('argv, needle', [
    (['--duration', '0'], '--duration must be a finite number of seconds > 0, got 0.0'),
    (['--duration', '-1'], '--duration must be a finite number of seconds > 0, got -1.0'),
    (['--kill-agent', '9', '1'], '--kill-agent: agent 9 does not exist (1..7)'),
    (['--restart-agent', '1', '-2'], '--restart-agent 1: the time must be >= 0 s, got -2.0'),
    (['--payload-rate', '0'], '--payload-rate must be in (0, 100] Hz'),
    (['--marker-rate', '-1'], '--marker-rate must be 0 (off) or in (0, 100] Hz'),
    (['--max-speed', '0'], '--max-speed must be > 0 (sim s per wall s), got 0.0'),
    (['--max-speed', '2', '--realtime'], '--max-speed paces a lock-step run'),
    (['--hosts', '--discovery', 'peers'], "--discovery peers: the recorder finds none of the "
     "sim's topics; add --no-record"),
    # values that cannot be meant: 1e12 s started, after warning twice of a 245000000000 MB bag
    (['--duration', '1e12'], '--duration must be at most 86400 s (a day of sim time)'),
    (['--recorder-wait', '0'], '--recorder-wait must be a finite number of seconds > 0'),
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


# --- the system, attacked -----------------------------------------------------------------------


@pytest.mark.ros
@pytest.mark.slow
def test_bad_requests_and_a_command_flood_never_end_the_mission(procs, tmp_path):
    run_dir = tmp_path / 'run'
    # paced: the mission must outlive the scripts and the flood below
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '40', '--max-speed', '8'],
                   run_dir)
    wait_for(lambda: len(read_pids(run_dir)) == TRIO_PROCESSES, 60, 'the processes')
    flood = procs.start('intruder', [sys.executable, str(HELPERS / 'foreign_commands.py'),
                                     '400', '0'], stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT)
    for target in (99, 0):
        res = run_script('start_agent', target, run_dir=run_dir)
        assert res.returncode == 2 and f'there is no agent {target}' in res.stderr, res.stderr
    res = run_script('start_agent', 3, run_dir=run_dir)
    assert res.returncode == 1 and 'agent_3 is running (pid' in res.stderr, res.stderr
    # a request written by hand, past the script's checks: answered, the mission goes on
    (run_dir / 'requests' / 'start_agent_99').touch()
    wait_for(lambda: (run_dir / 'requests' / 'start_agent_99.reply').exists(), 10, 'a reply')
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
    rejections = [m for m in bag_events(run_dir / 'run.mcap') if m.kind == 3]
    assert sum(m.count for m in rejections) == rejected
    assert 1 <= len(rejections) <= 10, [(m.header.stamp.sec, m.count) for m in rejections]


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_sim_ends_the_mission_with_its_own_exit_code(procs, tmp_path):
    from swarmlift_bags.bag import is_finished
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '600'], run_dir)
    wait_for(lambda: len(read_pids(run_dir)) == TRIO_PROCESSES, 60, 'the processes')
    time.sleep(4.0)
    os.kill(read_pids(run_dir)['sim'], signal.SIGKILL)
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
def test_an_agent_killed_from_outside_ends_the_run_saying_which_and_how(procs, tmp_path):
    """A SIGKILL no one asked the launcher for (the OOM killer's): the run once ended with
    exit 0 and only "agent 3 lost". Now the launcher names the process, the signal and the
    time, in its output and status.json, and exits 1; a kill scripts/kill_agent makes is a
    loss the mission flies on with (tests/system/test_missions.py)."""
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '600'], run_dir)
    wait_for(lambda: sim_time_of(run_dir) >= 1.0, 120, 'the mission flying')
    pid = read_pids(run_dir)['agent_2']
    os.kill(pid, signal.SIGKILL)
    out, _ = child.popen.communicate(timeout=60)
    text = out.decode()
    assert child.popen.returncode == 1, text[-2000:]
    assert f'agent_2 (pid {pid}) ended: killed by SIGKILL from outside' in text, text[-2000:]
    failed = json.loads((run_dir / 'status.json').read_text())['failed']
    assert failed['name'] == 'agent_2' and failed['pid'] == pid and failed['outside']
    assert failed['how'] == 'killed by SIGKILL' and failed['sim_time'] > 0


@pytest.mark.ros
@pytest.mark.slow
def test_a_stopped_sim_calls_nobody_lost_and_sigint_works_when_it_was_ignored(procs, tmp_path):
    """A sim that did not run for 1 s (SIGSTOP: a busy machine at its worst) takes the
    answers that came meanwhile before it calls anyone silent (else a stall of its own would
    call the whole swarm lost); and a launcher started with SIGINT
    ignored (``cmd &`` in a script, a CI step) still stops on SIGINT."""
    run_dir = tmp_path / 'run'
    cmd = (f'trap "" INT; exec {ROOT}/scripts/run_mission {TRIO} --duration 600 --no-record '
           f'--run-dir {run_dir}')
    child = procs.start('launcher', ['bash', '-c', cmd], stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT)
    wait_for(lambda: sim_time_of(run_dir) >= 3.0, 120, 'the mission flying')
    sim = read_pids(run_dir)['sim']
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
@pytest.mark.alone   # its restarted recorder must reach the sim within RECORDER_CATCHUP
def test_a_ctrl_c_waits_for_a_recorder_started_moments_before_to_reach_the_sim(procs,
                                                                               tmp_path):
    """A recorder restarted moments before a Ctrl-C (its imports and discovery take seconds
    on a busy machine) would leave a bag with nothing of the sim, which scripts/summary
    refuses: the launcher waits for it, bounded."""
    from swarmlift_bags.summary import bag_summary
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '600'], run_dir)
    wait_for(lambda: sim_time_of(run_dir) >= 3.0, 120, 'the mission to fly')
    os.kill(read_pids(run_dir)['recorder'], signal.SIGKILL)
    time.sleep(1.0)
    res = run_script('start_agent', 'recorder', run_dir=run_dir)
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
def test_the_monitor_takes_all_that_waits_not_one_message_a_loop():
    """A launcher that fell behind reads the sim's latest time at its next loop: with one
    message a loop its sim time lagged by the /clock queue, which stamped the hosts test's link
    counters with a stale time."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from swarmlift_bringup.monitor import Monitor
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


def test_the_space_warning_counts_the_bag_rate_measured_with_and_without_zstd(monkeypatch):
    """A mission whose whole bag (launcher.BAG_RATE MB per agent and sim minute) will not fit
    where it goes is warned of; one that fits is not."""
    import argparse

    from swarmlift_bringup import launcher
    from swarmlift_ros.scenarios import load_scenario
    sc = load_scenario('nominal')
    args = argparse.Namespace(record=True, duration=60.0, compress=True, run_dir='/unused')
    need = launcher.BAG_RATE[True] * sc.physics.n * 1e6   # one sim minute
    monkeypatch.setattr(launcher.files, 'free_bytes', lambda path: int(0.9 * need))
    assert 'takes about' in launcher.space_warning(args, sc)
    monkeypatch.setattr(launcher.files, 'free_bytes', lambda path: int(1.1 * need))
    assert launcher.space_warning(args, sc) is None
    args.compress = False   # an uncompressed bag is three times the size
    assert 'takes about' in launcher.space_warning(args, sc)
    args.record = False
    assert launcher.space_warning(args, sc) is None


def test_an_agent_the_scenario_does_not_have_is_refused_by_its_script():
    """scripts/agent_node 99 with n = 7 waited for a state for ever, after a warning."""
    res = subprocess.run([str(ROOT / 'scripts' / 'agent_node'), '99', '--scenario', 'nominal'],
                         capture_output=True, text=True, timeout=120)
    err = res.stderr.strip()
    assert res.returncode == 2 and 'there is no agent 99' in err and '1..7' in err, err
    assert len(err.splitlines()) == 1


def test_the_mission_config_is_the_flags_typed_and_frozen():
    """The supervisor reads one frozen MissionConfig (it read 16 fields of an untyped
    argparse.Namespace); Python builds the same one directly."""
    import dataclasses

    from swarmlift_bringup.config import MissionConfig
    from swarmlift_bringup.launcher import parse_args
    cfg = MissionConfig.from_args(parse_args([
        'nominal', '--duration', '60', '--kill-agent', '3', '20', '--no-record',
        '--recorder-wait', '5', '--max-speed', '2']))
    assert cfg == MissionConfig(duration=60.0, kill_agent=((3, 20.0),), record=False,
                                recorder_wait=5.0, max_speed=2.0, domain_id=cfg.domain_id)
    assert MissionConfig.from_args(parse_args(['nominal'])) == \
        MissionConfig(domain_id=cfg.domain_id)   # the command's defaults are the class's
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.duration = 1.0
