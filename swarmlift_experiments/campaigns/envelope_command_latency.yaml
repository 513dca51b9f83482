# Where the law holds: the command link's latency (s), the state link's none
# Case 1, as envelope_latency.yaml, the latency moved to the other way.
extends: envelope_latency
name: envelope_command_latency
description: case 1; the command link's latency (s)
vary:
  links.state_latency: 0.0
  links.command_latency: {grid: [0.0, 0.02, 0.05, 0.1, 0.2, 0.3]}
