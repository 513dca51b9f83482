# The robust law's integral settings against slow vehicles, on case 3 where the first settings
# (ki_z 1, formation_gain 3: the shape at 4 N/(m s)) swung the payload in a 20 s cycle:
# envelope_motors's case 3 at 0.4 s motors, the robust law only, each setting on the same
# draws; the shipped one ({}: ki_z 0.22, formation_gain 8) last.
extends: envelope_motors
name: robust_shape_motors
description: case 3, the robust law's integral settings; multirotors with 0.4 s motors
cases: 300
vary:
  base: case3_failure
  law: robust
  law_params:
    grid: [{ki_z: 1.0, formation_gain: 3.0}, {ki_z: 1.0, formation_gain: 1.0},
           {ki_z: 0.5, formation_gain: 3.0}, {ki_z: 0.33, formation_gain: 5.0}, {}]
  vehicle.motor_time_constant: 0.4
