# Where the law holds on the paper's nominal mission: the sweep of envelope_noise.yaml
extends: envelope_noise
name: envelope_noise_nominal
description: the paper's nominal mission; white position noise of the estimates (m)
base: nominal
