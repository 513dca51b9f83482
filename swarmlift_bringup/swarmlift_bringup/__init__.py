"""The mission launcher of swarmlift.

The command (launcher), the mission's supervisor (supervisor, with runfiles and ending), its
monitor node, its processes, the node scripts (by_hand) and their parameters (node_params),
agent control (agentctl), real networks (onnetwork) and the in-process run's command (simulate).
"""
