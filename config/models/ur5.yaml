# UR5 (CB-series) as a serial chain, with the link frames of ROS-Industrial's classic
# ur5.urdf.xacro and the DH lengths of UR's public specification:
# d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823.
# Joint origins: xyz in the parent link's frame, rpy applied after it.
base_link: base_link
tool_link: tool0
joints:
  - {name: shoulder_pan_joint,  parent: base_link,      child: shoulder_link,  xyz: [0.0, 0.0, 0.089159],     rpy: [0.0, 0.0, 0.0],                axis: [0, 0, 1], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.15, effort: 150.0}
  - {name: shoulder_lift_joint, parent: shoulder_link,  child: upper_arm_link, xyz: [0.0, 0.13585, 0.0],      rpy: [0.0, 1.5707963267948966, 0.0], axis: [0, 1, 0], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.15, effort: 150.0}
  - {name: elbow_joint,         parent: upper_arm_link, child: forearm_link,   xyz: [0.0, -0.1197, 0.425],    rpy: [0.0, 0.0, 0.0],                axis: [0, 1, 0], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.15, effort: 150.0}
  - {name: wrist_1_joint,       parent: forearm_link,   child: wrist_1_link,   xyz: [0.0, 0.0, 0.39225],      rpy: [0.0, 1.5707963267948966, 0.0], axis: [0, 1, 0], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.2, effort: 28.0}
  - {name: wrist_2_joint,       parent: wrist_1_link,   child: wrist_2_link,   xyz: [0.0, 0.093, 0.0],        rpy: [0.0, 0.0, 0.0],                axis: [0, 0, 1], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.2, effort: 28.0}
  - {name: wrist_3_joint,       parent: wrist_2_link,   child: wrist_3_link,   xyz: [0.0, 0.0, 0.09465],      rpy: [0.0, 0.0, 0.0],                axis: [0, 1, 0], lower: -3.141592653589793, upper: 3.141592653589793, velocity: 3.2, effort: 28.0}
  - {name: tool0_fixed_joint,   parent: wrist_3_link,   child: tool0,          xyz: [0.0, 0.0823, 0.0],       rpy: [-1.5707963267948966, 0.0, 0.0], type: fixed}

# Collision primitives fitted to the UR5's outer dimensions (see docs/collision_model.md).
# capsule: a cylinder of `length` along the shape's local z with hemispherical caps of `radius`.
collision:
  base_link:      [{type: cylinder, radius: 0.075, length: 0.030, xyz: [0.0, 0.0, 0.015],     rpy: [0.0, 0.0, 0.0]}]
  shoulder_link:  [{type: capsule,  radius: 0.060, length: 0.040, xyz: [0.0, 0.0, 0.0],       rpy: [0.0, 0.0, 0.0]}]
  upper_arm_link: [{type: capsule,  radius: 0.058, length: 0.060, xyz: [0.0, 0.0, 0.0],       rpy: [1.5707963267948966, 0.0, 0.0]},
                   {type: capsule,  radius: 0.054, length: 0.425, xyz: [0.0, 0.0, 0.2125],    rpy: [0.0, 0.0, 0.0]}]
  forearm_link:   [{type: capsule,  radius: 0.050, length: 0.100, xyz: [0.0, 0.060, 0.0],     rpy: [1.5707963267948966, 0.0, 0.0]},
                   {type: capsule,  radius: 0.045, length: 0.392, xyz: [0.0, 0.0, 0.196],     rpy: [0.0, 0.0, 0.0]}]
  wrist_1_link:   [{type: capsule,  radius: 0.045, length: 0.080, xyz: [0.0, 0.040, 0.0],     rpy: [1.5707963267948966, 0.0, 0.0]}]
  wrist_2_link:   [{type: capsule,  radius: 0.045, length: 0.070, xyz: [0.0, 0.0, 0.035],     rpy: [0.0, 0.0, 0.0]}]
  wrist_3_link:   [{type: cylinder, radius: 0.045, length: 0.040, xyz: [0.0, 0.062, 0.0],     rpy: [1.5707963267948966, 0.0, 0.0]}]
  tool0:          [{type: capsule,  radius: 0.035, length: 0.080, xyz: [0.0, 0.0, 0.075],     rpy: [0.0, 0.0, 0.0]}]
