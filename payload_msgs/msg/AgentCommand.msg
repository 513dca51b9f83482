# Control force of one agent for one tick; published by agent_<k> on /agent_<k>/cmd.
std_msgs/Header header            # stamp: sim time of the tick answered
uint64 tick                       # the tick of the AgentState this answers
uint32 agent_id                   # 1-based index of the sender
geometry_msgs/Vector3 force       # u_k of Eq. 40, N, world frame (includes gravity compensation)
geometry_msgs/Point centre        # the agent's own swarm centre p(t) (Eq. 65), m; for observers
Seal seal                         # last: its mac closes the serialized message
