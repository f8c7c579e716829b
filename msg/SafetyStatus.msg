# The independent safety monitor's view of the executed motion.
Header header
float64 min_arm_arm_distance            # now (m); +inf with one arm
float64 min_arm_environment_distance    # now (m)
float64 min_arm_arm_distance_ever
uint32 collisions                       # collision events seen since start
string last_collision                   # "body_a / body_b at t", empty if none (for people)
float64 last_collision_time             # t of the last collision event (s, the cell's clock); 0 if none
float64 min_time_margin                 # s: how close in time two arms' bodies came to the same place at the latest
                                        # joint state (one of them is where the other was that long ago; resolution
                                        # 0.02 s; +inf beyond 0.3 s): how much of the planner's time margin is used
float64 min_time_margin_ever            # the same over every checked joint state
