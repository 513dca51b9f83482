# Everything agent_<k> senses at one control tick; sent by the sim on /agent_<k>/state.
# The agent never learns anything about the payload.
std_msgs/Header header            # stamp: sim time of the tick; frame_id: world
uint64 tick                       # control tick; the command must echo it
uint32 agent_id                   # 1-based index of the receiving agent
uint32 goals                      # the run-time goals in force at this tick (/mission/goals)
geometry_msgs/Point position      # own position, m, world frame (z up)
geometry_msgs/Vector3 velocity    # own velocity, m/s, world frame
NeighbourState[] neighbours       # agents inside the sensing radius
geometry_msgs/Point[] obstacles   # obstacle points inside the detection radius, world frame
Seal seal                         # last: its mac closes the serialized message
