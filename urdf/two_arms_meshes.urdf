<?xml version="1.0"?>
<!-- Written by tools/make_mesh_cell: the default cell with mesh collision geometry. Do not edit. -->
<robot name="two_arms_meshes">
  <material name="arm">
    <color rgba="0.7 0.7 0.75 1" />
  </material>
  <material name="joint">
    <color rgba="0.2 0.4 0.8 1" />
  </material>
  <link name="world" />
  <link name="left_base_link">
    <visual>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.075" length="0.03" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/base_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_shoulder_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.06" length="0.04" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/shoulder_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_upper_arm_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.058" length="0.06" />
      </geometry>
      <material name="arm" />
    </visual>
    <visual>
      <origin xyz="0.0 0.0 0.2125" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.054" length="0.425" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/upper_arm_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_forearm_link">
    <visual>
      <origin xyz="0.0 0.06 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.05" length="0.1" />
      </geometry>
      <material name="arm" />
    </visual>
    <visual>
      <origin xyz="0.0 0.0 0.196" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.392" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/forearm_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_wrist_1_link">
    <visual>
      <origin xyz="0.0 0.04 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.08" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_1_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_wrist_2_link">
    <visual>
      <origin xyz="0.0 0.0 0.035" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.07" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_2_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_wrist_3_link">
    <visual>
      <origin xyz="0.0 0.062 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.04" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_3_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="left_tool0">
    <visual>
      <origin xyz="0.0 0.0 0.075" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.035" length="0.08" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/tool0.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="left_base_mount_joint" type="fixed">
    <parent link="world" />
    <child link="left_base_link" />
    <origin xyz="-0.25 0.0 0.025" rpy="0.0 0.0 0.0" />
  </joint>
  <joint name="left_shoulder_pan_joint" type="revolute">
    <parent link="left_base_link" />
    <child link="left_shoulder_link" />
    <origin xyz="0.0 0.0 0.089159" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="left_shoulder_lift_joint" type="revolute">
    <parent link="left_shoulder_link" />
    <child link="left_upper_arm_link" />
    <origin xyz="0.0 0.13585 0.0" rpy="0.0 1.5707963267948966 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_upper_arm_link" />
    <child link="left_forearm_link" />
    <origin xyz="0.0 -0.1197 0.425" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="left_wrist_1_joint" type="revolute">
    <parent link="left_forearm_link" />
    <child link="left_wrist_1_link" />
    <origin xyz="0.0 0.0 0.39225" rpy="0.0 1.5707963267948966 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="left_wrist_2_joint" type="revolute">
    <parent link="left_wrist_1_link" />
    <child link="left_wrist_2_link" />
    <origin xyz="0.0 0.093 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="left_wrist_3_joint" type="revolute">
    <parent link="left_wrist_2_link" />
    <child link="left_wrist_3_link" />
    <origin xyz="0.0 0.0 0.09465" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="left_tool0_fixed_joint" type="fixed">
    <parent link="left_wrist_3_link" />
    <child link="left_tool0" />
    <origin xyz="0.0 0.0823 0.0" rpy="-1.5707963267948966 0.0 0.0" />
  </joint>
  <link name="right_base_link">
    <visual>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.075" length="0.03" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/base_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_shoulder_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.06" length="0.04" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/shoulder_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_upper_arm_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.058" length="0.06" />
      </geometry>
      <material name="arm" />
    </visual>
    <visual>
      <origin xyz="0.0 0.0 0.2125" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.054" length="0.425" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/upper_arm_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_forearm_link">
    <visual>
      <origin xyz="0.0 0.06 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.05" length="0.1" />
      </geometry>
      <material name="arm" />
    </visual>
    <visual>
      <origin xyz="0.0 0.0 0.196" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.392" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/forearm_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_wrist_1_link">
    <visual>
      <origin xyz="0.0 0.04 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.08" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_1_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_wrist_2_link">
    <visual>
      <origin xyz="0.0 0.0 0.035" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.07" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_2_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_wrist_3_link">
    <visual>
      <origin xyz="0.0 0.062 0.0" rpy="1.5707963267948966 0.0 0.0" />
      <geometry>
        <cylinder radius="0.045" length="0.04" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/wrist_3_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="right_tool0">
    <visual>
      <origin xyz="0.0 0.0 0.075" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.035" length="0.08" />
      </geometry>
      <material name="arm" />
    </visual>
    <collision name="mesh">
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="package://multi_arm_planner/urdf/meshes/ur5/tool0.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="right_base_mount_joint" type="fixed">
    <parent link="world" />
    <child link="right_base_link" />
    <origin xyz="0.25 0.0 0.025" rpy="0.0 0.0 0.0" />
  </joint>
  <joint name="right_shoulder_pan_joint" type="revolute">
    <parent link="right_base_link" />
    <child link="right_shoulder_link" />
    <origin xyz="0.0 0.0 0.089159" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="right_shoulder_lift_joint" type="revolute">
    <parent link="right_shoulder_link" />
    <child link="right_upper_arm_link" />
    <origin xyz="0.0 0.13585 0.0" rpy="0.0 1.5707963267948966 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="right_elbow_joint" type="revolute">
    <parent link="right_upper_arm_link" />
    <child link="right_forearm_link" />
    <origin xyz="0.0 -0.1197 0.425" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.15" />
  </joint>
  <joint name="right_wrist_1_joint" type="revolute">
    <parent link="right_forearm_link" />
    <child link="right_wrist_1_link" />
    <origin xyz="0.0 0.0 0.39225" rpy="0.0 1.5707963267948966 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="right_wrist_2_joint" type="revolute">
    <parent link="right_wrist_1_link" />
    <child link="right_wrist_2_link" />
    <origin xyz="0.0 0.093 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="right_wrist_3_joint" type="revolute">
    <parent link="right_wrist_2_link" />
    <child link="right_wrist_3_link" />
    <origin xyz="0.0 0.0 0.09465" rpy="0.0 0.0 0.0" />
    <axis xyz="0.0 1.0 0.0" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="28.0" velocity="3.2" />
  </joint>
  <joint name="right_tool0_fixed_joint" type="fixed">
    <parent link="right_wrist_3_link" />
    <child link="right_tool0" />
    <origin xyz="0.0 0.0823 0.0" rpy="-1.5707963267948966 0.0 0.0" />
  </joint>
</robot>
