# The authentication that ends AgentState, AgentCommand and Mission (swarmlift_ros/auth.py).
# Where the middleware has no DDS Security, the sim and the agents of one run share a secret;
# mac is keyed BLAKE2b-256, under a key of the message's topic, over the message's serialized CDR
# bytes before mac (so mac is the last 32 bytes of the CDR). All zero: authentication off.
uint64 run                        # the run's id, drawn by the sim at start; 0: no run
uint8[32] mac
