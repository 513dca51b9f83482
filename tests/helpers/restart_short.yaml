# The restart scenario on a goal 7 m away, agent 3 killed at 10 s and started again at 20 s:
# the rejoin test's mission, 60 s instead of 150 (the paper's p(t) settles in proportion to
# the distance it has to go).
extends: ../../swarmlift/scenarios/restart.yaml
name: restart_short
mission:
  goal: [5.0, 5.0, 3.0]
  duration: 60.0
failures:
  - {agent: 3, at: 10.0, restart_at: 20.0}
