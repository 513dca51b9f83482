"""Fly case 1 with the goal approached from another azimuth, and compare it with the paper's.

    python docs/examples/python_api.py [DURATION] [OUT_DIR]

in a shell with the venv and the workspace active (``source .venv/bin/activate && source
ros_ws/install/setup.bash``); it starts no ROS process. Prints both summaries
side by side and writes the figures of the changed run into OUT_DIR (default figures/).
"""

import sys

import numpy as np

import swarmlift_api as sl

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 150.0
out_dir = sys.argv[2] if len(sys.argv) > 2 else 'figures'

paper = sl.simulate('case1_obstacle', duration=duration)
turned = sl.simulate(sl.load('case1_obstacle', {'mission.azimuth_deg': -30.0}), duration)

for field in ('final_position_error', 'final_azimuth_deg', 'final_elevation_deg',
              'min_obstacle_to_agents'):
    a, b = getattr(paper.summary, field), getattr(turned.summary, field)
    print(f'{field:24s} {a:8.3f} {b:8.3f}')
gap = np.linalg.norm(turned.payload_position - paper.payload_position, axis=1)
at = turned.t[gap.argmax()]
print(f'largest payload gap between the runs: {gap.max():.3f} m at t = {at:.1f} s')
for path in turned.plot(out_dir):
    print(path)
