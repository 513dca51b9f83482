name: envelope_thrust
description: the four cases, both laws; the multirotor's thrust-to-weight ratio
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
  vehicle.model: multirotor
  vehicle.thrust_to_weight:
    grid:
    - 1.1
    - 1.2
    - 1.35
    - 1.5
    - 2.0
    - 3.0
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
