#!/usr/bin/env bash
# Installs every Debian package the build, tests, benchmarks and demo need (test/python/test_dependencies.py checks
# that every program they call comes from one of these or from an Essential package): apt runs this script, git
# lists the tracked files for that check, python3-venv makes `make bench`'s venv.
# Idempotent: packages already present are not reinstalled, and apt-get update
# runs only when something is missing.
set -euo pipefail
export PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH
export DEBIAN_FRONTEND=noninteractive

PACKAGES=(
  build-essential cmake catkin ros-core-dev rosbash python3-rospy python3-rostest
  python3-actionlib libactionlib-dev ros-actionlib-msgs python3-actionlib-msgs libactionlib-msgs-dev
  ros-message-generation ros-message-runtime
  ros-std-msgs python3-std-msgs libstd-msgs-dev
  ros-geometry-msgs python3-geometry-msgs libgeometry-msgs-dev
  ros-sensor-msgs python3-sensor-msgs libsensor-msgs-dev
  ros-trajectory-msgs python3-trajectory-msgs libtrajectory-msgs-dev
  ros-visualization-msgs python3-visualization-msgs libvisualization-msgs-dev
  libompl-dev libfcl-dev libccd-dev liborocos-kdl-dev libkdl-parser-dev
  liburdfdom-dev liburdf-dev liburdfdom-tools libbullet-dev libeigen3-dev libyaml-cpp-dev libassimp-dev libtinyxml2-dev
  pybind11-dev python3-pybind11 googletest libgtest-dev
  ros-robot-state-publisher librobot-state-publisher-dev python3-tf2-ros
  python3-dev python3-numpy python3-yaml python3-pytest python3-scipy python3-matplotlib python3-tqdm python3-pil
  rviz xvfb xauth
  apt git python3-venv iproute2
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install_deps: installing ${#missing[@]} missing packages: ${missing[*]}"
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
