"""The central physics node: the lock step (sim_ros), its command checks (command_checks)
and its recorder back-pressure (backpressure).
"""
