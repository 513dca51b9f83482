# MuJoCo's two cables under the paper's law on the draws' kind of engines_realistic (every
# model of 'realistic', attitudes and seeds drawn, both sensors), where the paper's law does far
# better on MuJoCo than on the lumped engine: the chain (the lumped cable, on MuJoCo's rigid
# quadrotors) against the tendon says whether the cable or the vehicle makes the difference.
# Case 1 is left out: there the paper's law is held off the goal by its own repulsion on both
# engines. Cases 2j and 2j + 1 are one draw, each cable; 60 cases a cell (docs/engines.md
# reports --cases 60, 10 a cell).
name: engines_realistic_cable
description: MuJoCo's tendon and chain, the paper's law, three cases; attitudes and seeds drawn
base: case1_obstacle
seed: 31
cases: 360
vary:
  base: {grid: [nominal, case2_wind, case3_failure]}
  physics.mujoco_cable: {grid: [tendon, chain]}
  physics.engine: mujoco
  law: paper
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
