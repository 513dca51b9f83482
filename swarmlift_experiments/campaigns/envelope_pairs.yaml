# Where the law holds: two factors together, the state link's latency (s) and the multirotor's
# attitude time constant (s), each on a grid of three, crossed (nine pairs)
# Case 1, the attitudes drawn as envelope_latency.yaml does.
extends: envelope_latency
name: envelope_pairs
description: case 1; state latency (s) crossed with the multirotor's attitude time constant (s)
cases: 360
vary:
  vehicle.model: multirotor
  links.state_latency: {grid: [0.0, 0.02, 0.05]}
  vehicle.attitude_time_constant: {grid: [0.05, 0.15, 0.25]}
