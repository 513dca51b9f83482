"""The in-process reference run (swarmlift.inprocess): its trajectory samples, the lost vehicle's
failsafe, and the simulate command's refusals."""

import subprocess

import numpy as np
import pytest

from conftest import ROOT
from swarmlift.controller import (
    AgentController,
)
from swarmlift_ros import scenarios as shipped


def test_trajectory_samples_hold_the_world_and_p_of_the_same_tick():
    from swarmlift import inprocess
    sc = shipped.load_scenario('nominal')
    traj = inprocess.run(sc, duration=3.0).traj
    ticks = np.round(traj['t'] / sc.control_period).astype(int)
    assert ticks[0] == 0 and ticks[-1] == 300
    ref = AgentController(sc.control, sc.mission, sc.control_period)
    for j, p in zip(ticks, traj['p'], strict=True):
        ref._advance_centre(int(j))
        np.testing.assert_array_equal(p, ref.centre)   # p(t_j), not p(t_j - T_c)


@pytest.mark.parametrize('hold', [0.0, 0.05])
def test_a_lost_vehicle_holds_its_last_input_for_lost_hold_then_gets_none(hold):
    """The failsafe of a vehicle whose agent is lost (killed, or cut off: sim.lost_hold): its
    last input for lost_hold s of sim time, then zero; back to its agent's once it answers."""
    from swarmlift import scenario as scen
    from swarmlift.world import World
    from swarmlift_ros.scenarios import resolve
    raw = scen.read_raw(resolve('nominal'))
    raw.setdefault('sim', {})['lost_hold'] = hold
    sc = scen.build(raw)
    w = World(sc)
    last = np.tile([1.0, -2.0, 30.0], (sc.physics.n, 1))
    w.step(last)
    w.lose(2)
    applied = []
    for _ in range(8):
        w.step(np.zeros((sc.physics.n, 3)))
        applied.append(w.applied[2].copy())
        assert not w.applied[[0, 1, 3, 4, 5, 6]].any()   # the live ones got what was sent
    held = round(hold / sc.control_period)
    for i, a in enumerate(applied):
        np.testing.assert_array_equal(a, last[2] if i < held else 0.0)
    w.recover(2)
    w.step(last)
    np.testing.assert_array_equal(w.applied[2], last[2])
    assert np.isnan(w.lost_since).all()


@pytest.mark.parametrize('argv', [['--duration', '-1'], ['--duration', '0'],
                                  ['--duration', 'nan']])
def test_simulate_refuses_durations_that_are_not_positive(argv):
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', *argv],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stdout[-500:]
    assert 'simulate: error: --duration must be a finite number of seconds > 0' in res.stderr


def test_simulate_says_its_progress_by_wall_time_from_the_first_sim_second():
    """Progress lines come every 5 wall s, the first at once: a 500-agent run printed nothing
    for 120 s (a line every 10 sim s). A 3 s run: its first sim second, and its end."""
    res = subprocess.run([str(ROOT / 'scripts' / 'simulate'), 'nominal', '--duration', '3'],
                         capture_output=True, text=True, timeout=300)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith('[nominal] t =')]
    assert res.returncode == 0 and len(lines) >= 2, res.stdout
    assert lines[0].startswith('[nominal] t =    1.0') and ' 3.0 / 3 s' in lines[-1], lines
