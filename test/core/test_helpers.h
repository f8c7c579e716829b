#pragma once
// Loading the default cell (urdf/two_arms.urdf + config/two_arms.yaml) and the other shipped cells for the core
// tests, and OMPL's seed.
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <ompl/util/RandomNumbers.h>

#include "multi_arm_planner/cell_model.h"

namespace multi_arm_planner::core {
namespace test {

// Every OMPL generator takes its seed from one process-wide generator, whose seed only counts when it is set before
// the first generator exists. Set during static initialisation (one definition for the whole test binary, as an
// inline variable), so each run of the binary with the same tests plans alike and a failure can be replayed.
inline const bool kOmplSeeded = (ompl::RNG::setSeed(20240607), true);

inline std::string readFile(const std::string& relative) {
  std::ifstream in(std::string(MAP_SOURCE_DIR) + "/" + relative);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A shipped cell: urdf/<name>.urdf (committed, test_urdf.py keeps it the generated one) + config/<name>.yaml.
inline std::shared_ptr<const CellModel> shippedCell(const std::string& name) {
  return CellModel::load(readFile("urdf/" + name + ".urdf"), parseCellConfig(readFile("config/" + name + ".yaml")));
}

inline std::shared_ptr<const CellModel> defaultCell() {
  static auto cell = shippedCell("two_arms");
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

namespace multi_arm_planner::core::test {

// Configurations of the paper's Table I trial (section V): the left arm's tool in front of it at half its home
// height, and a right-arm goal close to it whose straight path from home runs into the parked left arm.
inline Eigen::VectorXd leftInFront() {
  Eigen::VectorXd q(6);
  q << 1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2200879940265308,
      -1.5707963267948961;
  return q;
}
inline Eigen::VectorXd rightNearLeft() {
  Eigen::VectorXd q(6);
  q << -0.654, -1.828, -1.761, 0.448, 0.654, 1.571;
  return q;
}
inline Eigen::VectorXd armHome() { return defaultCell()->home().head(6); }

}  // namespace multi_arm_planner::core::test
