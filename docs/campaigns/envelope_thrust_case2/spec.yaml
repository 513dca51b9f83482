name: envelope_thrust_case2
description: case 2 (the gust); the multirotor's thrust-to-weight ratio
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
  vehicle.model: multirotor
  vehicle.thrust_to_weight:
    grid:
    - 1.1
    - 1.2
    - 1.35
    - 1.5
    - 2.0
    - 3.0
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
