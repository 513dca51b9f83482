# A goal given at run time (latched, every one kept, on /mission/goals): the sim stamps it with
# the control tick it takes effect at and publishes it before any state of that tick; each
# AgentState says how many are in force, so an agent never flies a tick without them.
std_msgs/Header header            # stamp: sim time of its tick
uint32 seq                        # 1, 2, ...: the run's goals in order
uint64 tick                       # the control tick it takes effect at
uint32 request                    # the ground station's number of the request it answers (0:
                                  # the scenario's)
uint32 stop_count                 # waypoints then the goal, at most Mission's MAX_WAYPOINTS + 1
float64[45] stops                 # each x, y, z (m), the normal's azimuth, elevation (rad)
bool set_down                     # set the payload down at the last stop
bool cancel                       # no stops: hold where the plan is at that tick
Seal seal                         # last: its mac closes the serialized message
