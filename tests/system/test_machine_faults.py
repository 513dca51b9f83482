"""When the machine fails under a mission: a full or read-only disk, a low open-file limit, a
full /tmp or /dev/shm, the wall clock stepped, and input files that are not what they claim.

The disks are small tmpfs mounted in the suite's own mount namespace (conftest: the harness
runs unshared, as root), unmounted after each test; the wall clock is stepped, and a folder
turned read-only, for one process tree by an LD_PRELOAD shim of ours
(tests/helpers/faultshim.c), never on the machine.
"""

import json
import os
import pathlib
import signal
import struct
import subprocess
import sys
import time

import pytest
from helpers.runs import TRIO

from conftest import ROOT, launch
from swarmlift import files
from swarmlift.exitcodes import ExitCode
from swarmlift_sandbox import isolation

SCRIPTS = ROOT / 'scripts'


def _script(name, *args, timeout=120, **kw):
    return subprocess.run([str(SCRIPTS / name), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **kw)


def _own_mount_namespace() -> bool:
    return isolation.namespaces()['mnt'] != os.environ[isolation.OUTER_MNT]


@pytest.fixture
def small_disk(tmp_path):
    """Make tmpfs folders of a given size; each is unmounted when the test ends."""
    assert _own_mount_namespace(), "mounts only in the suite's own mount namespace"
    mounts = []

    def make(size: str) -> pathlib.Path:
        folder = tmp_path / f'disk{len(mounts)}'
        folder.mkdir()
        subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(folder)],
                       check=True)
        mounts.append(folder)
        return folder

    yield make
    for folder in reversed(mounts):
        subprocess.run(['umount', '-l', str(folder)], check=False)


def fill(folder: pathlib.Path) -> pathlib.Path:
    """Take every free byte of ``folder``'s filesystem in one file, at once; return the file.

    One allocation, not a loop of writes: a loop still writing when a bag's reserve is freed
    (its first write refused) would take the freed space as well, and the bag could not close.
    """
    path = folder / 'filler'
    with open(path, 'wb', buffering=0) as f:
        for _ in range(100):   # another writer's bytes between statvfs and the call: again
            st = os.statvfs(folder)
            try:
                os.posix_fallocate(f.fileno(), os.fstat(f.fileno()).st_size,
                                   max(st.f_bavail * st.f_frsize, 1))
                break
            except OSError as exc:
                assert exc.errno == 28, exc
        else:
            raise AssertionError(f'{folder}: the free space moved under 100 allocations')
    return path


