# Where the law holds on case 3 (agent 1 lost at 10 s): the sweep of envelope_pairs.yaml (state latency crossed
# with the multirotor's attitude time constant)
# With six agents left the paper's case 3 ends 0.96 m off: success within 2 m there.
extends: envelope_pairs
name: envelope_pairs_case3
description: case 3 (agent 1 lost at 10 s); state latency (s) crossed with the multirotor's attitude time constant (s)
base: case3_failure
success: {final_position_error: 2.0}
