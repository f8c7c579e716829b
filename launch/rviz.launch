<!-- rviz on the running cell (config/rviz/two_arms.rviz: robot model, tf, the cell's markers, the contacts of failed
     state-validity checks) and the cell_markers node that draws the environment, goals, committed tool paths and
     collisions; both in namespace two_arms. Included by two_arms.launch with rviz:=true. -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="rviz_config" default="$(find multi_arm_planner)/config/rviz/two_arms.rviz"/>
  <group ns="two_arms">
    <node pkg="multi_arm_planner" type="cell_markers" name="cell_markers" output="screen">
      <param name="config" value="$(arg config)"/>
    </node>
    <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
  </group>
</launch>
