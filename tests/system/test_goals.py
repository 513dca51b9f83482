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


def _client(ros_context):
    """Return an rclpy node (with its executor) and a Transport client of the test's own."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    from payload_msgs.action import Transport
    node = rclpy.create_node('goal_test', context=ros_context)
    node.executor_ = SingleThreadedExecutor(context=ros_context)
    client = ActionClient(node, Transport, '/transport')
    assert client.wait_for_server(timeout_sec=30.0)
    return node, client


def _wait(node, future, timeout=60.0):
    import rclpy
    rclpy.spin_until_future_complete(node, future, executor=node.executor_,
                                     timeout_sec=timeout)
    return future.result()


def _send(node, client, goal, via=(), set_down=False):
    """Send a goal and return its handle, once the ground station has it."""
    from geometry_msgs.msg import Point

    from payload_msgs.action import Transport
    req = Transport.Goal(goal=Point(x=float(goal[0]), y=float(goal[1]), z=float(goal[2])),
                         azimuth=0.0, elevation=90.0, set_down=set_down)
    req.waypoints = [Point(x=float(q[0]), y=float(q[1]), z=float(q[2])) for q in via]
    return _wait(node, client.send_goal_async(req))


def _result(node, handle):
    return _wait(node, handle.get_result_async()).result


def test_goals_sent_mid_run_fly_as_the_in_process_run_given_them(procs, ros_context, tmp_path):
    import swarmlift_api as sl
    run_dir = tmp_path / 'run'
    seconds = 60.0
    child = launch(procs, 'launcher', [str(ROOT / 'tests/helpers/delivery_trio.yaml'),
                                       '--wait-for-goals', '--duration', str(seconds),
                                       '--max-speed', '3'], run_dir)
    wait_for(lambda: 'ground_station' in read_pids(run_dir), 90, 'the ground station')
    # scripts/goto, followed to its end: lift-off, the move, feedback on the way, the result
    res = goto(run_dir, 3, 0, 4, '--json')
    assert res.returncode == 0, res.stdout + res.stderr
    result = json.loads(res.stdout.strip().splitlines()[-1])
    assert result['reached'] and result['distance'] < 0.3, result
    phases = {line.split()[1] for line in res.stdout.splitlines() if line.startswith('goto: ')}
    assert {'climb', 'lift', 'carry'} <= phases, res.stdout
    # an action client of the test's own: one goal that runs on, what is refused beside it
    # (each with its reason), then its cancel
    node, client = _client(ros_context)
    try:
        long_way = _send(node, client, (-30, 30, 5))
        assert long_way.accepted
        for goal, says in (((float('nan'), 0, 5), 'not all finite'),
                           ((5000, 0, 5), "out of the world's bounds"),
                           ((0, 0, 0.2), 'below where the payload rests'),
                           ((1, 1, 5), 'queuing is off')):
            got = _result(node, _send(node, client, goal))
            assert not got.reached and says in got.reason, (goal, got.reason)
        _wait(node, long_way.cancel_goal_async())
        got = _result(node, long_way)
        assert got.reason.startswith('cancelled') and not got.reached, got.reason
    finally:
        node.executor_.shutdown()
        node.destroy_node()
    # the last, from the Python API: through a waypoint, set down (the run ends before it is)
    assert sl.goto((-4, 4, 4), waypoints=[(0, 4, 5)], set_down=True, run_dir=run_dir,
                   wait=False)['accepted']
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
