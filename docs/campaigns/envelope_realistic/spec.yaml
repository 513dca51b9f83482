name: envelope_realistic
description: the realistic scenario (case 1); attitudes and seeds drawn
base: realistic
seed: 31
cases: 300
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
  links.seed:
    int:
    - 0
    - 1000000
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
