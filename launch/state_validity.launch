<!-- The cell description and its state-validity services: robot_description (generated from the cell
     configuration), cell_config (the configuration's YAML text), state_validity_server, rework_server and
     scene_loader, all in namespace ns. -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="ns" default="two_arms"/>
  <arg name="backend" default="fcl"/>   <!-- fcl or bullet -->
  <arg name="required" default="true"/>  <!-- false: the launch survives a server's restart (fault tests) -->
  <arg name="time_margin" default=""/>  <!-- s of timing error Rework certifies against ('': the configuration's) -->
  <!-- false: robot_description (and robot_description_semantic) are already set, as given (e.g. from xacro), and
       the configuration says urdf: robot_description -->
  <arg name="load_robot_description" default="true"/>
  <group ns="$(arg ns)">
    <param if="$(arg load_robot_description)" name="robot_description"
           command="$(find multi_arm_planner)/scripts/generate_urdf $(arg config)"/>
    <!-- MoveIt's name; empty when the configuration names no SRDF -->
    <param if="$(arg load_robot_description)" name="robot_description_semantic"
           command="$(find multi_arm_planner)/scripts/generate_urdf --srdf $(arg config)"/>
    <param name="cell_config" textfile="$(arg config)"/>
    <node pkg="multi_arm_planner" type="state_validity_server" name="state_validity_server" output="screen"
          required="$(arg required)">
      <param name="backend" value="$(arg backend)"/>
      <!-- Launching the cell starts from the configuration's environment; a restarted node keeps the edits. -->
      <param name="environment" value=""/>
      <param name="attached" value=""/>
    </node>
    <!-- OMPL rework of one arm's move around the others' trajectories (service rework); mirrors the environment
         from state_validity_server's latched topic environment. -->
    <node pkg="multi_arm_planner" type="rework_server" name="rework_server" output="screen" required="$(arg required)">
      <param name="backend" value="$(arg backend)"/>
      <param if="$(eval arg('time_margin') != '')" name="time_margin" value="$(arg time_margin)" type="double"/>
    </node>
    <!-- service load_scene: a MoveIt .scene or PlanningScene YAML into the environment, all or nothing -->
    <node pkg="multi_arm_planner" type="scene_loader" name="scene_loader" output="screen" required="$(arg required)"/>
  </group>
</launch>
