# A pose for an arm's tool link to reach (the paper's fields, unchanged).
geometry_msgs/PoseStamped pose
string assign_to     # "left_arm", "right_arm", or "" for any arm
uint8 priority       # higher is more important
