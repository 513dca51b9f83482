name: envelope_command_loss
description: the four cases, both laws; the command link's loss probability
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
  links.seed:
    int:
    - 0
    - 1000000
  links.state_loss: 0.0
  control.detection_radius: 15.0
  links.command_loss:
    grid:
    - 0.0
    - 0.1
    - 0.3
    - 0.5
    - 0.7
    - 0.9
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
