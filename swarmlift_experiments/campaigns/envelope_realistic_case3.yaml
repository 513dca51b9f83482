# Where the law holds on case 3 (agent 1 lost at 10 s) with every model of the realistic scenario: the sweep
# of envelope_realistic.yaml (attitudes and seeds drawn) on this case
# With six agents left the paper's case 3 ends 0.96 m off: success within 2 m there.
extends: envelope_realistic
name: envelope_realistic_case3
description: case 3 (agent 1 lost at 10 s) with the realistic scenario's models; attitudes and seeds drawn
base: case3_failure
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
success: {final_position_error: 2.0}
