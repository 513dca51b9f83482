# Where the law holds on the paper's nominal mission with every model of the realistic scenario: the sweep
# of envelope_realistic.yaml (attitudes and seeds drawn) on this case
extends: envelope_realistic
name: envelope_realistic_nominal
description: the paper's nominal mission with the realistic scenario's models; attitudes and seeds drawn
base: nominal
vary:   # the realistic scenario's models (scenarios/realistic.yaml), on this case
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
