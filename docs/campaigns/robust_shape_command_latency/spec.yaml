name: robust_shape_command_latency
description: case 3, the robust law's integral settings; a command link 0.3 s late
base: case1_obstacle
seed: 30
cases: 300
vary:
  base: case3_failure
  law: robust
  mission.azimuth_deg:
    uniform:
    - -75.0
    - -45.0
  mission.elevation_deg:
    uniform:
    - 50.0
    - 70.0
  links.state_latency: 0.0
  control.detection_radius: 15.0
  links.command_latency: 0.3
  estimate.neighbours: measured
  estimate.relative_noise: 0.1
  law_params:
    grid:
    - ki_z: 1.0
      formation_gain: 3.0
    - ki_z: 1.0
      formation_gain: 1.0
    - ki_z: 0.5
      formation_gain: 3.0
    - ki_z: 0.33
      formation_gain: 5.0
    - {}
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
success_for:
  case3_failure:
    final_position_error: 2.0
