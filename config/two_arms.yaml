# The default cell: two UR5 arms on one base box (the paper's harvesting cell).
# Every length is in metres, every angle in radians, every pose in the `world` frame.
# Nothing in the code assumes two arms: add a third entry under `arms` for a third arm.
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
  padding: 0.0                   # clearance margin (m) added to every robot shape in a state check
  motion_clearance: 0.001        # certified motions keep this (m) beyond the padding at every instant
  time_margin: 0.05              # s: a planned state at t is certified free of the other arms over [t - 0.05, t + 0.05]
