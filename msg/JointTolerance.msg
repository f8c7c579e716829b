# The fields of control_msgs/JointTolerance (ROS noetic), which Debian does not package.
# The tolerances of one joint in a FollowJointTrajectory goal (path_tolerance, goal_tolerance).
# A value of 0 means "use the controller's default", a negative value means "no tolerance" (not checked).
string name
float64 position  # in radians or meters (for a revolute or prismatic joint, respectively)
float64 velocity  # in rad/sec or m/sec
float64 acceleration  # in rad/sec^2 or m/sec^2
