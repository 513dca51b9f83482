"""scripts/goto: give the running mission a goal through the Transport action, and follow it.

    scripts/goto X Y Z [--azimuth A] [--elevation E] [--via X,Y,Z[,A,E] ...] [--set-down]
    scripts/goto --cancel

Joins the run's network (the newest run, or ``--run DIR``; inside a network that
scripts/rosnet holds, or under scripts/on_network, it stays there), has the launcher start the
ground station if it is not running, sends the goal, prints the feedback (the phase, the stop,
the payload's distance from where it is to end) once a wall second and the result. Ctrl-C
cancels the goal (the swarm holds where it is) before it leaves. ``--cancel`` cancels every goal
of the ground station, whoever sent it.

Exit codes: 0 reached (or set down); 1 refused, cancelled or failed; 2 bad input or no mission.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from swarmlift.exitcodes import ExitCode
from swarmlift_sandbox import rosnet
from swarmlift_sandbox.isolation import (
    ensure_isolated,
    is_isolated,
    namespaces,
    require_isolated,
)
from swarmlift_sandbox.runfolder import RunFolder, latest

SERVER_WAIT = 20.0   # wall s for the ground station's action server to be found


def _stop(text: str) -> tuple[tuple[float, float, float], float, float]:
    """Return (point, azimuth deg, elevation deg) of ``X,Y,Z[,A,E]``."""
    parts = [float(p) for p in text.split(',')]
    if len(parts) not in (3, 5):
        raise argparse.ArgumentTypeError(f'{text!r}: give X,Y,Z or X,Y,Z,AZIMUTH,ELEVATION')
    return (tuple(parts[:3]), *(parts[3:] or [0.0, 90.0]))


def parse_args(argv=None) -> argparse.Namespace:
    """Return goto's arguments."""
    ap = argparse.ArgumentParser(prog='goto', description=__doc__.splitlines()[0],
                                 epilog='exit codes: 0 reached or set down; 1 refused, '
                                 'cancelled or failed; 2 bad input or no running mission')
    ap.add_argument('goal', nargs='*', type=float, metavar='X Y Z',
                    help="m, world: where the payload's centre is to go")
    ap.add_argument('--azimuth', type=float, default=0.0, help='deg, at the goal (default 0)')
    ap.add_argument('--elevation', type=float, default=90.0,
                    help='deg, in (0, 90], at the goal (default 90: level)')
    ap.add_argument('--via', type=_stop, action='append', default=[], metavar='X,Y,Z[,A,E]',
                    help='a waypoint before the goal (repeat for more, at most 8)')
    ap.add_argument('--set-down', action='store_true',
                    help='lower the payload, level, onto the ground below the goal; land')
    ap.add_argument('--cancel', action='store_true', help='cancel every running goal')
    ap.add_argument('--no-wait', dest='wait', action='store_false',
                    help='leave once the goal is accepted')
    ap.add_argument('--json', action='store_true', help='print the result as one JSON line')
    ap.add_argument('--run', default=str(latest()), metavar='DIR',
                    help='the running mission (default: runs/latest)')
    args = ap.parse_args(argv)
    if args.cancel and (args.goal or args.via or args.set_down):
        ap.error('--cancel takes no goal')
    if not args.cancel and len(args.goal) != 3:
        ap.error(f'give the goal as X Y Z (got {len(args.goal)} numbers)')
    return args


def _join(args) -> int | None:
    """Run inside the mission's network (re-exec into it); return 2 when there is none.

    The run's, when it runs (unless this process is in it already); else the network this
    process is isolated in, or the one scripts/rosnet holds (nodes started by hand).
    """
    run = RunFolder(args.run)
    env = run.running()
    if env is not None:
        if env.get('namespaces') != namespaces() or not is_isolated():
            run.join(sys.orig_argv)   # its namespaces and ROS environment (no return)
        return None
    if is_isolated():
        return None
    if rosnet.current() is not None:
        ensure_isolated(sys.orig_argv)   # joins the network (no return)
    print(f'goto: error: no running mission in {args.run}; start scripts/run_mission '
          '(--wait-for-goals to give it every goal), or give --run DIR', file=sys.stderr)
    return ExitCode.BAD_INPUT


