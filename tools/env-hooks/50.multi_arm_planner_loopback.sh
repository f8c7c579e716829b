# multi_arm_planner (sourced by the workspace's setup.sh): ROS 1 has no authentication, so unless the user chose an
# address (ROS_IP or ROS_HOSTNAME), the master and every node started from this shell bind to loopback only.
if [ -z "${ROS_IP:-}" ] && [ -z "${ROS_HOSTNAME:-}" ]; then
  export ROS_IP=127.0.0.1
fi
