# An obstacle in the cell's world frame.
string name
string type                   # box, sphere, cylinder or capsule
float64[] dimensions          # box: [x, y, z]; sphere: [radius]; cylinder and capsule: [radius, length]
geometry_msgs/Pose pose       # in the cell frame (world)
