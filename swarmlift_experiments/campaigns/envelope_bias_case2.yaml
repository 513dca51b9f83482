# Where the law holds on case 2 (the gust): the sweep of envelope_bias.yaml
extends: envelope_bias
name: envelope_bias_case2
description: case 2 (the gust); the random walk of the estimates' position bias (m / sqrt(s))
base: case2_wind
