"""How a process of the swarm runs and ends (swarmlift_ros.process, swarmlift_sandbox.children and
guard): bounded exits, stacks on a signal, scheduling, atomic run files, no process left behind."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest


# --- the system, attacked -----------------------------------------------------------------------
def _wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.1)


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
                                  '__ns:=/agent_1', '-p', 'u_g:=40.0'], 'agent 1 up in /agent_1')
    # interrupted, as the sim is (the agent said 0 where the sim said 130)
    assert code == 130 and 'interpreter teardown' not in out, out
    run_dir = tmp_path / 'run'
    code, out = _ended_by_sigint(['swarmlift_bringup.by_hand', 'sim', 'nominal', '--duration',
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
    the known ones. (The sim and agents of a lock-step mission: tests/system/test_missions.py.)"""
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


def test_leftover_process_is_detected():
    # The fixture's own machinery: a detached grandchild is still found as a descendant.
    from conftest import descendants
    p = subprocess.Popen(['sh', '-c', 'sleep 30 & echo $!'], stdout=subprocess.PIPE, text=True)
    grandchild = int(p.stdout.readline())
    p.wait()
    try:
        assert grandchild in descendants()
    finally:
        os.kill(grandchild, 9)
    deadline = time.monotonic() + 5
    while grandchild in descendants() and time.monotonic() < deadline:
        try:
            os.waitpid(grandchild, os.WNOHANG)
        except ChildProcessError:
            pass
        time.sleep(0.02)
    assert grandchild not in descendants()


def test_a_zombie_is_not_running_and_a_command_with_a_paren_is_read():
    from swarmlift_sandbox.children import descendants, running
    # a command name with ') ' in it must not be taken for the end of the stat line's name
    p = subprocess.Popen([sys.executable, '-S', '-c', 'import time; '
                          'open("/proc/self/comm", "w").write("x) Z y"); time.sleep(30)'])
    try:
        deadline = time.monotonic() + 5
        while pathlib.Path(f'/proc/{p.pid}/comm').read_text() != 'x) Z y\n' and \
                time.monotonic() < deadline:
            time.sleep(0.02)
        assert running(p.pid) and p.pid in descendants()
    finally:
        p.kill()
    deadline = time.monotonic() + 5
    while running(p.pid) and time.monotonic() < deadline:   # killed, not yet reaped: a zombie
        time.sleep(0.02)
    assert not running(p.pid) and p.pid not in descendants()
    assert pathlib.Path(f'/proc/{p.pid}').exists()   # the PID is still taken until the wait
    p.wait()
    assert not running(p.pid)


def test_run_files_are_replaced_atomically(tmp_path):
    # pids.json is polled by scripts while the launcher rewrites it: a reader in another
    # process must see a whole file every time (a plain write_text is seen empty or cut).
    from swarmlift.files import write_atomic
    target = tmp_path / 'pids.json'
    big = '{' + ', '.join(f'"agent_{k}": {100000 + k}' for k in range(2000)) + '}'
    write_atomic(target, big)
    reader = subprocess.Popen(
        [sys.executable, '-c',
         'import json, sys, time\n'
         'end = time.monotonic() + 2.0; n = 0\n'
         'while time.monotonic() < end:\n'
         f'    json.loads(open({str(target)!r}).read()); n += 1\n'
         'print(n)\n'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while reader.poll() is None:
        write_atomic(target, big)
    out, err = reader.communicate()
    assert reader.returncode == 0, err
    assert int(out) > 100
    assert [p.name for p in tmp_path.iterdir()] == ['pids.json']
