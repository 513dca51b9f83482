"""The suite's tiers: what each phase of ``scripts/test`` selects, and in which order."""

import json
import os
import pathlib
import subprocess
import sys

from conftest import OWN_NETWORK_HOME, own_network_mark

ROOT = pathlib.Path(__file__).resolve().parents[2]

PROBE = """
import json

def pytest_collection_finish(session):
    print('ITEMS ' + json.dumps([[item.nodeid, sorted(m.name for m in item.iter_markers())]
                                 for item in session.items]))
"""


def collected(tmp_path):
    """Return ``[nodeid, marks]`` of every test of the suite, in the order pytest runs them."""
    (tmp_path / 'tiers_probe.py').write_text(PROBE)
    env = dict(os.environ, PYTHONPATH=f'{tmp_path}{os.pathsep}{os.environ.get("PYTHONPATH", "")}')
    res = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q', '-s',
                          '-p', 'tiers_probe'], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=300)
    line = next((x for x in res.stdout.splitlines() if x.startswith('ITEMS ')), None)
    assert res.returncode == 0 and line is not None, res.stdout[-2000:] + res.stderr[-2000:]
    return json.loads(line[len('ITEMS '):])


def test_a_long_or_alone_test_is_slow_and_the_long_ones_start_their_phase(tmp_path):
    """A test marked long or alone is slow and none is both; and the slow phase on two
    workers (``-m 'slow and not alone'``: a selection keeps the collection's order) hands out
    its long tests before any other, whatever their files' order."""
    everything = [(nodeid, set(marks)) for nodeid, marks in collected(tmp_path)]
    assert len(everything) > 300
    long_ = [nodeid for nodeid, marks in everything if 'long' in marks]
    alone = [nodeid for nodeid, marks in everything if 'alone' in marks]
    assert long_ and alone and not set(long_) & set(alone)
    assert all('slow' in marks for _, marks in everything if {'long', 'alone'} & marks)
    slow_phase = [nodeid for nodeid, marks in everything if 'slow' in marks and
                  'alone' not in marks]
    assert slow_phase[:len(long_)] == long_, slow_phase[:len(long_)]
    # and that order is the sort's: by files alone a long test would come after another one
    rest = slow_phase[len(long_):]
    assert min(t.split('::')[0] for t in rest) < max(t.split('::')[0] for t in long_)


def test_a_session_removes_the_network_folder_it_made_and_no_other(tmp_path):
    """A pytest session that made its own network folder (no developer's network given)
    removes it at its end (every run of the suite left one in the temporary folder); a session
    started by another one (a test's own pytest run) leaves the outer session's folder."""
    from swarmlift_sandbox import isolation
    # a session of its own: not an xdist worker's, nor the running suite's folders to remove
    env = {k: v for k, v in os.environ.items() if not k.startswith('PYTEST_XDIST_') and k not in
           (isolation.NETWORK_HOME, OWN_NETWORK_HOME, 'SWARMLIFT_TEST_TMP')}
    env['TMPDIR'] = str(tmp_path)
    outer = tmp_path / 'outer-session-network'
    outer.mkdir()

    def session(**extra):
        res = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                              'tests/core/test_scenario.py', '-k', 'extends'], cwd=ROOT,
                             env={**env, **extra}, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0 and 'passed' in res.stdout, \
            res.stdout[-2000:] + res.stderr[-2000:]

    session()
    assert not list(tmp_path.glob('swarmlift-test-rosnet-*')), sorted(tmp_path.iterdir())
    # what a test's own pytest run inherits from the session that made the folder (this one)
    session(**{isolation.NETWORK_HOME: str(outer),
               OWN_NETWORK_HOME: own_network_mark(os.getpid(), str(outer))})
    assert outer.is_dir()
