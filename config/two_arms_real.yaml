# The default cell for real arms (two_arms.launch sim:=false starts with it): the same two UR5 arms on one base box
# as config/two_arms.yaml, with the margins a real cell should have (README, "Real arms"):
# - padding 0.005 m: every robot body keeps 5 mm from the other arm and the environment, so bodies each within
#   2.5 mm of where the models and the plans put them (a UR's tracking error and repeatability are well below that;
#   the fitted primitives enclose the links) never touch (docs/collision_model.md: padding >= 2 eps). It is the
#   largest round value the mounting leaves room for: the shoulder links turn 9.2 mm above the base box, and
#   certified motions keep motion_clearance beyond the padding. Cells with larger uncertainty (objects placed by
#   eye) need their objects modelled larger;
# - time_margin 0.1 s: every plan holds while two arms' timing errors differ by up to 0.1 s (goal delivery over the
#   network, ur_robot_driver's start, a loaded PC), and an arm more than 0.1 s behind its plan makes the commander
#   protect the others.
name: two_arms
frame: world

arms:
  - name: left_arm
    model: ur5                   # config/models/<model>.yaml describes the arm's chain and collision shapes
    prefix: left_                # prepended to every link and joint name of this arm
    base_xyz: [-0.25, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: right_arm
    model: ur5
    prefix: right_
    base_xyz: [0.25, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]

# Static obstacles known at start. More can be added, moved and removed at run time.
# type: box (size: [x, y, z]), sphere (radius), cylinder (radius, length along local z).
environment:
  - name: base_box
    type: box
    size: [0.70, 0.25, 0.025]
    xyz: [0.0, 0.0, 0.0125]      # lies on the ground, top face at z = 0.025
    rpy: [0.0, 0.0, 0.0]
  - name: ground
    type: box
    size: [2.0, 2.0, 0.02]
    xyz: [0.0, 0.0, -0.025]
    rpy: [0.0, 0.0, 0.0]

collision:
  padding: 0.005                 # m added to every robot shape in a state check (see above)
  motion_clearance: 0.001        # certified motions keep this (m) beyond the padding at every instant
  time_margin: 0.1               # s: a planned state at t is certified free of the other arms over [t - 0.1, t + 0.1]
