# Where each law holds: the state link's loss probability
# 150 s; each grid value flown with 60 commanded attitudes drawn around the paper's
# The four cases of the paper, each flown by both laws on the same draws (cases 2j and
# 2j + 1), 10 cases a cell; obstacles sensed to 15 m and the neighbours
# measured (0.1 m), the two sensors the robust law needs (docs/laws.md)
# Case 3 ends 0.96 m off with the paper's law and no factor: success within 2 m there.
name: envelope_loss
description: the four cases, both laws; the state link's loss probability
base: case1_obstacle
seed: 30
cases: 480
vary:
  base: {grid: [nominal, case1_obstacle, case2_wind, case3_failure]}
  law: {grid: [paper, robust]}
  mission.azimuth_deg: {uniform: [-75.0, -45.0]}
  mission.elevation_deg: {uniform: [50.0, 70.0]}
  links.seed: {int: [0, 1000000]}
  links.state_loss: {grid: [0.0, 0.1, 0.3, 0.5, 0.7, 0.9]}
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
