# What an agent's sensors report of one neighbour inside its sensing radius.
uint32 agent_id                   # 1-based index of the neighbour
geometry_msgs/Point position      # m, world frame
geometry_msgs/Vector3 velocity    # m/s, world frame
