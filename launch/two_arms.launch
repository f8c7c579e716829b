<!-- The whole cell: robot_description and cell_config, robot_state_publisher (tf), the simulated controllers
     (sim:=false leaves them out, for real arms), state_validity_server, rework_server, dual_commander and
     safety_monitor, all in namespace two_arms. -->
<launch>
  <arg name="sim" default="true"/>         <!-- false: no simulated controllers (real arms), the real-arm margins -->
  <!-- sim:=false starts with the margins a real cell should have (config/two_arms_real.yaml: 5 mm padding, 0.1 s
       time margin) -->
  <arg name="config" default="$(eval find('multi_arm_planner') + ('/config/two_arms.yaml' if arg('sim') else '/config/two_arms_real.yaml'))"/>
  <arg name="planner" default="birrt"/>   <!-- rrt, rrt_star, birrt, birrt_star -->
  <arg name="backend" default="fcl"/>     <!-- fcl or bullet -->
  <arg name="budget" default="1.0"/>      <!-- planning budget per goal (s) -->
  <arg name="goal_timeout" default="0.0"/> <!-- seconds a goal may wait in the queue (0: forever) -->
  <arg name="rework" default="in_process"/> <!-- in_process (pybind11) or service (rework_server) -->
  <arg name="sampler" default="uniform"/>  <!-- Rework's samples: uniform, or influential (the paper's: first
                                                three joints sampled, the wrists taken from the goal) -->
  <arg name="rviz" default="false"/>       <!-- true: rviz with the cell's markers (launch/rviz.launch) -->
  <arg name="make_way" default="true"/>   <!-- an idle arm in another arm's way goes home -->
  <!-- s of timing error every plan is certified against (a planned state at t is free of the others over
       [t - time_margin, t + time_margin]); an arm further behind its plan makes the commander protect the others.
       '': the configuration's collision.time_margin -->
  <arg name="time_margin" default=""/>

  <!-- Set to its default so rospy caches it: unset, every rospy log line asks the master (ros/ros_comm#2337). -->
  <param name="/rosout_disable_topics_generation" value="false"/>

  <include file="$(find multi_arm_planner)/launch/state_validity.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="backend" value="$(arg backend)"/>
    <arg name="time_margin" value="$(arg time_margin)"/>
  </include>
  <include if="$(arg sim)" file="$(find multi_arm_planner)/launch/sim_controllers.launch">
    <arg name="config" value="$(arg config)"/>
  </include>
  <include file="$(find multi_arm_planner)/launch/safety_monitor.launch">
    <arg name="config" value="$(arg config)"/>
  </include>
  <group ns="two_arms">
    <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"/>
    <node pkg="multi_arm_planner" type="dual_commander" name="dual_commander" output="screen" required="true">
      <param name="config" value="$(arg config)"/>
      <param name="planner" value="$(arg planner)"/>
      <param name="budget" value="$(arg budget)"/>
      <param name="goal_timeout" value="$(arg goal_timeout)"/>
      <param name="rework" value="$(arg rework)"/>
      <param name="sampler" value="$(arg sampler)"/>
      <param name="make_way" value="$(arg make_way)"/>
      <param if="$(eval arg('time_margin') != '')" name="time_margin" value="$(arg time_margin)" type="double"/>
    </node>
  </group>
  <include if="$(arg rviz)" file="$(find multi_arm_planner)/launch/rviz.launch">
    <arg name="config" value="$(arg config)"/>
  </include>
</launch>
