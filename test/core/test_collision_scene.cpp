// The collision scene, run against every backend: hand-built cases, contacts, distances, padding, the
// environment at run time, the allowed-collision matrix, certified segments; and FCL-Bullet agreement.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <set>

#include "multi_arm_planner/collision_scene.h"
#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {

using test::defaultCell;

class SceneTest : public ::testing::TestWithParam<std::string> {
 protected:
  SceneTest() : scene(defaultCell(), makeBackend(GetParam())) {}
  // Home with arm a's six joints replaced.
  Eigen::VectorXd with(int arm, std::initializer_list<double> joints) const {
    Eigen::VectorXd q = defaultCell()->home();
    int j = 0;
    for (double v : joints) q[6 * arm + j++] = v;
    return q;
  }
  bool touches(const StateCheck& c, const std::string& a, const std::string& b) const {
    for (const auto& k : c.contacts)
      if ((k.body_a == a && k.body_b == b) || (k.body_a == b && k.body_b == a)) return true;
    return false;
  }
  CollisionScene scene;
};

TEST_P(SceneTest, HomeIsValidWithTheArmsApart) {
  const Eigen::VectorXd q = defaultCell()->home();
  EXPECT_TRUE(scene.isValid(q.data()));
  const StateCheck c = scene.check(q.data());
  EXPECT_TRUE(c.valid);
  EXPECT_TRUE(c.contacts.empty());
  const Clearance d = scene.clearance(q.data());
  EXPECT_GT(d.arm_arm, 0.2);
  EXPECT_LT(d.arm_arm, 0.5);
  EXPECT_GT(d.arm_environment, 0.0);
}

// Left arm stretched horizontally towards the right arm: its forearm runs through the right shoulder.
TEST_P(SceneTest, CrossingArmsCollide) {
  const Eigen::VectorXd q = with(0, {0, 0, 0, 0, 0, 0});
  EXPECT_FALSE(scene.isValid(q.data()));
  const StateCheck c = scene.check(q.data());
  EXPECT_FALSE(c.valid);
  EXPECT_TRUE(c.within_limits);
  ASSERT_FALSE(c.contacts.empty());
  bool arm_arm = false;
  for (const auto& k : c.contacts) {
    arm_arm |= (k.body_a.rfind("left_", 0) == 0 && k.body_b.rfind("right_", 0) == 0);
    EXPECT_GT(k.depth, 0.0);
  }
  EXPECT_TRUE(arm_arm);
  EXPECT_EQ(scene.clearance(q.data()).arm_arm, 0.0);
}

// Swing the stretched left arm (tilted up 0.2 rad, clear of the ground) from pointing away (valid) to pointing
// at the right arm (colliding) and
// bisect to the first touch: just before it the arms are apart by less than a millimetre, just after it they
// touch with a sub-millimetre depth.
TEST_P(SceneTest, TouchingArmsAreFoundAtTheBoundary) {
  double apart = M_PI / 2, hit = 0.0;
  ASSERT_TRUE(scene.isValid(with(0, {apart, -0.2, 0, 0, 0, 0}).data()));
  ASSERT_FALSE(scene.isValid(with(0, {hit, -0.2, 0, 0, 0, 0}).data()));
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (apart + hit);
    (scene.isValid(with(0, {mid, -0.2, 0, 0, 0, 0}).data()) ? apart : hit) = mid;
  }
  const Eigen::VectorXd before = with(0, {apart + 1e-5, -0.2, 0, 0, 0, 0});
  const Eigen::VectorXd after = with(0, {hit - 1e-5, -0.2, 0, 0, 0, 0});
  EXPECT_TRUE(scene.isValid(before.data()));
  EXPECT_LT(scene.clearance(before.data()).arm_arm, 1e-3);
  const StateCheck c = scene.check(after.data());
  ASSERT_FALSE(c.valid);
  ASSERT_FALSE(c.contacts.empty());
  EXPECT_LT(c.contacts.front().depth, 1e-3);
}

// Elbow bent straight down from a horizontal upper arm: the forearm and tool go through the ground.
TEST_P(SceneTest, ToolInTheGroundCollidesWithTheEnvironment) {
  const Eigen::VectorXd q = with(0, {M_PI, 0, M_PI / 2, 0, 0, 0});
  const StateCheck c = scene.check(q.data());
  EXPECT_FALSE(c.valid);
  bool ground = false;
  for (const auto& k : c.contacts) ground |= k.body_b == "ground" || k.body_a == "ground";
  EXPECT_TRUE(ground);
  EXPECT_EQ(scene.clearance(q.data()).arm_environment, 0.0);
}

