"""Test harness: the whole suite runs inside a loopback-only network namespace.

On import, if this pytest process is not isolated, it re-executes itself through
``swarmlift_sandbox.isolation`` (unshare --net, lo up, Fast DDS on loopback UDP, a domain id of its
own). It also becomes a child subreaper, so every process a test starts, and
every grandchild, stays findable; a fixture fails a test that leaves one behind.
"""

import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import pytest

from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import descendants
from swarmlift_sandbox.children import reap as _reap
from swarmlift_sandbox.prctl import become_subreaper

ROOT = pathlib.Path(__file__).resolve().parents[1]
OWN_NETWORK_HOME = 'SWARMLIFT_TEST_OWN_ROSNET'   # the network folder the session made


def own_network_mark(pid: int, home: str) -> str:
    """Return what OWN_NETWORK_HOME holds for the network folder ``home`` made by ``pid``."""
    return f'{pid}:{home}'   # the exec into the namespace keeps the PID


def pytest_configure(config):
    # a network a developer has up (scripts/rosnet) is not the suite's: scripts the tests start
    # outside the suite's namespace look for one in a folder of the suite's own
    if not isolation.is_isolated() or isolation.NETWORK_HOME not in os.environ:
        home = tempfile.mkdtemp(prefix='swarmlift-test-rosnet-')
        os.environ[isolation.NETWORK_HOME] = home
        os.environ[OWN_NETWORK_HOME] = own_network_mark(os.getpid(), home)
    if not isolation.is_isolated():
        # Give the real stdout/stderr back before the exec, else the output is lost.
        capman = config.pluginmanager.getplugin('capturemanager')
        if capman is not None:
            capman.stop_global_capturing()
        isolation.ensure_isolated(shared=False)
    become_subreaper()
    _isolate_workers(config)


def _isolate_workers(config) -> None:
    """Start every pytest-xdist worker (``-n N``) in a network namespace of its own."""
    tx = getattr(config.option, 'tx', None)
    if not tx or 'PYTEST_XDIST_WORKER' in os.environ:
        return
    wrapper = ROOT / 'tests' / 'helpers' / 'isolated_python'
    config.option.tx = [f'popen//python={wrapper}' if spec == 'popen' else spec for spec in tx]
    os.environ['SWARMLIFT_TEST_TMP'] = tempfile.mkdtemp(prefix='swarmlift-test-tmp-')


def pytest_unconfigure(config):
    if 'PYTEST_XDIST_WORKER' in os.environ:
        return
    if 'SWARMLIFT_TEST_TMP' in os.environ:
        shutil.rmtree(os.environ.pop('SWARMLIFT_TEST_TMP'), ignore_errors=True)
    # the network folder this session made: not a developer's, nor that of a session that
    # started this one (a test's own pytest run inherits its environment)
    home = os.environ.get(isolation.NETWORK_HOME)
    if home and os.environ.get(OWN_NETWORK_HOME) == own_network_mark(os.getpid(), home):
        shutil.rmtree(home, ignore_errors=True)


# what several tests read and one worker makes once: the bags of two missions, the paper's runs
SHARED = ('short_bag', 'case1_bag', 'paper_runs')


@pytest.hookimpl(tryfirst=True)   # before -m deselects by the marks
def pytest_collection_modifyitems(config, items):
    # a test that reads a shared run is slow, whatever its own marks: the fast tier is the
    # pure and single-node tests, and its workers would each make the run again
    for item in items:
        if item.get_closest_marker('alone') or item.get_closest_marker('long'):
            item.add_marker(pytest.mark.slow)   # alone: the slow tests' last phase
        for name in SHARED:
            if name in getattr(item, 'fixturenames', ()):
                item.add_marker(pytest.mark.slow)
                item.add_marker(pytest.mark.xdist_group(name))   # one worker makes it once
    # the long tests first (a stable sort: the rest keep their order), so that two workers
    # end together rather than one flying a long test while the other has nothing left
    items.sort(key=lambda item: item.get_closest_marker('long') is None)


@pytest.fixture(autouse=True)
def no_process_left_behind():
    """Every process a test starts must be gone when it ends (checked by PID)."""
    before = descendants()
    yield
    deadline = time.monotonic() + 3.0
    left = descendants() - before
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        _reap()
        left = descendants() - before
    for pid in left:  # our own descendants only: clean up, then fail
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _reap()
    assert not left, f'processes left behind by the test: {sorted(left)}'


@pytest.fixture
def procs():
    from swarmlift_sandbox.children import ChildProcesses
    group = ChildProcesses()
    yield group
    group.stop_all()


@pytest.fixture
def ros_context():
    """An rclpy Context of the test's own (in this isolated process)."""
    import rclpy
    isolation.require_isolated('the test')
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def launch(procs, name, args, run_dir):
    """Start scripts/run_mission (the user's command) as a child of the test."""
    return procs.start(name, [str(ROOT / 'scripts' / 'run_mission'), *args, '--run-dir',
                              str(run_dir), '--progress-every', '10'],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def finish(child, timeout):
    out, _ = child.popen.communicate(timeout=timeout)
    text = out.decode()
    assert child.popen.returncode == 0, text[-3000:]
    return text


def agent_ticks(bag) -> dict[str, list[int]]:
    """The tick of every /agent_* message of a bag, per topic, in the bag's log-time order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    ticks: dict[str, list[int]] = {}
    with open(bag, 'rb') as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            if ch.topic.startswith('/agent_'):
                ticks.setdefault(ch.topic, []).append(m.tick)
    return ticks


CASE1_BAG_S = 45.0   # sim s of the recorded case 1 run the bag tests share (obstacle passed)


@pytest.fixture(scope='session')
def short_bag(tmp_path_factory):
    """The bag of a 4 s nominal mission (made once)."""
    from swarmlift_sandbox.children import ChildProcesses
    run_dir = tmp_path_factory.mktemp('short') / 'run'
    with ChildProcesses() as group:
        finish(launch(group, 'launcher', ['nominal', '--duration', '4'], run_dir), 300)
    return run_dir / 'run.mcap'


@pytest.fixture(scope='session')
def case1_bag(tmp_path_factory):
    """A recorded case 1 run of CASE1_BAG_S (of the scenario's 150: the suite's time; the
    paper's bands at 150 s are checked in-process in tests/core/test_paper_cases.py), with a
    foreign publisher injecting bad commands on /agent_2/cmd from 5 s on, the obstacle passed
    by then. Returns the run folder and what the launcher printed."""
    from swarmlift_sandbox.children import ChildProcesses
    run_dir = tmp_path_factory.mktemp('case1') / 'run'
    with ChildProcesses() as group:
        child = launch(group, 'launcher', ['case1_obstacle', '--duration', str(CASE1_BAG_S)],
                       run_dir)
        intruder = group.start('intruder', [sys.executable,
                                            str(ROOT / 'tests/helpers/foreign_commands.py'),
                                            '5'],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        out = finish(child, 900)
        intruder.popen.communicate(timeout=60)
    return run_dir, out
