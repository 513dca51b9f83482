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


def test_the_example_runs(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / 'docs' / 'examples' / 'python_api.py'),
                          '3', str(tmp_path / 'fig')], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'largest payload gap' in res.stdout and (tmp_path / 'fig').is_dir()
