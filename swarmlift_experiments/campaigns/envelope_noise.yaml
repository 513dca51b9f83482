# Where the law holds: white position noise of the estimates (m)
# Case 1, 150 s; each grid value flown with 60 commanded attitudes drawn around the paper's
# (azimuth -75..-45 deg, elevation 50..70 deg); the noise seed drawn per case. docs/vehicles.md has the table.
name: envelope_noise
description: case 1; white position noise of the estimates (m)
base: case1_obstacle
seed: 30
cases: 360
vary:
  mission.azimuth_deg: {uniform: [-75.0, -45.0]}
  mission.elevation_deg: {uniform: [50.0, 70.0]}
  estimate.seed: {int: [0, 1000000]}
  estimate.position_noise: {grid: [0.0, 0.2, 0.5, 1.0, 2.0, 4.0]}
success:
  final_position_error: 1.0    # m
  final_tilt_error_deg: 5.0    # deg
  never_flipped: true
  min_clearance: 0.01          # m: nothing touches the obstacle point
