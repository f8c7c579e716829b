# The Commander's status, published at 10 Hz (the paper's fields first).
GroupCommanderStatus left_arm
GroupCommanderStatus right_arm
GoalPose[] queue                        # waiting goals, in priority order
Header header
GroupCommanderStatus[] arms             # every arm, in cell order (cells with any number of arms)
uint32 received
uint32 reached
uint32 rejected
uint32 discarded
uint32 cleared
uint32 expired
uint32 reworks                          # stretches reworked by the Planner so far
