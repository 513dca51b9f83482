name: envelope_motors_case2
description: case 2 (the gust); the multirotor's motor time constant (s)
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
  vehicle.motor_time_constant:
    grid:
    - 0.01
    - 0.03
    - 0.06
    - 0.1
    - 0.2
    - 0.4
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
