# Where the law holds on case 2 (the gust): the sweep of envelope_motors.yaml
extends: envelope_motors
name: envelope_motors_case2
description: case 2 (the gust); the multirotor's motor time constant (s)
base: case2_wind