// Upper arm up, elbow folded fully back: the wrist comes down onto the arm's own shoulder.
TEST_P(SceneTest, FoldedArmCollidesWithItself) {
  const Eigen::VectorXd q = with(1, {0, -M_PI / 2, M_PI, 0, 0, 0});
  const StateCheck c = scene.check(q.data());
  EXPECT_FALSE(c.valid);
  bool self = false;
  for (const auto& k : c.contacts) self |= k.body_a.rfind("right_", 0) == 0 && k.body_b.rfind("right_", 0) == 0;
  EXPECT_TRUE(self);
  EXPECT_EQ(scene.clearance(q.data()).self, 0.0);
}

TEST_P(SceneTest, OutOfLimitsIsInvalid) {
  Eigen::VectorXd q = defaultCell()->home();
  q[0] = 3.5;
  EXPECT_FALSE(scene.isValid(q.data()));
  const StateCheck c = scene.check(q.data());
  EXPECT_FALSE(c.valid);
  EXPECT_FALSE(c.within_limits);
}

TEST_P(SceneTest, PaddingKeepsAClearanceMargin) {
  const Eigen::VectorXd q = defaultCell()->home();
  const double clearance = scene.clearance(q.data()).minimum();
  scene.setPadding(clearance * 0.9);
  EXPECT_TRUE(scene.isValid(q.data()));
  scene.setPadding(clearance * 1.1);
  EXPECT_FALSE(scene.isValid(q.data()));
  EXPECT_FALSE(scene.check(q.data()).valid);
  EXPECT_THROW(scene.setPadding(-1.0), std::invalid_argument);
}

TEST_P(SceneTest, EnvironmentObjectsCanBeAddedMovedAndRemoved) {
  const Eigen::VectorXd q = defaultCell()->home();
  const auto version = scene.version();
  Eigen::Isometry3d at_tool = Eigen::Isometry3d::Identity();
  at_tool.translation() = defaultCell()->arms()[0].toolPose(q.data()).translation();
  scene.addObject({"fruit", Shape::sphere(0.04), at_tool});
  EXPECT_GT(scene.version(), version);
  EXPECT_FALSE(scene.isValid(q.data()));
  EXPECT_TRUE(touches(scene.check(q.data()), "left_tool0", "fruit"));
  Eigen::Isometry3d away = Eigen::Isometry3d::Identity();
  away.translation() = Eigen::Vector3d(0, 0.8, 0.3);
  scene.moveObject("fruit", away);
  EXPECT_TRUE(scene.isValid(q.data()));
  scene.moveObject("fruit", at_tool);
  EXPECT_FALSE(scene.isValid(q.data()));
  scene.removeObject("fruit");
  EXPECT_TRUE(scene.isValid(q.data()));
  EXPECT_EQ(scene.objects().size(), 2u);

  EXPECT_THROW(scene.addObject({"ground", Shape::sphere(0.1), away}), std::invalid_argument);
  EXPECT_THROW(scene.addObject({"bad", Shape::box(0.1, 0.0, 0.1), away}), std::invalid_argument);
  EXPECT_THROW(scene.addObject({"bad", Shape::sphere(-1), away}), std::invalid_argument);
  EXPECT_THROW(scene.addObject({"", Shape::sphere(0.1), away}), std::invalid_argument);
  EXPECT_THROW(scene.removeObject("nothing"), std::invalid_argument);
  EXPECT_THROW(scene.moveObject("nothing", away), std::invalid_argument);
  Eigen::Isometry3d nan_pose = away;
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(scene.moveObject("ground", nan_pose), std::invalid_argument);
}

// An object added at run time into an arm's base is never silently allowed: every state is invalid.
TEST_P(SceneTest, ObjectInsideABaseInvalidatesEveryState) {
  Eigen::Isometry3d at_base = Eigen::Isometry3d::Identity();
  at_base.translation() = Eigen::Vector3d(-0.25, 0, 0.05);
  scene.addObject({"intruder", Shape::sphere(0.02), at_base});
  EXPECT_FALSE(scene.isValid(defaultCell()->home().data()));
  EXPECT_TRUE(touches(scene.check(defaultCell()->home().data()), "left_base_link", "intruder"));
}

