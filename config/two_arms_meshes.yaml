# The default cell driven by a URDF file with mesh collision geometry (urdf/two_arms_meshes.urdf, written by
# tools/make_mesh_cell: each UR5 link's primitives tessellated into an STL that contains them) and its SRDF
# (adjacent links disabled, a named home). This is how a cell is set up from a robot's own URDF: name the file,
# then each arm by its base and tool links. Launch:
#   roslaunch multi_arm_planner two_arms.launch config:=config/two_arms_meshes.yaml
name: two_arms_meshes
frame: world
urdf: urdf/two_arms_meshes.urdf   # relative paths are taken from the package directory
srdf: urdf/two_arms_meshes.srdf

arms:
  - name: left_arm
    base_link: left_base_link
    tool_link: left_tool0
    home: home                   # the SRDF's group_state "home" of group left_arm
  - name: right_arm
    base_link: right_base_link
    tool_link: right_tool0
    home: home

environment:
  - name: base_box
    type: box
    size: [0.70, 0.25, 0.025]
    xyz: [0.0, 0.0, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: ground
    type: box
    size: [2.0, 2.0, 0.02]
    xyz: [0.0, 0.0, -0.025]
    rpy: [0.0, 0.0, 0.0]

collision:
  padding: 0.0
  motion_clearance: 0.001
  time_margin: 0.05
