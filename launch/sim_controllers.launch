<!-- The simulated arm controllers of a cell, one node per arm of its configuration, in namespace ns: each,
     <arm>_controller_sim, serves <arm>_controller/follow_joint_trajectory and publishes its arm's joints on
     joint_states at ~rate (see src/multi_arm_planner/sim_controller.py for the parameters). The sim_controllers node
     reads the configuration and starts them (src/multi_arm_planner/sim_controllers.py). -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="ns" default="two_arms"/>
  <arg name="rate" default="125"/>
  <arg name="required" default="true"/>  <!-- false: the launch survives a controller's death (fault tests) -->
  <group ns="$(arg ns)">
    <node pkg="multi_arm_planner" type="sim_controllers" name="sim_controllers" output="screen"
          required="$(arg required)">
      <param name="config" value="$(arg config)"/>
      <param name="rate" value="$(arg rate)" type="double"/>
      <param name="required" value="$(arg required)"/>
    </node>
  </group>
</launch>
