"""Goals at run time through the ground station's Transport action (scripts/goto), on a
running lock-step mission: feedback and result, the refusals, a cancel, a set-down; then the
in-process run given the goals the bag recorded is the distributed run, bit for bit."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest
from helpers.runs import read_pids, wait_for

from conftest import finish, launch
from swarmlift import inprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def goto(run_dir, *args, timeout=180):
    """Run scripts/goto as a user does, from outside the run's network."""
    env = {k: v for k, v in os.environ.items() if k != 'SWARMLIFT_ISOLATION'}
    return subprocess.run([str(ROOT / 'scripts' / 'goto'), *map(str, args), '--run',
                           str(run_dir)], env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_goals_sent_mid_run_fly_as_the_in_process_run_given_them(procs, tmp_path):
    import swarmlift_api as sl
    run_dir = tmp_path / 'run'
    seconds = 110.0
    child = launch(procs, 'launcher', [str(ROOT / 'tests/helpers/delivery_trio.yaml'),
                                       '--wait-for-goals', '--duration', str(seconds),
                                       '--max-speed', '5'], run_dir)
    wait_for(lambda: 'ground_station' in read_pids(run_dir), 90, 'the ground station')
    # a goal followed to its end: lift-off, the move, feedback on the way, the result
    res = goto(run_dir, 3, 0, 4, '--json')
    assert res.returncode == 0, res.stdout + res.stderr
    result = json.loads(res.stdout.strip().splitlines()[-1])
    assert result['reached'] and result['distance'] < 0.3, result
    phases = {line.split()[1] for line in res.stdout.splitlines() if line.startswith('goto: ')}
    assert {'climb', 'lift', 'carry'} <= phases, res.stdout
    # one that runs on (a long way: each goto below takes seconds of wall time, and the run
    # four sim s a wall s), and what is refused beside it, each with its reason
    res = goto(run_dir, -30, 30, 5, '--azimuth', 30, '--elevation', 80, '--no-wait')
    assert res.returncode == 0 and 'accepted' in res.stdout, res.stderr
    for args, says in ((('nan', 0, 5), 'not all finite'),
                       ((5000, 0, 5), "out of the world's bounds"),
                       ((0, 0, 0.2), 'below where the payload rests'),
                       ((1, 1, 5), 'queuing is off')):
        res = goto(run_dir, *args)
        assert res.returncode == 1 and says in res.stderr, (args, res.stdout, res.stderr)
    res = goto(run_dir, '--cancel')
    assert res.returncode == 0 and 'cancelling 1 goal' in res.stdout, res.stdout + res.stderr
    # the last: through a waypoint, set down (the mission ends before it has landed)
    # (from the Python API, which joins the run's network as goto does)
    wait_for(lambda: sl.goto((-4, 4, 4), waypoints=[(0, 4, 5)], set_down=True, run_dir=run_dir,
                             wait=False)['accepted'], 30,
             'the set-down goal accepted once the cancel has ended')
    finish(child, 600)
    recorded = sl.read(run_dir)
    goals = recorded.scenario.goals
    assert [g.cancel for g in goals] == [False, False, True, False], goals
    assert goals[-1].set_down and len(goals[-1].stops) == 2
    ref = inprocess.run(recorded.scenario, duration=seconds).traj
    got = np.load(run_dir / 'trajectory.npz')
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p', 'lost'):
        assert np.array_equal(got[key], ref[key]), key
    events = [e['detail'] for e in json.loads((run_dir / 'summary.json').read_text())['events']
              if e['kind'] == 5]
    assert len(events) == 4 and 'set down' in events[-1], events
