"""sim_node: the central physics node (sim_ros), its command guard (command_guard) and its
recorder back-pressure (backpressure)."""
