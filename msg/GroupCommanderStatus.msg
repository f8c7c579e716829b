# One arm as its GroupCommander sees it (the paper's fields first).
string status                          # idle, planning, waiting, moving, unavailable
bool is_moving
string[] goals_list                    # goals this arm has handled, newest last
geometry_msgs/PoseStamped current_pose # tool link pose in world
string arm
float64[] joint_positions
string current_goal                    # description of the goal being worked on, empty when idle