TEST_P(SceneTest, AllowedCollisionMatrixIsDerivedFromTheModel) {
  std::map<std::pair<std::string, std::string>, std::string> allowed;
  for (const auto& p : scene.allowedPairs()) {
    allowed[{p.body_a, p.body_b}] = p.reason;
    allowed[{p.body_b, p.body_a}] = p.reason;
  }
  auto reason = [&](const std::string& a, const std::string& b) { return allowed[std::make_pair(a, b)]; };
  EXPECT_EQ(reason("left_forearm_link", "left_wrist_1_link"), "adjacent");
  EXPECT_EQ(reason("left_upper_arm_link", "left_forearm_link"), "adjacent");
  EXPECT_EQ(reason("left_base_link", "base_box"), "fixed, touching");
  EXPECT_EQ(reason("left_base_link", "right_base_link"), "fixed, apart");
  EXPECT_EQ(reason("left_upper_arm_link", "left_upper_arm_link"), "same link");
  // Never checked across arms: the two fixed bases, and bodies near the bases that cannot reach each other (the
  // next test checks those); the folded-arm pairs stay checked.
  for (const auto& p : scene.allowedPairs()) {
    const bool cross = p.body_a.substr(0, 4) != p.body_b.substr(0, 4) && p.body_b.find("_link") != std::string::npos;
    if (cross && p.reason != "workspaces apart") EXPECT_EQ(p.reason, "fixed, apart") << p.body_a << " " << p.body_b;
  }
  EXPECT_EQ(reason("left_shoulder_link", "right_shoulder_link"), "workspaces apart");
  EXPECT_EQ(allowed.count(std::make_pair(std::string("left_tool0"), std::string("right_tool0"))), 0u);
  EXPECT_EQ(allowed.count(std::make_pair(std::string("right_wrist_1_link"), std::string("right_shoulder_link"))), 0u);
  EXPECT_EQ(allowed.count(std::make_pair(std::string("left_tool0"), std::string("left_upper_arm_link"))), 0u);
}

