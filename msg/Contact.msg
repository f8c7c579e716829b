# Two bodies in contact (or closer than the configured padding).
string body_a                 # link name, or environment object name
string body_b
float64 depth                 # penetration depth plus padding (m)
geometry_msgs/Point position  # world frame
