# Where the law holds: a drifting estimate, the position bias's random walk (m / sqrt(s))
# Case 1, as envelope_noise.yaml, the white noise replaced by the bias walk: after 150 s the
# bias of each axis has a spread of walk * sqrt(150 s) (12 walk).
extends: envelope_noise
name: envelope_bias
description: case 1; the random walk of the estimates' position bias (m / sqrt(s))
vary:
  estimate.position_noise: 0.0
  estimate.position_bias_walk: {grid: [0.0, 0.01, 0.02, 0.05, 0.1, 0.2]}
