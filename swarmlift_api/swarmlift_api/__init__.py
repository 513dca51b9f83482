"""Run and read swarmlift missions from Python, in a few lines.

    import swarmlift_api as sl

    sc = sl.load('case1_obstacle', {'mission.azimuth_deg': -45.0})
    run = sl.simulate(sc, duration=60.0)
    print(run.summary.final_position_error, run.payload_position[-1])
    run.plot('figures/')

    recorded = sl.read('runs/latest')     # a bag, its run folder, or a .npz
    sl.simulate(recorded.scenario)        # flies it again, with the goals it was given
    sl.goto((5, 0, 4), set_down=True)     # a goal for the running mission (its action)

``simulate`` is the in-process reference run (no ROS), the one a lock-step distributed mission
equals bit for bit; ``read`` gives a recorded mission the same shape. docs/python-api.md has the
table of what each call returns.
"""

from swarmlift_api.run import MissionInfo, Run, goto, load, read, simulate

__all__ = ['MissionInfo', 'Run', 'goto', 'load', 'read', 'simulate']
