# Four UR5 arms on two bases facing each other across a row (issue 14). Each base is the default cell's
# (config/two_arms.yaml: two arms 0.5 m apart on a 0.70 m box); the bases stand 1.2 m apart, and the row between
# them (y = 0) is within reach of all four, so every pair of arms shares some of it. The north base is turned by
# pi: seen from it, its east arm is on the left, so a joint state of the default cell's left arm puts the north-east
# arm where it puts the left arm relative to its base (and likewise right and north-west). Lengths in metres,
# angles in radians, poses in `world`.
name: four_arms
frame: world

arms:
  - name: south_west_arm
    model: ur5
    prefix: south_west_
    base_xyz: [-0.25, -0.6, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: south_east_arm
    model: ur5
    prefix: south_east_
    base_xyz: [0.25, -0.6, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: north_west_arm
    model: ur5
    prefix: north_west_
    base_xyz: [-0.25, 0.6, 0.025]
    base_rpy: [0.0, 0.0, 3.141592653589793]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: north_east_arm
    model: ur5
    prefix: north_east_
    base_xyz: [0.25, 0.6, 0.025]
    base_rpy: [0.0, 0.0, 3.141592653589793]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]

environment:
  - name: south_base
    type: box
    size: [0.70, 0.25, 0.025]
    xyz: [0.0, -0.6, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: north_base
    type: box
    size: [0.70, 0.25, 0.025]
    xyz: [0.0, 0.6, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: ground
    type: box
    size: [3.0, 3.0, 0.02]
    xyz: [0.0, 0.0, -0.025]
    rpy: [0.0, 0.0, 0.0]

collision:
  padding: 0.0                   # clearance margin (m) added to every robot shape in a state check
  motion_clearance: 0.001        # certified motions keep this (m) beyond the padding at every instant
  time_margin: 0.05              # s: a planned state at t is certified free of the other arms over [t - 0.05, t + 0.05]
