# Where the law holds on case 2 (the gust): the sweep of envelope_pairs.yaml (state latency crossed
# with the multirotor's attitude time constant)
extends: envelope_pairs
name: envelope_pairs_case2
description: case 2 (the gust); state latency (s) crossed with the multirotor's attitude time constant (s)
base: case2_wind
