<!-- The simulated arm controllers of the default cell, one node per arm, in namespace ns: each serves
     <arm>_controller/follow_joint_trajectory and publishes its arm's joints on joint_states at ~rate
     (see src/multi_arm_planner/sim_controller.py for the parameters). For another cell, pass its config and list
     one node per arm. -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="ns" default="two_arms"/>
  <arg name="rate" default="125"/>
  <arg name="required" default="true"/>  <!-- false: the launch survives a controller's death (fault tests) -->
  <group ns="$(arg ns)">
    <node pkg="multi_arm_planner" type="sim_controller" name="left_arm_controller_sim" output="screen" required="$(arg required)">
      <param name="arm" value="left_arm"/>
      <param name="config" value="$(arg config)"/>
      <param name="rate" value="$(arg rate)"/>
    </node>
    <node pkg="multi_arm_planner" type="sim_controller" name="right_arm_controller_sim" output="screen" required="$(arg required)">
      <param name="arm" value="right_arm"/>
      <param name="config" value="$(arg config)"/>
      <param name="rate" value="$(arg rate)"/>
    </node>
  </group>
</launch>
