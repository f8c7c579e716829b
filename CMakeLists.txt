cmake_minimum_required(VERSION 3.16)
project(multi_arm_planner)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

find_package(catkin REQUIRED COMPONENTS
  roscpp rospy message_generation std_msgs geometry_msgs sensor_msgs trajectory_msgs
  actionlib_msgs visualization_msgs)
find_package(Eigen3 REQUIRED)
find_package(orocos_kdl REQUIRED)
find_package(kdl_parser REQUIRED)
find_package(urdfdom REQUIRED)
find_package(fcl REQUIRED)
# Bullet's double-precision build, so distances are as exact as FCL's.
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET64 REQUIRED bullet-float64)
find_package(yaml-cpp REQUIRED)
find_package(assimp REQUIRED)
find_package(tinyxml2 REQUIRED)
find_package(ompl REQUIRED)
# Debian's catkin pulls in FindPython3 partially; ask for the development parts of /usr/bin/python3 explicitly
# so pybind11's new-style tooling has python3_add_library.
set(Python3_EXECUTABLE ${PYTHON_EXECUTABLE})
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG REQUIRED)

catkin_python_setup()
# Loopback unless the user sets ROS_IP / ROS_HOSTNAME (README, Security).
catkin_add_env_hooks(50.multi_arm_planner_loopback SHELLS sh DIRECTORY ${PROJECT_SOURCE_DIR}/tools/env-hooks)

add_message_files(FILES
  Contact.msg EnvironmentObject.msg GoalPose.msg GroupCommanderStatus.msg DualCommanderStatus.msg SafetyStatus.msg
  Environment.msg GoalEvent.msg AttachedObject.msg
  JointTolerance.msg)
add_service_files(FILES
  CheckStateValidity.srv CheckStates.srv ComputeFK.srv ComputeIK.srv EditEnvironment.srv
  Rework.srv SubmitGoal.srv ApplyEnvironment.srv LoadScene.srv AttachObject.srv)
# The fields of control_msgs/FollowJointTrajectory (not packaged by Debian): the simulated arm controllers.
add_action_files(FILES FollowJointTrajectory.action)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs trajectory_msgs
  actionlib_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES multi_arm_planner_core multi_arm_planner_collision
  CATKIN_DEPENDS message_runtime roscpp rospy std_msgs geometry_msgs sensor_msgs trajectory_msgs
  actionlib_msgs visualization_msgs)

# ---- ROS-free core: kinematics, cell model, collision scene (knows the backend interface only) ----
add_library(multi_arm_planner_core
  src/core/shape.cpp
  src/core/mesh.cpp
  src/core/srdf.cpp
  src/core/bounding_volume.cpp
  src/core/cell_config.cpp
  src/core/ur_kinematics.cpp
  src/core/arm_model.cpp
  src/core/cell_model.cpp
  src/core/collision_scene.cpp
  src/core/trajectory.cpp
  src/core/state_checker.cpp
  src/core/naive_planner.cpp
  src/core/path_quickening.cpp
  src/core/rework/rework.cpp
  src/core/rework/birrt_star.cpp)
target_include_directories(multi_arm_planner_core PUBLIC include ${EIGEN3_INCLUDE_DIR}
  ${orocos_kdl_INCLUDE_DIRS} ${kdl_parser_INCLUDE_DIRS} ${urdfdom_INCLUDE_DIRS} ${OMPL_INCLUDE_DIRS})
target_link_libraries(multi_arm_planner_core PUBLIC ${orocos_kdl_LIBRARIES} ${kdl_parser_LIBRARIES}
  ${urdfdom_LIBRARIES} yaml-cpp ${OMPL_LIBRARIES} assimp::assimp tinyxml2::tinyxml2)

# ---- Collision backends behind CollisionBackend: FCL (default) and Bullet ----
add_library(multi_arm_planner_collision
  src/core/collision/fcl_backend.cpp
  src/core/collision/bullet_backend.cpp
  src/core/collision/backend_factory.cpp)
target_include_directories(multi_arm_planner_collision PUBLIC include ${EIGEN3_INCLUDE_DIR}
  PRIVATE ${BULLET64_INCLUDE_DIRS})
