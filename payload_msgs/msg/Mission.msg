# The mission every agent is given (latched: transient local on /mission).
std_msgs/Header header
geometry_msgs/Point goal          # payload goal r_g, m, world frame
float64 azimuth                   # rad, desired azimuth psi of the anchor-plane normal
float64 elevation                 # rad, desired elevation theta of the anchor-plane normal
uint32 swarm_size                 # n (assumption 5)
builtin_interfaces/Time start_time  # sim time at which p(t) starts evolving (Eq. 65)
geometry_msgs/Point start_centre  # p(start_time), m
# a delivery (swarmlift.plan): the stops flown before the goal, each x, y, z (m), then the
# normal's azimuth and elevation (rad), unused rows 0 (fixed size: an empty sequence would pad
# the CDR past the seal's mac); whether it lifts off the ground first and sets the payload down
# at the goal; the payload centre's height when it rests on the ground (NaN: no ground)
uint32 MAX_WAYPOINTS = 8
uint32 waypoint_count
float64[40] waypoints
bool lift_off
bool set_down
float64 rest_height
bool wait_for_goals               # no goal of its own: it holds until one comes on /mission/goals
Seal seal                         # last: its mac closes the serialized message
