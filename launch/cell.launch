<!-- Any cell from its configuration alone: robot_description and cell_config, robot_state_publisher (tf), one
     simulated controller per arm (sim:=false leaves them out, for real arms), state_validity_server, rework_server,
     dual_commander and safety_monitor, all in namespace ns (default: the configuration file's name, e.g. four_arms).
     roslaunch multi_arm_planner cell.launch config:=config/four_arms.yaml
     A relative config path is taken from the package's directory. two_arms.launch is this with the paper's cell. -->
<launch>
  <arg name="config" default="config/two_arms.yaml"/>
  <arg name="config_path" default="$(eval arg('config') if arg('config').startswith('/') else find('multi_arm_planner') + '/' + arg('config'))"/>
  <arg name="ns" default="$(eval arg('config').split('/')[-1].rsplit('.', 1)[0])"/>
  <arg name="sim" default="true"/>         <!-- false: no simulated controllers (real arms) -->
  <arg name="rate" default="125"/>         <!-- Hz of each simulated controller and its joint_states -->
  <!-- The cell on several hosts, one master: each host launches its part (e.g. planning:=false on the arms' host,
       sim:=false monitor:=false on the planning host). -->
  <arg name="planning" default="true"/>    <!-- false: no servers, robot_state_publisher or commander -->
  <arg name="monitor" default="true"/>     <!-- false: no safety monitor -->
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
  <!-- false: robot_description (and robot_description_semantic) are set already, as given; the configuration says
       urdf: robot_description -->
  <arg name="load_robot_description" default="true"/>

  <!-- Set to its default so rospy caches it: unset, every rospy log line asks the master (ros/ros_comm#2337). -->
  <param name="/rosout_disable_topics_generation" value="false"/>

  <include if="$(arg planning)" file="$(find multi_arm_planner)/launch/state_validity.launch">
    <arg name="config" value="$(arg config_path)"/>
    <arg name="ns" value="$(arg ns)"/>
    <arg name="backend" value="$(arg backend)"/>
    <arg name="time_margin" value="$(arg time_margin)"/>
    <arg name="load_robot_description" value="$(arg load_robot_description)"/>
  </include>
  <include if="$(arg sim)" file="$(find multi_arm_planner)/launch/sim_controllers.launch">
    <arg name="config" value="$(arg config_path)"/>
    <arg name="ns" value="$(arg ns)"/>
    <arg name="rate" value="$(arg rate)"/>
  </include>
  <include if="$(arg monitor)" file="$(find multi_arm_planner)/launch/safety_monitor.launch">
    <arg name="config" value="$(arg config_path)"/>
    <arg name="ns" value="$(arg ns)"/>
  </include>
  <group if="$(arg planning)" ns="$(arg ns)">
    <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher"/>
    <node pkg="multi_arm_planner" type="dual_commander" name="dual_commander" output="screen" required="true">
      <param name="config" value="$(arg config_path)"/>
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
    <arg name="config" value="$(arg config_path)"/>
    <arg name="ns" value="$(arg ns)"/>
  </include>
</launch>
