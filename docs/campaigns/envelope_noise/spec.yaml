name: envelope_noise
description: the four cases, both laws; white position noise of the estimates (m)
base: case1_obstacle
seed: 30
cases: 480
vary:
  base:
    grid:
    - nominal
    - case1_obstacle
    - case2_wind
    - case3_failure
  law:
    grid:
    - paper
    - robust
  mission.azimuth_deg:
    uniform:
    - -75.0
    - -45.0
  mission.elevation_deg:
    uniform:
    - 50.0
    - 70.0
  estimate.seed:
    int:
    - 0
    - 1000000
  estimate.position_noise:
    grid:
    - 0.0
    - 0.2
    - 0.5
    - 1.0
    - 2.0
    - 4.0
  control.detection_radius: 15.0
  estimate.neighbours: measured
  estimate.relative_noise: 0.1
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
success_for:
  case3_failure:
    final_position_error: 2.0
