# Where the law holds on the paper's nominal mission: the sweep of envelope_attitude.yaml
extends: envelope_attitude
name: envelope_attitude_nominal
description: the paper's nominal mission; the multirotor's attitude time constant (s)
base: nominal
