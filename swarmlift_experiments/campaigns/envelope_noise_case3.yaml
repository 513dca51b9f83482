# Where the law holds on case 3 (agent 1 lost at 10 s): the sweep of envelope_noise.yaml
# With six agents left the paper's case 3 ends 0.96 m off: success within 2 m there.
extends: envelope_noise
name: envelope_noise_case3
description: case 3 (agent 1 lost at 10 s); white position noise of the estimates (m)
base: case3_failure
success: {final_position_error: 2.0}
