# Where the law holds on case 2 (the gust): the sweep of envelope_noise.yaml
extends: envelope_noise
name: envelope_noise_case2
description: case 2 (the gust); white position noise of the estimates (m)
base: case2_wind