def _wait_sim_time(run_dir: pathlib.Path, t: float, child, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert child.popen.poll() is None, child.popen.stdout.read().decode()[-3000:]
        try:
            if json.loads((run_dir / 'status.json').read_text()).get('sim_time', 0) >= t:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise AssertionError(f'the mission did not reach t = {t} s')


def _left_over(folder: pathlib.Path) -> list[str]:
    """Temporary and reserve files a clean stop must not leave."""
    return sorted(p.name for p in folder.rglob('*')
                  if p.name.endswith(('.tmp', '.reserve')) or '.writable.' in p.name)


def _rosbags_count(bag: pathlib.Path) -> int:
    """Messages an independent reader (rosbags) reads in a finished bag."""
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        return sum(1 for _ in reader.messages())


@pytest.fixture(scope='module')
def fault_shim(tmp_path_factory):
    """The LD_PRELOAD shim of a stepped clock and a read-only disk, built with the compiler
    that setup needs anyway."""
    out = tmp_path_factory.mktemp('shim') / 'faultshim.so'
    subprocess.run(['gcc', '-Wall', '-Werror', '-shared', '-fPIC', '-O2', '-o', str(out),
                    str(ROOT / 'tests' / 'helpers' / 'faultshim.c'), '-ldl'], check=True)
    return out


# --- a full disk --------------------------------------------------------------------------------

@pytest.mark.ros
def test_a_disk_too_small_for_a_short_mission_is_refused_before_anything_starts(small_disk):
    disk = small_disk('3M')
    res = _script('run_mission', 'nominal', '--duration', '30', '--run-dir', disk / 'r')
    assert res.returncode == 2, res.stdout + res.stderr
    line = res.stderr.strip()
    assert len(line.splitlines()) == 1 and 'MB free' in line and 'needs at least 16.8 MB' in line
    assert 'Traceback' not in res.stdout + res.stderr
    assert list(disk.iterdir()) == []   # nothing made


@pytest.mark.ros
@pytest.mark.slow
def test_a_disk_filled_during_the_mission_stops_it_cleanly(procs, small_disk):
    """The disk fills at t = 2 s (another program): the mission stops as on Ctrl-C, with one
    line, exit 5, every file true, and a bag that the independent readers and scripts/summary
    read."""
    disk = small_disk('24M')
    run_dir = disk / 'r'
    child = launch(procs, 'launcher', ['nominal', '--duration', '30', '--max-speed', '2'],
                   run_dir)
    _wait_sim_time(run_dir, 2.0, child)
    filler = fill(disk)
    out, _ = child.popen.communicate(timeout=120)
    text = out.decode()
    assert child.popen.returncode == ExitCode.WRITE_FAILED, text[-3000:]
    assert 'Traceback' not in text
    stops = [ln for ln in text.splitlines() if 'stopping every process' in ln]
    assert len(stops) == 1 and ('free' in stops[0]), text[-3000:]
    for log in run_dir.glob('*.log'):
        assert 'Traceback' not in log.read_text(errors='replace'), log
    assert json.loads((run_dir / 'pids.json').read_text()) == {}
    assert json.loads((run_dir / 'status.json').read_text())['ended'] is True
    assert _left_over(disk) == []
    filler.unlink()   # room for the readers' own temporary files
    bag = run_dir / 'run.mcap'
    from swarmlift_bags.bag import is_finished
    kept = bag if is_finished(bag) else run_dir / 'run.recovered.mcap'
    assert is_finished(kept), text[-3000:]
    assert _rosbags_count(kept) > 1000   # 2 s and more of 7 agents at 100 Hz
    res = _script('summary', kept)
    # stopped at the fault: the summary reads it, and says the mission never ended in it
    assert res.returncode == 6 and 'run summary: nominal' in res.stdout, res.stderr
    assert 'the mission never ended in this bag' in res.stdout, res.stdout


@pytest.mark.ros
@pytest.mark.slow
def test_a_mission_that_fills_its_disk_itself_finishes_its_bag(procs, small_disk):
    """An uncompressed bag fills a 20 MB disk: the launcher (below 1 MB free) or the
    recorder (its reserve spent) stops the mission; the bag is finished from the reserve."""
    disk = small_disk('20M')
    run_dir = disk / 'r'
    child = launch(procs, 'launcher', ['nominal', '--duration', '60', '--no-compress'],
                   run_dir)
    out, _ = child.popen.communicate(timeout=300)
    text = out.decode()
    assert child.popen.returncode == ExitCode.WRITE_FAILED, text[-3000:]
    assert 'Traceback' not in text and 'warning: ' in text   # told at the start it won't fit
    assert json.loads((run_dir / 'pids.json').read_text()) == {}
    assert _left_over(disk) == []
    from swarmlift_bags.bag import is_finished
    assert is_finished(run_dir / 'run.mcap'), text[-3000:]
    assert _rosbags_count(run_dir / 'run.mcap') > 1000


def test_write_atomic_on_a_full_disk_overwrites_in_place_and_leaves_no_tmp(small_disk):
    disk = small_disk('1M')
    path = disk / 'pids.json'
    files.write_atomic(path, json.dumps({'sim': 12345, 'agent_1': 12346}))
    fill(disk)
    files.write_atomic(path, '{}')   # shorter: written over the old one
    assert json.loads(path.read_text()) == {}
    with pytest.raises(OSError) as err:
        files.write_atomic(disk / 'new.json', '{"a": 1}')   # a new file cannot be made
    assert files.disk_fault(err.value)
    assert _left_over(disk) == []


def test_a_bag_whose_disk_fills_is_finished_from_its_reserve(small_disk):
    """The BagWriter's reserve: the write that finds the disk full frees it and goes on, the
    writer is told (fault), and the bag it then finishes reads in full."""
    from swarmlift_bags.bag import BagWriter, is_finished
    disk = small_disk('8M')
    bag = BagWriter(disk / 'b.mcap', overwrite=False, reserve=4 << 20)
    bag.add_topic('/x', 'std_msgs/msg/String', [])
    filler = fill(disk)
    rng = os.urandom   # incompressible: every chunk costs its size
    written = 0
    while bag.fault is None:
        bag.write('/x', rng(1000), written, written)
        written += 1
        assert written < 100_000
    assert 'cannot write' in bag.fault and 'free' in bag.fault
    bag.finish()
    assert is_finished(disk / 'b.mcap') and not (disk / '.b.mcap.reserve').exists()
    from mcap.reader import make_reader
    with open(disk / 'b.mcap', 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == written
    filler.unlink()


@pytest.mark.ros
@pytest.mark.slow
def test_a_disk_filled_as_the_mission_ends_leaves_no_half_written_record(procs, small_disk):
    """Filled just before the last tick: whoever meets it first (the launcher's watch, or
    the sim writing trajectory.npz and summary.json) stops cleanly with exit 5, and what the
    sim could not write whole is not there at all."""
    disk = small_disk('24M')
    run_dir = disk / 'r'
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '3', '--no-record',
                                       '--max-speed', '1'], run_dir)
    _wait_sim_time(run_dir, 2.5, child)
    fill(disk)
    out, _ = child.popen.communicate(timeout=120)
    text = out.decode()
    assert child.popen.returncode == ExitCode.WRITE_FAILED, text[-3000:]
    assert 'Traceback' not in text + (run_dir / 'sim.log').read_text()
    assert json.loads((run_dir / 'pids.json').read_text()) == {}
    if (run_dir / 'trajectory.npz').exists():
        import numpy as np
        assert len(np.load(run_dir / 'trajectory.npz')['t']) > 0
    if (run_dir / 'summary.json').exists():
        json.loads((run_dir / 'summary.json').read_text())
    assert _left_over(disk) == []


