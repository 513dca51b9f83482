name: agent_failures
description: nominal mission; 1-4 of 7 agents lose control at random times in [5,
  100] s
base: nominal
seed: 1
cases: 500
vary:
  failures:
    count:
      int:
      - 1
      - 4
    at:
      uniform:
      - 5.0
      - 100.0
success:
  final_position_error: 2.0
  final_tilt_error_deg: 5.0
  never_flipped: true
