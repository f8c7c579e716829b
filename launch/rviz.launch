<!-- rviz on the running cell (config/rviz/two_arms.rviz: robot model, tf, the cell's markers, the contacts of failed
     state-validity checks) and the cell_markers node that draws the environment, goals, committed tool paths and
     collisions; both in namespace ns (the rviz configuration's topics are relative to it). Included by cell.launch
     (and two_arms.launch) with rviz:=true. -->
<launch>
  <arg name="config" default="$(find multi_arm_planner)/config/two_arms.yaml"/>
  <arg name="rviz_config" default="$(find multi_arm_planner)/config/rviz/two_arms.rviz"/>
  <arg name="ns" default="two_arms"/>
  <group ns="$(arg ns)">
    <node pkg="multi_arm_planner" type="cell_markers" name="cell_markers" output="screen">
      <param name="config" value="$(arg config)"/>
    </node>
    <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
  </group>
</launch>
