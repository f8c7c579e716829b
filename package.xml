<?xml version="1.0"?>
<package format="2">
  <name>multi_arm_planner</name>
  <version>0.1.0</version>
  <description>
    Collision-free synchronous motion for several robot arms in one shared cell: a Commander with a priority
    queue of goal poses, one GroupCommander per arm, and a Planner that checks each new trajectory against the
    other arms' trajectories in time and reworks colliding stretches with OMPL's RRT family. C++ core
    (KDL + FCL/Bullet + OMPL), pybind11 bindings, roscpp services and rospy nodes.
  </description>
  <maintainer email="maintainers@multi-arm-planner.org">multi_arm_planner maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <build_depend>eigen</build_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_depend>libfcl-dev</build_depend>
  <build_depend>bullet</build_depend>
  <build_depend>yaml-cpp</build_depend>
  <depend>assimp</depend>
  <depend>roscpp</depend>
  <depend>rospy</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>actionlib_msgs</depend>
  <depend>visualization_msgs</depend>
  <exec_depend>actionlib</exec_depend>
  <depend>orocos_kdl</depend>
  <depend>kdl_parser</depend>
  <depend>urdfdom</depend>
  <depend>ompl</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
</package>