target_compile_options(multi_arm_planner_collision PRIVATE ${BULLET64_CFLAGS_OTHER})
target_link_libraries(multi_arm_planner_collision PUBLIC fcl PRIVATE BulletCollision-float64 LinearMath-float64)

# ---- Thin ROS nodes ----
include_directories(include ${catkin_INCLUDE_DIRS})
add_executable(state_validity_server src/nodes/state_validity_server.cpp src/nodes/conversions.cpp)
target_link_libraries(state_validity_server multi_arm_planner_core multi_arm_planner_collision ${catkin_LIBRARIES})
add_dependencies(state_validity_server ${PROJECT_NAME}_generate_messages_cpp)
add_executable(rework_server src/nodes/rework_server.cpp src/nodes/conversions.cpp)
target_link_libraries(rework_server multi_arm_planner_core multi_arm_planner_collision ${catkin_LIBRARIES})
add_dependencies(rework_server ${PROJECT_NAME}_generate_messages_cpp)

# ---- Thin pybind11 module, private: multi_arm_planner._core ----
pybind11_add_module(_core src/bindings/module.cpp src/bindings/cell_bindings.cpp src/bindings/motion_bindings.cpp)
target_link_libraries(_core PRIVATE multi_arm_planner_core multi_arm_planner_collision)
set_target_properties(_core PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_PYTHON_DESTINATION}/${PROJECT_NAME})

# ---- Benchmark executable (run by `make bench`) ----
add_executable(state_check_benchmark_cpp bench/state_check_benchmark.cpp)
target_link_libraries(state_check_benchmark_cpp multi_arm_planner_core multi_arm_planner_collision)
add_executable(rework_benchmark_cpp bench/rework_benchmark.cpp)
target_link_libraries(rework_benchmark_cpp multi_arm_planner_core multi_arm_planner_collision pthread)

# Plain install(): catkin_install_python would also put relays into devel/lib, and since the workspace lives
# inside the package, rosrun would then find every script twice.
install(PROGRAMS scripts/generate_urdf scripts/sim_controller scripts/sim_controllers scripts/safety_monitor scripts/dual_commander
  scripts/cell_markers scripts/test_suite scripts/load_scene scripts/scene_loader scripts/plan_arm
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS multi_arm_planner_core multi_arm_planner_collision state_validity_server rework_server
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY config launch urdf DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# ---- Tests: gtest (core), pytest (Python package and bindings), rostest (nodes) ----
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  catkin_add_gtest(test_core
    test/core/test_ur_kinematics.cpp
    test/core/test_bounding_volume.cpp
    test/core/test_cell_model.cpp
    test/core/test_collision_scene.cpp
    test/core/test_trajectory.cpp
    test/core/test_state_checker.cpp
    test/core/test_rework.cpp
    test/core/test_birrt_star.cpp
    test/core/test_mesh.cpp)
  target_link_libraries(test_core multi_arm_planner_core multi_arm_planner_collision gtest_main)
  target_compile_definitions(test_core PRIVATE MAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

  set(_pytest_xml ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pytest-python.xml)
  catkin_run_tests_target(pytest python pytest-python.xml
    COMMAND "/usr/bin/python3 -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/test/python --junitxml=${_pytest_xml}"
    DEPENDENCIES _core ${PROJECT_NAME}_generate_messages_py)

  add_rostest(test/ros/state_validity_server.test DEPENDENCIES state_validity_server)
  add_rostest(test/ros/rework_server.test DEPENDENCIES rework_server state_validity_server)
  add_rostest(test/ros/sim_controller.test DEPENDENCIES _core ${PROJECT_NAME}_generate_messages_py)
  add_rostest(test/ros/safety_monitor.test)
  add_rostest(test/ros/two_arms.test)
  add_rostest(test/ros/rework_service_cell.test)
  add_rostest(test/ros/faults.test)
  add_rostest(test/ros/timing.test)
  add_rostest(test/ros/bad_input.test)
  add_rostest(test/ros/rviz.test DEPENDENCIES ${PROJECT_NAME}_generate_messages_py)
  add_rostest(test/ros/test_suite.test)
  add_rostest(test/ros/four_arms.test)
  add_rostest(test/ros/two_arms_meshes.test)
endif()
