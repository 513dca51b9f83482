# Where the law holds: every model of docs/vehicles.md together, as the 'realistic' scenario
# sets them (multirotor, GNSS-grade estimates, 20 ms and 1 % links), with 300 commanded attitudes
# drawn around the paper's and the noise and link seeds drawn per case.
name: envelope_realistic
description: the realistic scenario (case 1); attitudes and seeds drawn
base: realistic
seed: 31
cases: 300
vary:
  mission.azimuth_deg: {uniform: [-75.0, -45.0]}
  mission.elevation_deg: {uniform: [50.0, 70.0]}
  estimate.seed: {int: [0, 1000000]}
  links.seed: {int: [0, 1000000]}
success:
  final_position_error: 1.0    # m
  final_tilt_error_deg: 5.0    # deg
  never_flipped: true
  min_clearance: 0.01          # m: nothing touches the obstacle point
