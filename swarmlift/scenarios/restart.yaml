# Beyond the paper: agent 3's process is killed at 20 s and started again at 40 s (the
# launcher SIGKILLs and restarts it; the in-process runner zeroes its input meanwhile).
#
# With the paper's PID (no leak), how the load is split among the agents is a neutral mode of
# their integrals: the six that carried agent 3's share while it was gone keep it, the
# restarted agent ends with 3-10 N instead of 28 N, and the payload ends 0.06-0.18 m off
# depending on when the new process answers (scripts/restart_scan --leak 0). A slow leak of
# the integral (tau = 100 s, dI/dt = e - I / tau) makes the split unique: 0.011-0.012 m for
# every rejoin time (scripts/restart_scan --leak 100), and the paper's four cases still meet
# their bands with it (README, "Beyond the paper").
extends: nominal.yaml
name: restart
description: The nominal mission; agent 3 is lost at 20 s and rejoins at 40 s; integral leak 100 s.
control:
  integral_leak_time: 100.0   # s; 0 = the paper's PID
failures:
  - {agent: 3, at: 20.0, restart_at: 40.0}
