# Where the law holds on the paper's nominal mission: the sweep of envelope_bias.yaml
extends: envelope_bias
name: envelope_bias_nominal
description: the paper's nominal mission; the random walk of the estimates' position bias (m / sqrt(s))
base: nominal
