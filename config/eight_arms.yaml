# Eight UR5 arms on four bases along a row (issue 14): each base carries two arms, and every arm stands 1.2 m from
# its neighbours, so each shares the row between them with both neighbours, and no arm can reach the one after
# its neighbour (CollisionScene never checks those pairs: "workspaces apart"). The row runs along x in front of
# them (y > 0). Everything else as in config/two_arms.yaml (lengths in metres, angles in radians, poses in `world`).
name: eight_arms
frame: world

arms:
  - name: arm1
    model: ur5
    prefix: arm1_
    base_xyz: [-4.2, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm2
    model: ur5
    prefix: arm2_
    base_xyz: [-3.0, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm3
    model: ur5
    prefix: arm3_
    base_xyz: [-1.8, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm4
    model: ur5
    prefix: arm4_
    base_xyz: [-0.6, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm5
    model: ur5
    prefix: arm5_
    base_xyz: [0.6, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm6
    model: ur5
    prefix: arm6_
    base_xyz: [1.8, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm7
    model: ur5
    prefix: arm7_
    base_xyz: [3.0, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
  - name: arm8
    model: ur5
    prefix: arm8_
    base_xyz: [4.2, 0.0, 0.025]
    base_rpy: [0.0, 0.0, 0.0]
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]

environment:
  - name: base1
    type: box
    size: [1.45, 0.25, 0.025]
    xyz: [-3.6, 0.0, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: base2
    type: box
    size: [1.45, 0.25, 0.025]
    xyz: [-1.2, 0.0, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: base3
    type: box
    size: [1.45, 0.25, 0.025]
    xyz: [1.2, 0.0, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: base4
    type: box
    size: [1.45, 0.25, 0.025]
    xyz: [3.6, 0.0, 0.0125]
    rpy: [0.0, 0.0, 0.0]
  - name: ground
    type: box
    size: [10.0, 2.0, 0.02]
    xyz: [0.0, 0.0, -0.025]
    rpy: [0.0, 0.0, 0.0]

collision:
  padding: 0.0                   # clearance margin (m) added to every robot shape in a state check
  motion_clearance: 0.001        # certified motions keep this (m) beyond the padding at every instant
  time_margin: 0.05              # s: a planned state at t is certified free of the other arms over [t - 0.05, t + 0.05]
