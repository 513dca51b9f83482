# How many of seven agents may fail, and when: 1 to 4 agents, drawn at random, each losing all
# control (and hanging from its cable) at a random time of the transport.
name: agent_failures
description: nominal mission; 1-4 of 7 agents lose control at random times in [5, 100] s
base: nominal
seed: 1
cases: 500
vary:
  failures:
    count: {int: [1, 4]}
    at: {uniform: [5.0, 100.0]}
success:
  final_position_error: 2.0    # m (the paper's case 3, one agent lost at 10 s, ends 0.96 m off)
  final_tilt_error_deg: 5.0    # deg
  never_flipped: true
