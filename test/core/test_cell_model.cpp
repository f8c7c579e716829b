// The cell model: URDF + config loading, forward kinematics of every link, IK round trips, motion bounds.
#include <gtest/gtest.h>
#include <kdl/chainfksolverpos_recursive.hpp>

#include <algorithm>
#include <map>

#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {

using test::defaultCell;

TEST(CellModel, LoadsTheDefaultCell) {
  auto cell = defaultCell();
  ASSERT_EQ(cell->arms().size(), 2u);
  EXPECT_EQ(cell->arms()[0].name(), "left_arm");
  EXPECT_EQ(cell->arms()[1].name(), "right_arm");
  ASSERT_EQ(cell->numJoints(), 12u);
  EXPECT_EQ(cell->jointNames()[0], "left_shoulder_pan_joint");
  EXPECT_EQ(cell->jointNames()[5], "left_wrist_3_joint");
  EXPECT_EQ(cell->jointNames()[6], "right_shoulder_pan_joint");
  EXPECT_EQ(cell->jointOffset(1), 6u);
  EXPECT_NEAR(cell->home()[1], -M_PI / 2, 1e-12);
  EXPECT_NEAR(cell->arms()[0].limits()[0].velocity, 3.15, 1e-12);
  EXPECT_NEAR(cell->arms()[0].limits()[4].velocity, 3.2, 1e-12);
  EXPECT_NEAR(cell->arms()[0].limits()[2].lower, -M_PI, 1e-12);
  EXPECT_EQ(cell->arms()[0].linkNames().back(), "left_tool0");
  EXPECT_GE(cell->bodies().size(), 20u);
  EXPECT_EQ(cell->config().environment.size(), 2u);
}

