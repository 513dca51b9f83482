# Where the law holds on the paper's nominal mission: the sweep of envelope_motors.yaml
extends: envelope_motors
name: envelope_motors_nominal
description: the paper's nominal mission; the multirotor's motor time constant (s)
base: nominal