// Pairs left out as "workspaces apart" never come within the clearance: over random states of the whole cell (joints
// anywhere, limits or not), each such pair's bounding spheres stay farther apart than padding plus clearance. In the
// eight-arm row every pair of arms beyond neighbours is left out, and no pair of neighbours entirely.
TEST(SceneCulling, PairsOutOfReachNeverComeClose) {
  for (const std::string name : {"two_arms", "eight_arms"}) {
    auto cell = test::shippedCell(name);
    CollisionScene scene(cell, makeBackend("fcl"));
    const auto& bodies = cell->bodies();
    // Allowed pairs name links, and a link may have several bodies: per pair of links, how many were left out.
    using Links = std::pair<std::string, std::string>;
    auto links = [](const std::string& a, const std::string& b) { return a < b ? Links{a, b} : Links{b, a}; };
    std::map<Links, int> apart;
    for (const auto& p : scene.allowedPairs())
      if (p.reason == "workspaces apart") ++apart[links(p.body_a, p.body_b)];
    ASSERT_FALSE(apart.empty()) << name;
    // The closest each cross-arm pair of bounding spheres comes over random states of the whole cell.
    std::map<std::pair<std::size_t, std::size_t>, double> closest;
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> angle(-2 * M_PI, 2 * M_PI);
    std::vector<std::vector<Eigen::Isometry3d>> poses(cell->arms().size());
    std::vector<Eigen::Vector3d> centre(bodies.size());
    for (int trial = 0; trial < 1000; ++trial) {
      for (std::size_t a = 0; a < cell->arms().size(); ++a) {
        Eigen::VectorXd q(6);
        for (int j = 0; j < 6; ++j) q[j] = angle(rng);
        poses[a].resize(cell->arms()[a].numLinks());
        cell->arms()[a].linkPoses(q.data(), poses[a].data());
      }
      for (std::size_t i = 0; i < bodies.size(); ++i)
        centre[i] = poses[bodies[i].arm][bodies[i].link_index] * bodies[i].local.translation();
      for (std::size_t i = 0; i < bodies.size(); ++i)
        for (std::size_t k = i + 1; k < bodies.size(); ++k) {
          if (bodies[i].arm == bodies[k].arm || !apart.count(links(bodies[i].link, bodies[k].link))) continue;
          const double gap = (centre[i] - centre[k]).norm() - bodies[i].shape.boundingRadius() -
                             bodies[k].shape.boundingRadius();
          auto [it, fresh] = closest.emplace(std::make_pair(i, k), gap);
          if (!fresh) it->second = std::min(it->second, gap);
        }
    }
    // Per pair of links, the body pairs that stayed farthest apart must be as many as were left out, and each must
    // have stayed beyond the padding plus the clearance.
    for (const auto& [pair, count] : apart) {
      std::vector<double> gaps;
      for (const auto& [ik, gap] : closest)
        if (links(bodies[ik.first].link, bodies[ik.second].link) == pair) gaps.push_back(gap);
      ASSERT_GE(gaps.size(), static_cast<std::size_t>(count)) << pair.first << " " << pair.second;
      std::sort(gaps.rbegin(), gaps.rend());
      EXPECT_GT(gaps[count - 1], scene.padding() + scene.motionClearance()) << pair.first << " " << pair.second;
    }
    if (name == "eight_arms") {
      std::map<std::pair<int, int>, int> left_out;  // per pair of arms: body pairs left out (with the fixed bases)
      auto arm_of = [&](const std::string& link) {  // -1: an environment object
        auto it = std::find_if(bodies.begin(), bodies.end(), [&](const RobotBody& b) { return b.link == link; });
        return it == bodies.end() ? -1 : it->arm;
      };
      for (const auto& p : scene.allowedPairs())
        if (p.reason == "workspaces apart" || p.reason == "fixed, apart") {
          const int a = arm_of(p.body_a), b = arm_of(p.body_b);
          if (a >= 0 && b >= 0 && a != b) ++left_out[std::minmax(a, b)];
        }
      const std::size_t per_arm = bodies.size() / cell->arms().size();
      for (int a = 0; a < 8; ++a)
        for (int b = a + 1; b < 8; ++b) {
          const int out = left_out.count({a, b}) ? left_out[{a, b}] : 0;
          if (b - a > 1) {
            EXPECT_EQ(out, static_cast<int>(per_arm * per_arm)) << a << " " << b;  // beyond the neighbour: all
          } else {
            EXPECT_LT(out, static_cast<int>(per_arm * per_arm)) << a << " " << b;  // neighbours: not all
          }
        }
    }
  }
}

// With a planned arm set, a check looks at that arm's pairs only: the other arms' pairs among themselves are not its
// business. Oracle: with the others at home (free of each other), the scoped answer is the whole cell's; with two
// others overlapping, only the scope that holds one of them sees it.
TEST(SceneCulling, APlannedArmChecksItsOwnPairsOnly) {
  auto cell = test::shippedCell("four_arms");
  CollisionScene scene(cell, makeBackend("fcl"));
  const std::size_t all = scene.checkedPairs();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  int valid = 0, invalid = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Eigen::VectorXd q = cell->home();
    for (int j = 0; j < 6; ++j) q[j] = angle(rng);  // the south-west arm anywhere, the others at home
    scene.setPlannedArm(-1);
    const bool whole = scene.isValid(q.data());
    scene.setPlannedArm(0);
    EXPECT_EQ(scene.isValid(q.data()), whole);
    EXPECT_EQ(scene.check(q.data()).valid, whole);
    (whole ? valid : invalid)++;
  }
  EXPECT_GT(valid, 20);
  EXPECT_GT(invalid, 20);
  EXPECT_LT(scene.checkedPairs(), all);
  // The others anywhere, the planned arm at home: the scoped answer is "no contact of the whole cell's involves the
  // planned arm's bodies", whatever the others do among themselves, with the environment or their own links.
  int others_only = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Eigen::VectorXd q = cell->home();
    for (int j = 6; j < q.size(); ++j) q[j] = angle(rng);
    scene.setPlannedArm(-1);
    const StateCheck whole = scene.check(q.data(), 1000);
    const bool touches_planned = std::any_of(whole.contacts.begin(), whole.contacts.end(), [](const Contact& c) {
      return c.body_a.rfind("south_west_", 0) == 0 || c.body_b.rfind("south_west_", 0) == 0;
    });
    scene.setPlannedArm(0);
    EXPECT_EQ(scene.isValid(q.data()), !touches_planned);
    const std::vector<double> still(q.size(), 0.0);
    const double contact = scene.firstContact(
        [&](double, double* out) { std::copy(q.data(), q.data() + q.size(), out); }, still.data(), 0.0, 1.0);
    EXPECT_EQ(std::isnan(contact), !touches_planned);
    others_only += !whole.valid && !touches_planned;
  }
  EXPECT_GT(others_only, 50);
  scene.setPlannedArm(-1);
  EXPECT_EQ(scene.checkedPairs(), all);
}

