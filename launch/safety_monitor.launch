<!-- The independent safety monitor of the cell (src/multi_arm_planner/safety_monitor.py), in namespace ns: watches
     joint_states and the controllers' <arm>_controller/follow_joint_trajectory goals, publishes safety
     (multi_arm_planner/SafetyStatus). It needs only the simulated (or real) controllers, not the planner. -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="ns" default="two_arms"/>
  <arg name="dense_step" default="0.005"/>  <!-- s between the planned-motion samples -->
  <arg name="rate" default="10"/>           <!-- Hz of /<ns>/safety -->
  <group ns="$(arg ns)">
    <node pkg="multi_arm_planner" type="safety_monitor" name="safety_monitor" output="screen" required="true">
      <param name="config" value="$(arg config)"/>
      <param name="dense_step" value="$(arg dense_step)"/>
      <param name="rate" value="$(arg rate)"/>
    </node>
  </group>
</launch>