def test_a_campaign_journal_on_a_full_disk_stops_with_its_rows_kept(small_disk):
    from swarmlift_experiments.campaign import Journal
    disk = small_disk('256k')
    journal = Journal(disk)
    with open(journal.path, 'ab', buffering=0) as f:
        assert journal.add(f, {'index': 0, 'success': True})
        fill(disk)
        assert not journal.add(f, {'index': 1, 'success': True, 'pad': 'x' * 8192})
    assert 'cannot write' in journal.fault and 'rows.jsonl' in journal.fault
    assert list(journal.done()) == [0]   # what was written is kept; a cut line is skipped


def test_a_copy_that_would_not_fit_is_not_begun(small_disk, tmp_path):
    disk = small_disk('1M')
    big = tmp_path / 'big.mcap'
    big.write_bytes(b'\0' * (2 << 20))
    assert 'the copy needs up to' in files.copy_room(big, disk)
    assert files.copy_room(big, tmp_path) is None   # the root disk has room


@pytest.mark.ros
def test_the_space_warning_is_said_once_and_the_first_progress_line_has_no_nan(procs,
                                                                             small_disk):
    """The launcher re-executes itself into its namespace: its warning came twice. Its first
    progress line, before the sim's first status, said "payload error nan m"."""
    disk = small_disk('20M')
    child = launch(procs, 'launcher', ['nominal', '--duration', '86400', '--max-speed', '1'],
                   disk / 'r')
    lines = []
    deadline = time.monotonic() + 120
    while not any('payload error' in ln for ln in lines):
        assert time.monotonic() < deadline, lines
        lines.append(child.popen.stdout.readline().decode())
    os.kill(child.pid, signal.SIGINT)
    lines += child.popen.communicate(timeout=120)[0].decode().splitlines()
    assert sum('run_mission: warning:' in ln for ln in lines) == 1, lines
    first = next(ln for ln in lines if 'payload error' in ln)
    assert 'nan' not in first, first


