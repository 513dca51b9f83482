# Ground truth of the payload, for people and the recorder only (no agent subscribes).
std_msgs/Header header            # stamp: sim time; frame_id: world
uint64 tick
geometry_msgs/Pose pose           # CoM position (m) and attitude (body to world)
geometry_msgs/Twist twist         # linear: CoM velocity (m/s, world); angular: body rates (rad/s)
float64 azimuth                   # rad, azimuth of the body z axis (normal of the anchor plane)
float64 elevation                 # rad, elevation of the body z axis
float64 goal_distance             # m, distance of the CoM from the mission's goal
float64 azimuth_target            # rad, the mission's azimuth (what azimuth should become)
float64 elevation_target          # rad, the mission's elevation
float64[] cable_tensions          # N, tension of each agent's cable at its anchor (0 when slack)
geometry_msgs/Point[] cable_points  # m, the t_n elements of every cable, cable 1 first, anchor side first
# the multirotor vehicles only (empty for the paper's point masses), agent 1 first:
geometry_msgs/Quaternion[] vehicle_attitudes  # body to world; body z is the thrust's direction
float64[] vehicle_thrusts                     # N, each vehicle's collective thrust
