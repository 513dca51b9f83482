# Where each law holds: every model of docs/vehicles.md together, as the 'realistic' scenario
# sets them (multirotor, GNSS-grade estimates, 20 ms and 1 % links), with the commanded attitudes
# drawn around the paper's and the noise and link seeds drawn per case.
# The four cases of the paper, each flown by both laws on the same draws (cases 2j and
# 2j + 1), 60 cases a cell; obstacles sensed to 15 m and the neighbours
# measured (0.1 m), the two sensors the robust law needs (docs/laws.md); envelope_realistic_7m.yaml
# flies the scenario's own sensing.
# Case 3 ends 0.96 m off with the paper's law and no factor: success within 2 m there.
name: envelope_realistic
description: the four cases, both laws; attitudes and seeds drawn
base: case1_obstacle
seed: 31
cases: 480
vary:
  base: {grid: [nominal, case1_obstacle, case2_wind, case3_failure]}
  law: {grid: [paper, robust]}
  mission.azimuth_deg: {uniform: [-75.0, -45.0]}
  mission.elevation_deg: {uniform: [50.0, 70.0]}
  estimate.seed: {int: [0, 1000000]}
  links.seed: {int: [0, 1000000]}
  vehicle.model: multirotor
  vehicle.thrust_to_weight: 2.0
  vehicle.motor_time_constant: 0.03
  vehicle.attitude_time_constant: 0.15
  estimate.position_noise: 0.1
  estimate.velocity_noise: 0.05
  estimate.position_bias_walk: 0.02
  links.state_latency: 0.02
  links.command_latency: 0.02
  links.state_loss: 0.01
  links.command_loss: 0.01
  control.detection_radius: 15.0
  estimate.neighbours: measured
  estimate.relative_noise: 0.1
success:
  final_position_error: 1.0    # m
  final_tilt_error_deg: 5.0    # deg
  never_flipped: true
  min_clearance: 0.01          # m: nothing touches the obstacle point
success_for:
  case3_failure: {final_position_error: 2.0}
