name: envelope_pairs_case2
description: case 2 (the gust); state latency (s) crossed with the multirotor's attitude
  time constant (s)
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
  links.state_latency:
    grid:
    - 0.0
    - 0.02
    - 0.05
  vehicle.model: multirotor
  vehicle.attitude_time_constant:
    grid:
    - 0.05
    - 0.15
    - 0.25
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
