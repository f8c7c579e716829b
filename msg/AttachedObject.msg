# An object an arm carries (a fruit, a tool): part of that arm for planning, rework, the safety monitor and rviz.
string link                   # the arm link it is fixed to (e.g. left_tool0; a gripper link riding on one too)
EnvironmentObject object      # its name, shape and pose in that link's frame
string[] touch_links          # links it may touch besides its own (e.g. the fingers holding it)
