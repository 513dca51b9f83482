"""Control laws as plug-ins (swarmlift.laws): found by name or path, the paper's the default
bit for bit, and what a failing law does in the in-process run (the distributed run's
equivalents are in tests/system/test_missions.py)."""

import copy
import math
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from swarmlift import inprocess, laws
from swarmlift import scenario as scn
from swarmlift.scenario import ScenarioError
from swarmlift_ros import scenarios as shipped

USER = str(ROOT / 'tests' / 'helpers' / 'laws.py')


def _nominal(**top) -> scn.Scenario:
    data = copy.deepcopy(scn.read_raw(shipped.resolve('nominal')))
    data.update(top)
    return scn.build(data)


def test_a_law_is_found_by_name_module_or_file_and_an_unknown_one_is_named():
    assert laws.resolve('paper') is laws.PaperLaw
    assert laws.resolve(f'{USER}:HoldStart').__name__ == 'HoldStart'
    assert laws.resolve('swarmlift.laws:PaperLaw') is laws.PaperLaw
    with pytest.raises(laws.LawError, match="unknown law 'nope': known are paper, robust"):
        laws.resolve('nope')
    with pytest.raises(laws.LawError, match='has no Missing'):
        laws.resolve(f'{USER}:Missing')
    with pytest.raises(laws.LawError, match='no such file'):
        laws.resolve('/nowhere/law.py:X')
    with pytest.raises(ScenarioError, match="law: unknown law 'nope'"):
        _nominal(law='nope')


def test_the_paper_s_law_is_the_default_and_flies_as_before():
    """The default law is the controller of swarmlift.controller, driven through the same
    Observation the agent node decodes: the run of a scenario that names it equals the run
    of one that names none, bit for bit."""
    a = inprocess.run(_nominal(), 3.0).traj
    b = inprocess.run(_nominal(law='paper'), 3.0).traj
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def test_a_user_law_flies_with_its_params_and_only_what_it_observes():
    sc = _nominal(law=f'{USER}:HoldStart', law_params={'kp': 4.0, 'kd': 6.0})
    res = inprocess.run(sc, 3.0)
    assert not res.traj['lost'].any()
    # it holds where it started: the payload stays within centimetres of its start
    drift = np.linalg.norm(res.traj['r_P'][-1] - res.traj['r_P'][0])
    assert drift < 0.2, drift
    assert np.isnan(res.traj['p']).all()   # it keeps no swarm centre


@pytest.mark.parametrize('law', ['RaisesAfterOne', 'NaNAfterOne'])
def test_a_law_that_raises_or_returns_nan_loses_its_agent_at_that_tick(law):
    """As the distributed run does: the agent sends no command, the lock-step sim declares it
    lost at the tick it waited for (sim time does not move while it waits)."""
    res = inprocess.run(_nominal(law=f'{USER}:{law}'), 2.0)
    t, lost = res.traj['t'], res.traj['lost']
    assert not lost[t < 1.0].any() and lost[t > 1.0].all()
    assert res.summary.agents_lost == 7


def test_command_says_why_a_law_gave_nothing():
    class Bad(laws.Law):
        def __init__(self, value):
            self.value = value

        def update(self, obs):
            if isinstance(self.value, Exception):
                raise self.value
            return self.value
    obs = laws.Observation(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), [], [])
    assert laws.command(Bad((1, 2, 3)), obs) == ((1.0, 2.0, 3.0), None)
    assert 'raised ZeroDivisionError' in laws.command(Bad(ZeroDivisionError('x')), obs)[1]
    assert 'not finite' in laws.command(Bad((math.inf, 0, 0)), obs)[1]
    assert 'not 3 numbers' in laws.command(Bad((1, 2)), obs)[1]


def test_simulate_takes_law_and_refuses_an_unknown_one_in_one_line():
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', '--duration', '0.5',
                          '--law', 'nope'], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "unknown law 'nope': known are paper" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', '--duration', '0.5',
                          '--law', f'{USER}:HoldStart'], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


def test_a_law_knows_how_old_its_state_is():
    """With 20 ms of state latency a law answering tick j is given the state composed at
    j - 2, and the time of tick j: their difference is the link's delay (0 and 10 ms while
    the first ticks fill the link)."""
    import sys
    sc = _nominal(law=f'{USER}:Clock', links={'state_latency': 0.02})
    inprocess.run(sc, 0.5)
    user = next(m for m in list(sys.modules.values()) if getattr(m, '__file__', None) == USER)
    ages = user.Clock.ages
    assert set(ages) == {0.0, 0.01, 0.02} and ages.count(0.02) > 0.9 * len(ages)
