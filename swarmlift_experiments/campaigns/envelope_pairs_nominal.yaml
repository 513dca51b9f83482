# Where the law holds on the paper's nominal mission: the sweep of envelope_pairs.yaml (state latency crossed
# with the multirotor's attitude time constant)
extends: envelope_pairs
name: envelope_pairs_nominal
description: the paper's nominal mission; state latency (s) crossed with the multirotor's attitude time constant (s)
base: nominal
