# The two physics engines on the draws of envelope_realistic: every model of 'realistic'
# (multirotor, GNSS-grade estimates, 20 ms and 1 % links) on the lumped engine and on MuJoCo
# (its tendons, rigid quadrotors on four bounded, lagged rotors, the obstacle points as contact
# geoms), the paper's four cases, both laws. A case of 'realistic' amplifies a millimetre into
# metres (docs/engines.md), so the engines are compared by how often each law succeeds on the
# same draws: cases 4j .. 4j + 3 are one draw, each law on each engine; 60 cases a cell
# (docs/engines.md reports --cases 160, 10 a cell).
name: engines_realistic
description: both engines, both laws, the four cases; attitudes and seeds drawn
base: case1_obstacle
seed: 31
cases: 480
vary:
  base: {grid: [nominal, case1_obstacle, case2_wind, case3_failure]}
  physics.engine: {grid: [lumped, mujoco]}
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