def _start_ground_station(args) -> None:
    """Have the launcher start the ground station if it is not running (it says either)."""
    from swarmlift_bringup.agentctl import wait_reply
    run = RunFolder(args.run)
    if run.running() is None:
        return   # a network of nodes by hand: the ground station is the user's to start
    reply = wait_reply(run.request_start('ground_station'))
    if reply is not None and not reply.get('ok'):
        print(f'goto: warning: {reply.get("message")}', file=sys.stderr)


def main(argv=None) -> int:
    """Send the goal (or the cancel) and follow it; return the exit code."""
    args = parse_args(argv)
    code = _join(args)
    if code is not None:
        return code
    require_isolated('goto')
    _start_ground_station(args)
    import rclpy
    from action_msgs.srv import CancelGoal
    from geometry_msgs.msg import Point
    from rclpy.action import ActionClient

    from payload_msgs.action import Transport
    from swarmlift_bringup.ground_station import ACTION
    rclpy.init()
    node = rclpy.create_node('goto')
    try:
        if args.cancel:
            client = node.create_client(CancelGoal, f'{ACTION}/_action/cancel_goal')
            if not client.wait_for_service(timeout_sec=SERVER_WAIT):
                print('goto: error: no ground station answers', file=sys.stderr)
                return ExitCode.FAILED
            future = client.call_async(CancelGoal.Request())   # zero id and stamp: every goal
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
            n = len(future.result().goals_canceling) if future.result() else 0
            print(f'goto: cancelling {n} goal(s): the swarm holds where it is')
            return ExitCode.OK
        client = ActionClient(node, Transport, ACTION)
        if not client.wait_for_server(timeout_sec=SERVER_WAIT):
            print(f'goto: error: no ground station serves {ACTION} within {SERVER_WAIT:g} s',
                  file=sys.stderr)
            return ExitCode.FAILED
        goal = Transport.Goal(goal=Point(x=args.goal[0], y=args.goal[1], z=args.goal[2]),
                              azimuth=args.azimuth, elevation=args.elevation,
                              set_down=args.set_down)
        goal.waypoints = [Point(x=q[0], y=q[1], z=q[2]) for q, _, _ in args.via]
        goal.waypoint_azimuths = [float(a) for _, a, _ in args.via]
        goal.waypoint_elevations = [float(e) for _, _, e in args.via]
        said = [0.0]

        def feedback(msg):
            f = msg.feedback
            if time.monotonic() - said[0] >= 1.0:
                said[0] = time.monotonic()
                print(f'goto: {f.phase:8s} stop {f.stop}  distance {f.distance:7.2f} m',
                      flush=True)
        sent = client.send_goal_async(goal, feedback_callback=feedback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=30.0)
        handle = sent.result()
        if handle is None or not handle.accepted:
            print('goto: error: the ground station did not accept the goal', file=sys.stderr)
            return ExitCode.FAILED
        if not args.wait:
            print('goto: goal accepted')
            return ExitCode.OK
        done = handle.get_result_async()
        try:
            while not done.done():
                rclpy.spin_once(node, timeout_sec=0.2)
        except KeyboardInterrupt:
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=5.0)
            print('goto: cancelled: the swarm holds where it is', file=sys.stderr)
            return ExitCode.FAILED
        result = done.result().result
        return _report(result, args.json)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _report(result, as_json: bool) -> int:
    """Print a Transport result; return 0 when reached or set down, else 1."""
    ok = result.reached or result.set_down
    if as_json:
        print(json.dumps({'reached': result.reached, 'set_down': result.set_down,
                          'reason': result.reason,
                          'distance': None if math.isnan(result.distance) else
                          result.distance}))
    elif ok:
        print(f'goto: {"set down" if result.set_down else "reached"}, '
              f'{result.distance:.2f} m from the goal')
    else:
        print(f'goto: failed: {result.reason}', file=sys.stderr)
    return int(ExitCode.OK if ok else ExitCode.FAILED)


if __name__ == '__main__':
    sys.exit(main())
