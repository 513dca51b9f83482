"""The Python front door (swarmlift_api): load with changed keys, simulate, read a bag or an
.npz into the same object, plot it; and the example runs."""

import subprocess
import sys

import numpy as np
import pytest

import swarmlift_api as sl
from conftest import ROOT
from swarmlift import inprocess
from swarmlift.scenario import ScenarioError


def measured(summary) -> dict:
    """The summary's numbers of the flight (not the wall clock's pace), NaN as a string."""
    return {k: repr(v) for k, v in summary.as_dict().items() if k != 'real_time_factor'}


def test_load_changes_dotted_keys_and_refuses_what_a_file_would():
    sc = sl.load('nominal', {'physics.n': 5, 'mission.azimuth_deg': -30.0})
    assert sc.physics.n == 5 and sc.mission.azimuth == pytest.approx(np.radians(-30.0))
    assert sl.load('nominal').physics.n == 7   # the shipped one is unchanged
    with pytest.raises(ScenarioError, match='physics.m_P'):
        sl.load('nominal', {'physics.m_P': -1.0})


def test_simulate_is_the_in_process_run_and_its_arrays_have_the_documented_shapes(tmp_path):
    sc = sl.load('nominal', {'physics.n': 5})
    run = sl.simulate(sc, duration=3.0)
    ref = inprocess.run(sc, 3.0)
    assert measured(run.summary) == measured(ref.summary)
    n = len(run.t)
    assert run.payload_position.shape == (n, 3) and run.payload_rotation.shape == (n, 3, 3)
    assert run.agent_positions.shape == (n, 5, 3) and run.tensions.shape == (n, 5)
    assert run.lost.shape == (n, 5) and run.t[-1] == pytest.approx(3.0)
    again = sl.read(run.save(tmp_path / 'r.npz'), sc)
    assert measured(again.summary) == measured(run.summary)
    np.testing.assert_array_equal(again.payload_position, run.payload_position)
    figures = run.plot(tmp_path / 'fig')
    assert figures and all(p.read_bytes()[:4] == b'\x89PNG' for p in figures)


@pytest.mark.ros
@pytest.mark.slow
def test_read_gives_a_bag_the_shape_of_a_simulated_run(short_bag):
    from swarmlift_bags.summary import bag_summary
    run = sl.read(short_bag.parent)   # the run folder
    assert measured(run.summary) == measured(bag_summary(short_bag))
    assert run.scenario.name == 'nominal' and run.agent_positions.shape[1:] == (7, 3)
    ref = sl.simulate('nominal', duration=4.0)
    np.testing.assert_allclose(run.payload_position, ref.payload_position, atol=1e-9)
    assert run.mission.title == ref.mission.title == 'nominal'
    np.testing.assert_array_equal(run.mission.goal, ref.mission.goal)
    with pytest.raises(ValueError, match='carries its own scenario'):
        sl.read(short_bag, 'nominal')   # a scenario given for a bag was ignored


# what a venv of one's own holds of ROS and figures: nothing (a Python-only researcher's)
_NO_ROS = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in ('rclpy', 'payload_msgs', 'ament_index_python', 'matplotlib',
                                  'rosidl_runtime_py', 'mcap_ros2'):
            raise ImportError(f'{name}: not in this venv')
sys.meta_path.insert(0, Block())
import swarmlift_api as sl
run = sl.simulate(sl.load('case1_obstacle', {'mission.azimuth_deg': -45.0}), duration=0.5)
print('error', run.summary.final_position_error, run.mission.title, len(run.t))
"""


@pytest.mark.slow
def test_the_core_and_the_api_install_into_a_venv_of_their_own(tmp_path):
    """docs/python-api.md's install: the core and the API pip-installed into a new venv, then
    load and simulate with no ROS importable and nothing sourced (they needed a built, sourced
    workspace: the API imported matplotlib and payload_msgs at import). The suite has no
    network: the new venv takes numpy, scipy, numba and PyYAML from the project's venv (a .pth
    file; ROS is blocked from it), and this venv's pip builds the three packages."""
    import os
    import pathlib
    import shutil
    venv = tmp_path / 'venv'
    subprocess.run([_base_python(), '-m', 'venv', '--without-pip', str(venv)], check=True,
                   timeout=120)
    # copies: pip builds a local folder in place, and leaves build/ and *.egg-info there
    sources = [shutil.copytree(ROOT / pkg, tmp_path / 'src' / pkg, ignore=shutil.ignore_patterns(
        'build', '*.egg-info', '__pycache__')) for pkg in ('swarmlift', 'swarmlift_ros',
                                                           'swarmlift_api')]
    pip = subprocess.run([sys.executable, '-m', 'pip', 'install', '-q', '--no-deps',
                          '--no-build-isolation', '--no-index', '--prefix', str(venv),
                          *map(str, sources)], capture_output=True, text=True,
                         timeout=600, cwd=tmp_path)
    assert pip.returncode == 0, pip.stdout[-2000:] + pip.stderr[-2000:]
    site = next(venv.glob('lib/python3*/site-packages'))
    ours = next(pathlib.Path(sys.prefix).glob('lib/python3*/site-packages'))
    (site / 'third_party.pth').write_text(f'{ours}\n')
    env = {'PATH': '/usr/bin:/bin', 'HOME': os.environ['HOME']}   # nothing of ROS
    res = subprocess.run([str(venv / 'bin' / 'python'), '-c', _NO_ROS], capture_output=True,
                         text=True, timeout=300, env=env, cwd=tmp_path)
    assert res.returncode == 0 and 'case1_obstacle 6' in res.stdout, res.stdout + res.stderr
    assert (venv / 'share' / 'swarmlift' / 'scenarios' / 'nominal.yaml').is_file()


def _base_python() -> str:
    """Return the interpreter the project's venv was made from (no ROS wheels in it)."""
    import pathlib
    cfg = (pathlib.Path(sys.prefix) / 'pyvenv.cfg').read_text()
    home = next(ln.split('=', 1)[1].strip() for ln in cfg.splitlines()
                if ln.startswith('home'))
    return str(pathlib.Path(home) / f'python{sys.version_info.major}.{sys.version_info.minor}')


def test_the_example_runs(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / 'docs' / 'examples' / 'python_api.py'),
                          '3', str(tmp_path / 'fig')], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'largest payload gap' in res.stdout and (tmp_path / 'fig').is_dir()
