"""agent_node: one decentralized agent (agent_ros); its law is swarmlift.controller."""
