"""The central physics node.

The lock step (sim_ros) with its start-up (startup), command intake (commands), observer topics
(observers) and parameters; the pure command checks (command_checks), recorder back-pressure
(backpressure) and settings.
"""
