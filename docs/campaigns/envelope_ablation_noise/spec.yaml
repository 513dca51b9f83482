name: envelope_ablation_noise
description: the four cases, the robust law with each part off in turn; realistic
  with 2 m of white position noise
base: case1_obstacle
seed: 31
cases: 560
vary:
  base:
    grid:
    - nominal
    - case1_obstacle
    - case2_wind
    - case3_failure
  law: robust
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
  links.seed:
    int:
    - 0
    - 1000000
  vehicle.model: multirotor
  vehicle.thrust_to_weight: 2.0
  vehicle.motor_time_constant: 0.03
  vehicle.attitude_time_constant: 0.15
  estimate.position_noise: 2.0
  estimate.velocity_noise: 0.05
  estimate.position_bias_walk: 0.02
  links.state_latency: 0.02
  links.command_latency: 0.02
  links.state_loss: 0.01
  links.command_loss: 0.01
  control.detection_radius: 15.0
  estimate.neighbours: measured
  estimate.relative_noise: 0.1
  law_params:
    grid:
    - {}
    - clearance_force: 0.0
    - formation_gain: 0.0
    - kd_xy: 0.0
    - ki_xy: 0.0
    - kd_z: 16.0
    - state_filter: 0.0
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
success_for:
  case3_failure:
    final_position_error: 2.0
