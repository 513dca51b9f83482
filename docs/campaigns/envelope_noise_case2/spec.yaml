name: envelope_noise_case2
description: case 2 (the gust); white position noise of the estimates (m)
base: case2_wind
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
  estimate.position_noise:
    grid:
    - 0.0
    - 0.2
    - 0.5
    - 1.0
    - 2.0
    - 4.0
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
