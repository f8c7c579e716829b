#pragma once
// Loading the default cell (urdf/two_arms.urdf + config/two_arms.yaml) for the core tests.
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "multi_arm_planner/cell_model.h"

namespace multi_arm_planner::core {
namespace test {

inline std::string readFile(const std::string& relative) {
  std::ifstream in(std::string(MAP_SOURCE_DIR) + "/" + relative);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::shared_ptr<const CellModel> defaultCell() {
  static auto cell = CellModel::load(readFile("urdf/two_arms.urdf"), parseCellConfig(readFile("config/two_arms.yaml")));
  return cell;
}

inline Eigen::VectorXd randomState(const CellModel& cell, std::mt19937& rng) {
  Eigen::VectorXd q(cell.numJoints());
  std::uniform_real_distribution<double> u(-M_PI, M_PI);
  for (int i = 0; i < q.size(); ++i) q[i] = u(rng);
  return q;
}

}  // namespace test
}  // namespace multi_arm_planner::core
