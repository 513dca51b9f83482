# Where each law holds: white position noise of the estimates (m)
# 150 s; each grid value flown with 60 commanded attitudes drawn around the paper's
# The four cases of the paper, each flown by both laws on the same draws (cases 2j and
# 2j + 1), 10 cases a cell; obstacles sensed to 15 m and the neighbours
# measured (0.1 m), the two sensors the robust law needs (docs/laws.md)
# Case 3 ends 0.96 m off with the paper's law and no factor: success within 2 m there.
name: envelope_noise
description: the four cases, both laws; white position noise of the estimates (m)
base: case1_obstacle
seed: 30
cases: 480
vary:
  base: {grid: [nominal, case1_obstacle, case2_wind, case3_failure]}
  law: {grid: [paper, robust]}
  mission.azimuth_deg: {uniform: [-75.0, -45.0]}
  mission.elevation_deg: {uniform: [50.0, 70.0]}
  estimate.seed: {int: [0, 1000000]}
  estimate.position_noise: {grid: [0.0, 0.2, 0.5, 1.0, 2.0, 4.0]}
  control.detection_radius: 15.0
  estimate.neighbours: measured
  estimate.relative_noise: 0.1
success:
  final_position_error: 1.0    # m
  final_tilt_error_deg: 5.0    # deg
  never_flipped: true
  min_clearance: 0.01          # m: nothing touches the obstacle point
success_for:
  case3_failure: {final_position_error: 2.0}
