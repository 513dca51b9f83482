# The mission every agent is given (latched: transient local on /mission).
std_msgs/Header header
geometry_msgs/Point goal          # payload goal r_g, m, world frame
float64 azimuth                   # rad, desired azimuth psi of the anchor-plane normal
float64 elevation                 # rad, desired elevation theta of the anchor-plane normal
uint32 swarm_size                 # n (assumption 5)
builtin_interfaces/Time start_time  # sim time at which p(t) starts evolving (Eq. 65)
geometry_msgs/Point start_centre  # p(start_time), m
Seal seal                         # last: its mac closes the serialized message
