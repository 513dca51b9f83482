# What each part of the robust law buys: envelope_realistic (every model of the realistic
# scenario, obstacles sensed to 15 m, the neighbours measured) with the robust law whole and with
# each part off in turn, on the same draws (docs/laws.md names the parts): the payload's
# clearance, the neighbours' slots, the x-y damping, the x-y integral, the softer height
# loop (kd_z back to the paper's 16 N s/m) and the filter on its own estimate.
extends: envelope_realistic
name: envelope_ablation
description: the four cases, the robust law with each part off in turn; every model of the realistic scenario
cases: 560
vary:
  law: robust
  law_params:
    grid: [{}, {clearance_force: 0.0}, {formation_gain: 0.0}, {kd_xy: 0.0}, {ki_xy: 0.0},
          {kd_z: 16.0}, {state_filter: 0.0}]
