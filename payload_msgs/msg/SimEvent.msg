# Something the sim noticed: an agent lost or back, a command rejected, the mission end, a goal
# in force or refused.
uint8 AGENT_LOST=1
uint8 AGENT_RECOVERED=2
uint8 COMMAND_REJECTED=3
uint8 MISSION_COMPLETE=4
uint8 GOAL=5
uint8 GOAL_REFUSED=6
std_msgs/Header header            # stamp: sim time of the event
uint8 kind
uint32 agent_id                   # 0 when no agent is concerned
uint32 count                      # COMMAND_REJECTED: rejections this event stands for (at most
                                  # one event per agent and wall second); else 1
float64 real_time_factor          # MISSION_COMPLETE: sim s per wall s of the run; else 0
string detail
