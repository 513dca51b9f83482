# Where the law holds on case 2 (the gust): the sweep of envelope_thrust.yaml
extends: envelope_thrust
name: envelope_thrust_case2
description: case 2 (the gust); the multirotor's thrust-to-weight ratio
base: case2_wind
