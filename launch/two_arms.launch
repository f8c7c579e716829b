<!-- The paper's cell: two UR5 arms on one base (config/two_arms.yaml; sim:=false: config/two_arms_real.yaml, the
     margins a real cell should have: 5 mm padding, 0.1 s time margin), in namespace two_arms. Everything else is
     cell.launch's, which takes the same arguments. -->
<launch>
  <arg name="sim" default="true"/>         <!-- false: no simulated controllers (real arms), the real-arm margins -->
  <arg name="config" default="$(eval find('multi_arm_planner') + ('/config/two_arms.yaml' if arg('sim') else '/config/two_arms_real.yaml'))"/>
  <arg name="planner" default="birrt"/>
  <arg name="backend" default="fcl"/>
  <arg name="budget" default="1.0"/>
  <arg name="goal_timeout" default="0.0"/>
  <arg name="rework" default="in_process"/>
  <arg name="sampler" default="uniform"/>
  <arg name="rviz" default="false"/>
  <arg name="make_way" default="true"/>
  <arg name="time_margin" default=""/>
  <arg name="load_robot_description" default="true"/>
  <include file="$(find multi_arm_planner)/launch/cell.launch" pass_all_args="true">
    <arg name="ns" value="two_arms"/>
  </include>
</launch>