TEST_P(SceneTest, CheckManyMatchesSingleChecks) {
  std::mt19937 rng(9);
  const std::size_t n = 500, dof = defaultCell()->numJoints();
  std::vector<double> states(n * dof);
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::VectorXd q = test::randomState(*defaultCell(), rng);
    std::copy(q.data(), q.data() + dof, states.begin() + i * dof);
  }
  std::vector<std::uint8_t> valid(n);
  scene.checkMany(states.data(), n, valid.data());
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(valid[i] != 0, scene.isValid(states.data() + i * dof));
    count += valid[i];
  }
  EXPECT_GT(count, 0u);
  EXPECT_LT(count, n);
}

// A thin obstacle the tool sweeps through between the end points: a naive check of a few samples misses it,
// the certified check does not.
TEST_P(SceneTest, CertifiedSegmentCatchesAnObstacleBetweenSamples) {
  const Eigen::VectorXd from = with(0, {M_PI / 2 + 0.8, -M_PI / 4, 0, 0, 0, 0});
  const Eigen::VectorXd to = with(0, {M_PI / 2 - 0.8, -M_PI / 4, 0, 0, 0, 0});
  const Eigen::VectorXd between = with(0, {M_PI / 2 + 0.2, -M_PI / 4, 0, 0, 0, 0});
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d tool = defaultCell()->arms()[0].toolPose(between.data());
  tip.translation() = tool * Eigen::Vector3d(0, 0, 0.13);  // in the gripper's tip
  scene.addObject({"twig", Shape::cylinder(0.004, 0.06), tip});
  ASSERT_TRUE(scene.isValid(from.data()));
  ASSERT_TRUE(scene.isValid(to.data()));
  ASSERT_FALSE(scene.isValid(between.data()));
  bool naive = true;
  for (int k = 0; k <= 4; ++k) {
    const Eigen::VectorXd q = from + (to - from) * (k / 4.0);
    naive &= scene.isValid(q.data());
  }
  EXPECT_TRUE(naive) << "the twig should lie between the naive samples";
  EXPECT_FALSE(scene.isSegmentValid(from.data(), to.data()));
  scene.removeObject("twig");
  EXPECT_TRUE(scene.isSegmentValid(from.data(), to.data()));
}

TEST_P(SceneTest, SegmentIntoAnObstacleIsInvalid) {
  const Eigen::VectorXd home = defaultCell()->home();
  EXPECT_FALSE(scene.isSegmentValid(home.data(), with(0, {0, 0, 0, 0, 0, 0}).data()));
  EXPECT_TRUE(scene.isSegmentValid(home.data(), home.data()));
}

