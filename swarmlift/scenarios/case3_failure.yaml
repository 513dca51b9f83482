# Paper case 3: agent 1 loses all control at t = 10 s (its process is killed in a distributed
# run) and hangs from its cable.
extends: nominal.yaml
name: case3_failure
description: The nominal mission; agent 1 loses all control at 10 s.
failures:
  - {agent: 1, at: 10.0}
