# The independent safety monitor's view of the executed motion.
Header header
float64 min_arm_arm_distance            # now (m); +inf with one arm
float64 min_arm_environment_distance    # now (m)
float64 min_arm_arm_distance_ever
uint32 collisions                       # collision events seen since start
string last_collision                   # "body_a / body_b at t", empty if none (for people)
float64 last_collision_time             # t of the last collision event (s, the cell's clock); 0 if none