def test_outputs_on_a_full_disk_are_one_line_exit_5_and_leave_no_partial_file(small_disk,
                                                                               tmp_path):
    """scripts/simulate --out and scripts/plot write through the atomic writes: on a full disk
    one line and exit 5, and nothing of the file left (simulate left a 0-byte .npz and three
    chained tracebacks)."""
    good = tmp_path / 'run.npz'
    res = _script('simulate', 'nominal', '--duration', '0.3', '--quiet', '--out', good)
    assert res.returncode == 0 and good.stat().st_size > 1000, res.stderr
    disk = small_disk('1m')
    fill(disk)
    res = _script('simulate', 'nominal', '--duration', '0.3', '--quiet', '--out',
                  disk / 'run.npz')
    err = res.stderr.strip()
    assert res.returncode == 5 and len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert sorted(p.name for p in disk.iterdir()) == ['filler']
    res = _script('plot', good, '--out-dir', disk / 'plots')
    err = res.stderr.strip()
    assert res.returncode == 5 and len(err.splitlines()) == 1 and 'Traceback' not in err, err
    assert not list((disk / 'plots').iterdir())


def test_plot_refuses_a_file_that_is_no_trajectory_in_one_line(tmp_path):
    """An empty, a truncated, a text and a foreign .npz: one line each, exit 2 (a text file was
    called "pickled (object) data", the others gave tracebacks)."""
    import numpy as np
    good = tmp_path / 'run.npz'
    assert _script('simulate', 'nominal', '--duration', '0.3', '--quiet', '--out',
                   good).returncode == 0
    cases = {'empty.npz': (b'', 'an empty file'),
             'cut.npz': (good.read_bytes()[:good.stat().st_size // 2], 'damaged or truncated'),
             'text.npz': (b'not an archive\n', 'no zip archive')}
    for name, (data, _) in cases.items():
        (tmp_path / name).write_bytes(data)
    np.savez(tmp_path / 'other.npz', x=np.zeros(3))
    cases['other.npz'] = (None, 'a .npz without')
    for name, (_, needle) in cases.items():
        res = _script('plot', tmp_path / name, '--out-dir', tmp_path / 'out')
        err = res.stderr.strip()
        assert res.returncode == 2 and needle in err, (name, err)
        assert len(err.splitlines()) == 1 and 'Traceback' not in err and 'pickle' not in err


# --- a read-only disk, the open-file limit, full /tmp and /dev/shm ----------------------------

@pytest.mark.ros
@pytest.mark.slow
def test_a_run_folder_that_becomes_read_only_stops_the_mission(procs, tmp_path, fault_shim):
    """The run folder turns read-only at t = 2 s for every process of the mission (the
    shim's EROFS, as after the kernel remounted its disk read-only): the mission stops with
    exit 5 and one line, and the bag, cut at its last chunk, is recovered once it can be."""
    run_dir = tmp_path / 'r'
    shared = tmp_path / 'shim'
    shared.write_bytes(struct.pack('<qq', 0, 0))
    env = {'LD_PRELOAD': str(fault_shim), 'FAULTSHIM_FILE': str(shared),
           'FAULTSHIM_READONLY': str(run_dir)}
    child = procs.start('launcher', [str(SCRIPTS / 'run_mission'), 'nominal', '--duration',
                                     '30', '--max-speed', '2', '--run-dir', str(run_dir)],
                        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    _wait_sim_time(run_dir, 2.0, child)
    with open(shared, 'r+b') as f:
        f.write(struct.pack('<qq', 0, 1))
    out, _ = child.popen.communicate(timeout=120)
    text = out.decode()
    assert child.popen.returncode == ExitCode.WRITE_FAILED, text[-3000:]
    assert 'Traceback' not in text and 'Read-only file system' in text, text[-3000:]
    # pids.json could not be cleared; the scripts that read it check the launcher instead
    assert json.loads((run_dir / 'pids.json').read_text()) != {}
    res = _script('kill_agent', '1', '--run-dir', run_dir)
    assert res.returncode == 2 and 'no running mission' in res.stderr, res.stderr
    from swarmlift_bags.bag import is_finished
    bag = run_dir / 'run.mcap'
    assert not is_finished(bag) and f'scripts/recover {bag} OUT' in text, text[-3000:]
    res = _script('recover', bag)   # this process's disk is writable
    assert res.returncode == 0, res.stderr
    assert _rosbags_count(run_dir / 'run.recovered.mcap') > 1000


@pytest.mark.ros
def test_an_open_file_limit_too_low_is_refused_and_a_low_soft_one_raised():
    res = subprocess.run(['prlimit', '--nofile=32:32', str(SCRIPTS / 'run_mission'), 'nominal',
                          '--duration', '1'], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and 'ulimit -n' in res.stderr and 'Traceback' not in \
        res.stderr, res.stderr
    code = ('import resource; from swarmlift import files; '
            'assert files.open_files_problem() is None; '
            'print(resource.getrlimit(resource.RLIMIT_NOFILE)[0])')
    res = subprocess.run(['prlimit', '--nofile=16:4096', sys.executable, '-c', code],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and int(res.stdout) == files.OPEN_FILES, res.stderr


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('where', ['TMPDIR', '/dev/shm'])
def test_a_full_tmp_or_dev_shm_at_the_start_does_not_stop_a_mission(tmp_path, small_disk,
                                                                    where):
    """The launcher started as from a shell (it isolates itself) on a machine whose temporary
    folder or /dev/shm is full: the Fast DDS profile goes to tempfile's next folder, and the
    mission's namespace has a /dev/shm of its own (it uses none: loopback UDP only)."""
    full = small_disk('64k')
    fill(full)
    env = {k: v for k, v in os.environ.items() if k != isolation.MARK}
    argv = [str(SCRIPTS / 'run_mission'), str(TRIO), '--duration', '2', '--no-record',
            '--quiet', '--run-dir', str(tmp_path / 'r')]
    if where == 'TMPDIR':
        env['TMPDIR'] = str(full)
    else:   # over /dev/shm in a mount namespace of the test's own
        argv = ['unshare', '--mount', '--propagation', 'private', 'sh', '-c',
                f'mount --bind {full} /dev/shm && exec "$@"', 'sh', *argv]
    res = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    data = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert data['summary']['agents_lost'] == 0


def test_no_temporary_folder_with_room_for_the_profile_is_one_line(tmp_path, monkeypatch):
    from swarmlift_sandbox.isolation import IsolationError, fastdds_profile
    monkeypatch.setattr(isolation, '_profiles_folder', lambda: str(tmp_path / 'f' / 'x'))
    (tmp_path / 'f').write_text('a file where the folder would go')
    with pytest.raises(IsolationError) as err:
        fastdds_profile(42)
    assert 'set TMPDIR' in str(err.value) and '\n' not in str(err.value)


# --- the wall clock stepped ------------------------------------------------------------------


def test_the_fault_shim_steps_the_wall_clock_and_not_the_monotonic_one(fault_shim, tmp_path):
    offset = tmp_path / 'offset'
    offset.write_bytes(struct.pack('<qq', -3600 * 10**9, 0))
    code = 'import time; print(time.time(), time.monotonic())'
    env = dict(os.environ, LD_PRELOAD=str(fault_shim), FAULTSHIM_FILE=str(offset))
    shifted = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                             text=True, check=True).stdout.split()
    plain = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                           check=True).stdout.split()
    assert abs(float(plain[0]) - float(shifted[0]) - 3600) < 5
    assert abs(float(plain[1]) - float(shifted[1])) < 5


@pytest.mark.ros
@pytest.mark.alone   # it times the pace
@pytest.mark.parametrize('mode', ['--realtime', '--max-speed'])
def test_wall_clock_steps_change_neither_pace_nor_loss_detection(procs, tmp_path, fault_shim,
                                                                  mode):
    """The wall clock of every process of the mission goes back an hour at t = 2 s and on two
    hours at t = 4 s: the sim paces and detects losses on the monotonic clock, so the run
    keeps its pace, nobody is lost, and the lock-step trajectory is the in-process one."""
    offset = tmp_path / 'offset'
    offset.write_bytes(struct.pack('<qq', 0, 0))
    run_dir = tmp_path / 'r'
    args = [str(TRIO), '--duration', '8', '--no-record', mode, *(['1'] if mode ==
                                                                  '--max-speed' else [])]
    env = {'LD_PRELOAD': str(fault_shim), 'FAULTSHIM_FILE': str(offset)}
    child = procs.start('launcher', [str(SCRIPTS / 'run_mission'), *args, '--run-dir',
                                     str(run_dir)], env=env, stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT)
    _wait_sim_time(run_dir, 2.0, child)
    with open(offset, 'r+b') as f:
        f.write(struct.pack('<q', -3600 * 10**9))
    _wait_sim_time(run_dir, 4.0, child)
    with open(offset, 'r+b') as f:
        f.write(struct.pack('<q', 3600 * 10**9))
    out, _ = child.popen.communicate(timeout=120)
    assert child.popen.returncode == 0, out.decode()[-3000:]
    data = json.loads((run_dir / 'summary.json').read_text())
    assert data['summary']['agents_lost'] == 0 and [e for e in data['events']
                                                    if e['kind'] == 1] == []
    assert 0.8 <= data['summary']['real_time_factor'] <= 1.1, data['summary']
    if mode == '--max-speed':
        import numpy as np

        from swarmlift import inprocess, scenario
        ref = inprocess.run(scenario.load(TRIO), duration=8.0).traj
        dist = np.load(run_dir / 'trajectory.npz')
        for key in ('r_P', 'R', 'r_a', 'tensions'):
            assert np.array_equal(dist[key], ref[key]), key


# --- input files -------------------------------------------------------------------------------

def _bad_inputs(tmp_path) -> dict[str, tuple[pathlib.Path, str]]:
    """name: (file, what its one-line error must say)."""
    latin1 = tmp_path / 'latin1.yaml'
    latin1.write_bytes(b'extends: nominal\n# caf\xe9\n')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('extends: nominal\nphysics: {n: [\n')
    folder = tmp_path / 'folder.yaml'
    folder.mkdir()
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    big = tmp_path / 'big.yaml'
    big.write_bytes(b'#' * (files.MAX_INPUT + 1))
    loop = tmp_path / 'loop.yaml'   # it was "no such file"
    loop.symlink_to(tmp_path / 'loop2.yaml')
    (tmp_path / 'loop2.yaml').symlink_to(loop)
    return {'not UTF-8': (latin1, 'line 2, column 6: byte 0xe9 is not UTF-8'),
            'YAML error': (broken, 'line 3, column 1: not valid YAML'),
            'a folder': (folder, 'a folder, not a'),
            'a FIFO': (fifo, 'not a regular file'),
            'too large': (big, 'bytes, more than a'),
            'a symlink loop': (loop, 'a loop of symbolic links')}


COMMANDS = {
    'run_mission': ['run_mission', '{f}'],
    'sim_node': ['sim_node', '{f}'],
    'agent_node --scenario': ['agent_node', '1', '--scenario', '{f}'],
    'agent_node --params-file': ['agent_node', '1', '--params-file', '{f}'],
    'simulate': ['simulate', '{f}', '--duration', '0.1'],
    'campaign': ['campaign', '{f}'],
}


@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_every_script_refuses_an_unreadable_input_file_in_one_line(tmp_path, command):
    for kind, (path, needle) in _bad_inputs(tmp_path).items():
        argv = [a.replace('{f}', str(path)) for a in COMMANDS[command]]
        res = _script(*argv, timeout=120)
        err = res.stderr.strip()
        assert res.returncode == 2, (kind, res.stdout[-1000:], err)
        assert 'Traceback' not in err and str(path) in err and needle in err, (kind, err)
        assert len(err.splitlines()) == 1, (kind, err)


def test_a_key_file_that_is_a_folder_or_not_utf8_is_one_line(tmp_path):
    from swarmlift_sandbox import auth
    bad = tmp_path / 'key'
    bad.write_bytes(b'\xff' * 40)
    bad.chmod(0o600)
    for path, needle in ((tmp_path, 'a folder, not a key file'),
                         (bad, 'is not UTF-8')):
        with pytest.raises(auth.AuthError) as err:
            auth.read_secret(path)
        assert needle in str(err.value) and '\n' not in str(err.value)


@pytest.mark.parametrize('script', ['summary', 'recover', 'replay', 'plot'])
def test_bag_scripts_take_a_run_folder_and_name_a_folder_without_a_bag(short_bag, tmp_path,
                                                                       script):
    empty = tmp_path / 'empty'
    empty.mkdir()
    res = _script(script, empty)
    assert res.returncode == 2 and 'a folder with no bag in it' in res.stderr, res.stderr
    assert 'no such bag' not in res.stderr
    if script == 'summary':   # the run folder stands for its bag, as a bag folder for ros2 bag
        res = _script('summary', short_bag.parent)
        assert res.returncode == 0 and 'run summary: nominal' in res.stdout, res.stderr