// The contract: upright at (0, -pi/2, 0, 0, 0, 0) puts tool0 at (+0.09465, +0.19145, 0.906409) from the base.
TEST(CellModel, ForwardKinematicsMatchesHandComputedPoses) {
  auto cell = defaultCell();
  const double home[6] = {0, -M_PI / 2, 0, 0, 0, 0};
  Eigen::Vector3d left = cell->arms()[0].toolPose(home).translation();
  EXPECT_NEAR(left.x(), -0.25 + 0.09465, 1e-9);
  EXPECT_NEAR(left.y(), 0.19145, 1e-9);
  EXPECT_NEAR(left.z(), 0.025 + 0.906409, 1e-9);
  Eigen::Vector3d right = cell->arms()[1].toolPose(home).translation();
  EXPECT_NEAR(right.x(), 0.25 + 0.09465, 1e-9);

  // All zeros: upper arm and forearm horizontal along +x; wrist 2 points the flange down, tool0's z along +y.
  const double zero[6] = {0, 0, 0, 0, 0, 0};
  Eigen::Isometry3d t = cell->arms()[0].toolPose(zero);
  EXPECT_NEAR(t.translation().x(), -0.25 + 0.425 + 0.39225, 1e-9);
  EXPECT_NEAR(t.translation().y(), 0.13585 - 0.1197 + 0.093 + 0.0823, 1e-9);
  EXPECT_NEAR(t.translation().z(), 0.025 + 0.089159 - 0.09465, 1e-9);
  EXPECT_NEAR((t.linear().col(2) - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-9);
}

TEST(CellModel, FastForwardKinematicsEqualsKdl) {
  auto cell = defaultCell();
  std::mt19937 rng(3);
  for (const auto& arm : cell->arms()) {
    KDL::ChainFkSolverPos_recursive kdl(arm.chain());
    std::vector<Eigen::Isometry3d> poses(arm.numLinks());
    for (int trial = 0; trial < 200; ++trial) {
      Eigen::VectorXd q = test::randomState(*cell, rng).head(arm.numJoints());
      KDL::JntArray jq(arm.numJoints());
      for (std::size_t j = 0; j < arm.numJoints(); ++j) jq(j) = q[j];
      arm.linkPoses(q.data(), poses.data());
      for (std::size_t l = 0; l < arm.numLinks(); ++l) {
        KDL::Frame f;
        ASSERT_GE(kdl.JntToCart(jq, f, static_cast<int>(l) + 1), 0);
        for (int r = 0; r < 3; ++r) {
          EXPECT_NEAR(poses[l].translation()(r), f.p(r), 1e-12);
          for (int c = 0; c < 3; ++c) EXPECT_NEAR(poses[l].linear()(r, c), f.M(r, c), 1e-12);
        }
      }
    }
  }
}

TEST(CellModel, UrArmsUseTheClosedFormIk) {
  auto cell = defaultCell();
  for (const auto& arm : cell->arms()) EXPECT_TRUE(arm.hasAnalyticIk()) << arm.name();
}

TEST(CellModel, IkRoundTripsOnRandomReachablePoses) {
  auto cell = defaultCell();
  std::mt19937 rng(11);
  const int trials = 500;
  for (int trial = 0; trial < trials; ++trial) {
    const ArmModel& arm = cell->arms()[trial % 2];
    Eigen::VectorXd q = test::randomState(*cell, rng).head(6);
    const Eigen::Isometry3d pose = arm.toolPose(q.data());
    auto solutions = arm.inverseKinematics(pose, q.data());
    ASSERT_FALSE(solutions.empty());
    // Nearest to the seed first, and the seed itself is a solution.
    EXPECT_LT((solutions.front() - q).cwiseAbs().maxCoeff(), 1e-7);
    for (const auto& s : solutions) {
      const Eigen::Isometry3d back = arm.toolPose(s.data());
      EXPECT_LT((back.translation() - pose.translation()).norm(), 1e-9);
      EXPECT_LT((back.linear() - pose.linear()).norm(), 1e-9);
      EXPECT_TRUE(arm.withinLimits(s.data()));
    }
    // At most the 8 UR branches, each distinct (near the edge of reach some branches leave the workspace).
    EXPECT_LE(solutions.size(), 8u);
    for (std::size_t i = 0; i < solutions.size(); ++i)
      for (std::size_t k = i + 1; k < solutions.size(); ++k)
        EXPECT_GT((solutions[i] - solutions[k]).cwiseAbs().maxCoeff(), 1e-6);
  }
}

// Deep inside the workspace, away from singularities, all 8 branches exist.
TEST(CellModel, IkFindsAllEightSolutionsInsideTheWorkspace) {
  auto cell = defaultCell();
  const double q[6] = {0.3, -1.2, 1.1, -0.9, 1.2, 0.4};
  EXPECT_EQ(cell->arms()[0].inverseKinematics(cell->arms()[0].toolPose(q)).size(), 8u);
}

TEST(CellModel, UnreachablePoseHasNoIkSolution) {
  auto cell = defaultCell();
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() = Eigen::Vector3d(2.0, 0.0, 0.5);
  EXPECT_TRUE(cell->arms()[0].inverseKinematics(far).empty());
}

// A chain that is not UR-shaped (wrist 2 moved off the UR geometry) falls back to KDL's numeric solver.
TEST(CellModel, NonUrChainUsesNumericIk) {
  std::string urdf = test::readFile("urdf/two_arms.urdf");
  const std::string from = "<joint name=\"left_wrist_2_joint\" type=\"revolute\"><parent link=\"left_wrist_1_link\"/>"
                           "<child link=\"left_wrist_2_link\"/><origin xyz=\"0.0 0.093 0.0\"";
  const auto at = urdf.find(from);
  ASSERT_NE(at, std::string::npos);
  urdf.replace(at, from.size(), "<joint name=\"left_wrist_2_joint\" type=\"revolute\"><parent link=\"left_wrist_1_link\"/>"
                                "<child link=\"left_wrist_2_link\"/><origin xyz=\"0.02 0.093 0.03\"");
  auto cell = CellModel::load(urdf, parseCellConfig(test::readFile("config/two_arms.yaml")));
  const ArmModel& arm = cell->arms()[0];
  EXPECT_FALSE(arm.hasAnalyticIk());
  EXPECT_TRUE(cell->arms()[1].hasAnalyticIk());
  std::mt19937 rng(5);
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd q = test::randomState(*cell, rng).head(6);
    const Eigen::Isometry3d pose = arm.toolPose(q.data());
    auto solutions = arm.inverseKinematics(pose, q.data());
    ASSERT_FALSE(solutions.empty());
    for (const auto& s : solutions) EXPECT_LT((arm.toolPose(s.data()).translation() - pose.translation()).norm(), 1e-9);
  }
}

