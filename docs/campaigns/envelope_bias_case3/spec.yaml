name: envelope_bias_case3
description: case 3 (agent 1 lost at 10 s); the random walk of the estimates' position
  bias (m / sqrt(s))
base: case3_failure
seed: 30
cases: 360
vary:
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
  estimate.position_noise: 0.0
  estimate.position_bias_walk:
    grid:
    - 0.0
    - 0.01
    - 0.02
    - 0.05
    - 0.1
    - 0.2
success:
  final_position_error: 2.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
