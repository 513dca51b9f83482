name: envelope_loss_nominal
description: the paper's nominal mission; the state link's loss probability
base: nominal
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
  links.seed:
    int:
    - 0
    - 1000000
  links.state_loss:
    grid:
    - 0.0
    - 0.1
    - 0.3
    - 0.5
    - 0.7
    - 0.9
success:
  final_position_error: 1.0
  final_tilt_error_deg: 5.0
  never_flipped: true
  min_clearance: 0.01
