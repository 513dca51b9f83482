# Where the law holds on case 2 (the gust): the sweep of envelope_attitude.yaml
extends: envelope_attitude
name: envelope_attitude_case2
description: case 2 (the gust); the multirotor's attitude time constant (s)
base: case2_wind
