# Where the law holds on the paper's nominal mission: the sweep of envelope_thrust.yaml
extends: envelope_thrust
name: envelope_thrust_nominal
description: the paper's nominal mission; the multirotor's thrust-to-weight ratio
base: nominal
