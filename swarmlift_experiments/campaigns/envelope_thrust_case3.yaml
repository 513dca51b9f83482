# Where the law holds on case 3 (agent 1 lost at 10 s): the sweep of envelope_thrust.yaml
# With six agents left the paper's case 3 ends 0.96 m off: success within 2 m there.
extends: envelope_thrust
name: envelope_thrust_case3
description: case 3 (agent 1 lost at 10 s); the multirotor's thrust-to-weight ratio
base: case3_failure
success: {final_position_error: 2.0}
