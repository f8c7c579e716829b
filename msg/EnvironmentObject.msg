# An obstacle in the cell's world frame.
string name
string type                   # box, sphere, cylinder, capsule or mesh
float64[] dimensions          # box: [x, y, z]; sphere: [radius]; cylinder and capsule: [radius, length];
                              # mesh: its scale [x, y, z] (empty = 1, 1, 1)
geometry_msgs/Pose pose       # in the cell frame (world)
string mesh                   # mesh: an STL, DAE or OBJ file (a path, file:// or package:// URI), or empty with
geometry_msgs/Point[] vertices  # the triangles given inline: their corners in the object's frame (before scale)
uint32[] triangles            # and three indices into vertices per triangle