TEST_P(SceneTest, CloneAnswersLikeTheOriginal) {
  scene.addObject({"box", Shape::box(0.1, 0.1, 0.1), Eigen::Isometry3d::Identity()});
  auto copy = scene.clone();
  std::mt19937 rng(4);
  for (int i = 0; i < 200; ++i) {
    const Eigen::VectorXd q = test::randomState(*defaultCell(), rng);
    EXPECT_EQ(copy->isValid(q.data()), scene.isValid(q.data()));
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, SceneTest, ::testing::Values("fcl", "bullet"));

// The two backends agree on 10,000 random states. A disagreement is tolerated only at a grazing contact
// (depth below 0.1 mm), where the answer depends on solver tolerances.
TEST(BackendAgreement, FclAndBulletAgreeOnRandomStates) {
  CollisionScene fcl(defaultCell(), makeFclBackend());
  CollisionScene bullet(defaultCell(), makeBulletBackend());
  std::mt19937 rng(2024);
  int disagreements = 0, grazing = 0, valid = 0;
  for (int i = 0; i < 10000; ++i) {
    const Eigen::VectorXd q = test::randomState(*defaultCell(), rng);
    const bool a = fcl.isValid(q.data()), b = bullet.isValid(q.data());
    valid += a;
    if (a == b) continue;
    double depth = 0.0;
    for (const auto& c : (a ? bullet : fcl).check(q.data()).contacts) depth = std::max(depth, c.depth);
    (depth < 1e-4 ? grazing : disagreements) += 1;
  }
  EXPECT_EQ(disagreements, 0);
  EXPECT_LE(grazing, 5);
  EXPECT_GT(valid, 500);
  EXPECT_LT(valid, 9500);
}

TEST(BackendAgreement, DistancesAgree) {
  CollisionScene fcl(defaultCell(), makeFclBackend());
  CollisionScene bullet(defaultCell(), makeBulletBackend());
  std::mt19937 rng(77);
  for (int i = 0; i < 300; ++i) {
    const Eigen::VectorXd q = test::randomState(*defaultCell(), rng);
    const Clearance a = fcl.clearance(q.data()), b = bullet.clearance(q.data());
    EXPECT_NEAR(a.arm_arm, b.arm_arm, 1e-4);
    EXPECT_NEAR(a.arm_environment, b.arm_environment, 1e-4);
  }
}

// Goal intake's question: is a tool point inside an environment object or below the ground? Shapes of known
// geometry, turned so local and world axes differ.
TEST(Placement, InsideExactShapesAndBelowTheTopOfTheGround) {
  CollisionScene scene(defaultCell(), makeFclBackend());
  // The default cell: base_box 0.70 x 0.25 x 0.025 on z = 0..0.025; ground 2 x 2 x 0.02 centred at z = -0.025.
  EXPECT_NE(scene.placementError({0.3, -0.1, 0.02}).find("inside the environment object 'base_box'"), std::string::npos);
  EXPECT_EQ(scene.placementError({0.36, 0.0, 0.01}), "");
  EXPECT_NE(scene.placementError({0.0, 0.6, -0.02}).find("inside the environment object 'ground'"), std::string::npos);
  EXPECT_EQ(scene.placementError({5.0, 0.0, -0.014}), "");
  EXPECT_EQ(scene.placementError({5.0, 0.0, -0.016}),
            "the tool point [5.000, 0.000, -0.016] is below the ground (z < -0.015)");
  Eigen::Isometry3d turned = Eigen::Isometry3d::Identity();
  turned.linear() << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // local y along world z, local z along world -y
  turned.translation() << 1, 1, 1;
  struct Case {
    Shape shape;
    std::vector<Eigen::Vector3d> inside, outside;
  };
  const std::vector<Case> cases = {
      {Shape::box(0.2, 0.4, 0.6), {{1.09, 1.29, 1.19}}, {{1.11, 1.0, 1.0}, {1.0, 1.31, 1.0}, {1.0, 1.0, 1.21}}},
      {Shape::sphere(0.1), {{1.0, 1.0, 1.09}}, {{1.08, 1.0, 1.08}}},
      {Shape::cylinder(0.1, 0.6), {{1.0, 1.29, 1.09}}, {{1.0, 1.31, 1.0}, {1.08, 1.0, 1.08}}},
      {Shape::capsule(0.1, 0.4), {{1.0, 1.29, 1.0}, {1.05, 1.25, 1.05}}, {{1.0, 1.31, 1.0}, {1.08, 1.25, 1.08}}},
  };
  for (const Case& c : cases) {
    scene.addObject({"thing", c.shape, turned});
    for (const auto& p : c.inside)
      EXPECT_NE(scene.placementError(p).find("'thing'"), std::string::npos) << c.shape.typeName() << p.transpose();
    for (const auto& p : c.outside) EXPECT_EQ(scene.placementError(p), "") << c.shape.typeName() << p.transpose();
    scene.removeObject("thing");
  }
  // The ground is the top of the object named ground, however it is turned; without one there is none.
  scene.removeObject("ground");
  EXPECT_EQ(scene.placementError({5.0, 5.0, -100.0}), "");
  Eigen::Isometry3d tilted = Eigen::Isometry3d::Identity();
  tilted.linear() = Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitX()).toRotationMatrix();
  scene.addObject({"ground", Shape::box(2.0, 1.0, 0.5), tilted});
  const double top = (0.5 + 0.25) / std::sqrt(2.0);
  EXPECT_EQ(scene.placementError({5.0, 5.0, top + 1e-9}), "");
  EXPECT_NE(scene.placementError({5.0, 5.0, top - 1e-9}).find("below the ground"), std::string::npos);
}

}  // namespace
}  // namespace multi_arm_planner::core