// The bound behind certified motion checks: no body point may move farther than sum |dq_j| * bound_j.
TEST(CellModel, MotionBoundHoldsForRandomMotions) {
  auto cell = defaultCell();
  const ArmModel& arm = cell->arms()[0];
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> step(-0.3, 0.3);
  std::vector<Eigen::Isometry3d> p1(arm.numLinks()), p2(arm.numLinks());
  for (int trial = 0; trial < 2000; ++trial) {
    Eigen::VectorXd q1 = test::randomState(*cell, rng).head(6), q2 = q1;
    for (int j = 0; j < 6; ++j) q2[j] += step(rng);
    arm.linkPoses(q1.data(), p1.data());
    arm.linkPoses(q2.data(), p2.data());
    for (const auto& body : cell->bodies()) {
      if (body.arm != 0) continue;
      double bound = 0.0;
      for (int j = 0; j < 6; ++j)
        bound += std::abs(q2[j] - q1[j]) * (j == arm.lastJointBefore(body.link_index)
                                                ? body.own_axis_reach
                                                : arm.motionBound(body.link_index, j, body.extent));
      // Points on the body's surface: the ends of its capsule axis pushed out by its radius in random directions.
      for (int k = 0; k < 8; ++k) {
        Eigen::Vector3d dir = Eigen::Vector3d::Random().normalized();
        const double along = (k % 2 ? 0.5 : -0.5) * body.shape.length;
        const double r = body.shape.type == Shape::Type::Box ? 0.0 : body.shape.radius;
        const Eigen::Vector3d local = body.local * (Eigen::Vector3d(0, 0, along) + r * dir);
        const double moved = (p2[body.link_index] * local - p1[body.link_index] * local).norm();
        EXPECT_LE(moved, bound + 1e-12) << body.link;
      }
    }
  }
}

// The bound holds wherever the joints are (within their limits or not), and for a UR5 it is close to the farthest
// point seen: no more than 10% beyond it for the tool's body.
TEST(CellModel, WorkspaceBoundHoldsInEveryConfiguration) {
  auto cell = defaultCell();
  const ArmModel& arm = cell->arms()[0];
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> angle(-2 * M_PI, 2 * M_PI);
  std::vector<Eigen::Isometry3d> poses(arm.numLinks());
  std::map<std::string, double> farthest;
  for (int trial = 0; trial < 20000; ++trial) {
    Eigen::VectorXd q(6);
    for (int j = 0; j < 6; ++j) q[j] = angle(rng);
    arm.linkPoses(q.data(), poses.data());
    for (const auto& body : cell->bodies()) {
      if (body.arm != 0) continue;
      // The body's bounding sphere: every point of it lies within its radius of the body's centre.
      const Eigen::Vector3d centre = poses[body.link_index] * body.local.translation();
      const double far = (centre - arm.workspaceCentre()).norm() + body.shape.boundingRadius();
      EXPECT_LE(far, arm.workspaceBound(body.link_index, body.extent) + 1e-12) << body.link;
      farthest[body.link] = std::max(farthest[body.link], far);
    }
  }
  const auto& tool = *std::find_if(cell->bodies().begin(), cell->bodies().end(),
                                   [](const RobotBody& b) { return b.arm == 0 && b.link == "left_tool0"; });
  EXPECT_LE(arm.workspaceBound(tool.link_index, tool.extent), 1.1 * farthest["left_tool0"]);
  // The centre is on the first joint's axis: that joint alone moves no point's distance from it.
  EXPECT_NEAR(arm.workspaceCentre().x(), -0.25, 1e-12);
  EXPECT_NEAR(arm.workspaceCentre().y(), 0.0, 1e-12);
}

TEST(CellConfig, RejectsMalformedConfigurations) {
  EXPECT_THROW(parseCellConfig("arms: ["), std::invalid_argument);
  EXPECT_THROW(parseCellConfig("name: x"), std::invalid_argument);
  EXPECT_THROW(parseCellConfig("arms: [{name: a, prefix: a_, home: [0]}, {name: a, prefix: b_, home: [0]}]"), std::invalid_argument);
  EXPECT_THROW(parseCellConfig("arms: [{name: a, prefix: a_, home: [0]}]\nenvironment: [{name: b, type: box, size: [1, -1, 1]}]"),
               std::invalid_argument);
  EXPECT_THROW(parseCellConfig("arms: [{name: a, prefix: a_, home: [0]}]\nenvironment: [{name: b, type: cone, radius: 1}]"),
               std::invalid_argument);
  EXPECT_THROW(parseCellConfig("arms: [{name: a, prefix: a_, home: [0]}]\ncollision: {padding: -0.1}"), std::invalid_argument);
  EXPECT_THROW(parseCellConfig("arms: [{name: a, prefix: a_}]"), std::invalid_argument);  // home is required
  EXPECT_NO_THROW(parseCellConfig("arms: [{name: a, prefix: a_, home: [0]}]"));
}

TEST(CellModel, ValidatesStates) {
  auto cell = defaultCell();
  Eigen::VectorXd q = cell->home();
  EXPECT_TRUE(cell->validateState(q.data(), 12).empty());
  EXPECT_NE(cell->validateState(q.data(), 11).find("12 joint values"), std::string::npos);
  q[3] = std::nan("");
  EXPECT_NE(cell->validateState(q.data(), 12).find("left_wrist_1_joint"), std::string::npos);
  EXPECT_THROW(cell->requireArm("middle_arm"), std::invalid_argument);
}

}  // namespace
}  // namespace multi_arm_planner::core
