# The robust law's integral settings against a late command link, on case 3 where the first
# settings (ki_z 1, formation_gain 3) lost 2 of 10: envelope_command_latency's case 3 at
# 0.3 s, the robust law only, each setting on the same draws; the shipped one ({}) last.
extends: envelope_command_latency
name: robust_shape_command_latency
description: case 3, the robust law's integral settings; a command link 0.3 s late
cases: 300
vary:
  base: case3_failure
  law: robust
  law_params:
    grid: [{ki_z: 1.0, formation_gain: 3.0}, {ki_z: 1.0, formation_gain: 1.0},
           {ki_z: 0.5, formation_gain: 3.0}, {ki_z: 0.33, formation_gain: 5.0}, {}]
  links.command_latency: 0.3
