// rework_server: the core's space-time Rework (OMPL) behind the service `rework`. Stateless about trajectories:
// every request carries the other arms' committed trajectories (and where the idle arms are), so no caller is
// answered against a stale view of the other arms. The environment is mirrored from state_validity_server's latched
// `environment` topic; each answer says which environment version it was computed against. The callback converts
// the request, calls the core, converts the answer; a malformed request gets an `error`, never a crash.
#include <ros/ros.h>

#include <multi_arm_planner/Environment.h>
#include <multi_arm_planner/Rework.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include "conversions.h"
#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision_scene.h"
#include "multi_arm_planner/rework/rework.h"
#include "multi_arm_planner/state_checker.h"

namespace multi_arm_planner {
namespace {

constexpr double kDefaultBudget = 1.0;

Eigen::VectorXd armVector(const std::vector<double>& values, const core::ArmModel& arm, const char* what) {
  if (values.size() != arm.numJoints())
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(values.size()) + " values, arm " +
                                arm.name() + " has " + std::to_string(arm.numJoints()) + " joints");
  const auto& limits = arm.limits();
  for (std::size_t j = 0; j < values.size(); ++j) {
    if (!std::isfinite(values[j]))
      throw std::invalid_argument(std::string(what) + ": joint " + arm.jointNames()[j] + " is not finite");
    if (values[j] < limits[j].lower || values[j] > limits[j].upper)
      throw std::invalid_argument(std::string(what) + ": joint " + arm.jointNames()[j] + " = " +
                                  std::to_string(values[j]) + " is outside its limits [" +
                                  std::to_string(limits[j].lower) + ", " + std::to_string(limits[j].upper) + "]");
  }
  return Eigen::Map<const Eigen::VectorXd>(values.data(), values.size());
}

}  // namespace

class ReworkServer {
 public:
  ReworkServer(ros::NodeHandle& nh, std::shared_ptr<const core::CellModel> model, const std::string& backend,
               double time_margin)
      : model_(model),
        base_model_(model),
        backend_(backend),
        scene_(std::make_unique<core::CollisionScene>(model, core::makeBackend(backend))),
        // Until the first message arrives the scene holds the configuration's environment, which is what
        // state_validity_server starts with too (same configuration, same version).
        environment_version_(scene_->version()) {
    scene_->setTimeMargin(time_margin);
    environment_sub_ = nh.subscribe("environment", 1, &ReworkServer::onEnvironment, this);
    service_ = nh.advertiseService("rework", &ReworkServer::rework, this);
  }

 private:
  // Replaces the scene's objects with the received list (setObjects), on a copy, so a bad message leaves the
  // mirror as it was; attached objects (part of the arms) give a new model and scene.
  void onEnvironment(const Environment::ConstPtr& msg) {
    if (msg->version == environment_version_) return;
    try {
      std::vector<core::EnvironmentObject> wanted;
      for (const auto& o : msg->objects) wanted.push_back(objectFromMsg(o));
      std::vector<core::AttachedObject> attached;
      for (const auto& a : msg->attached) attached.push_back(attachedFromMsg(a));
      auto model = model_;
      std::unique_ptr<core::CollisionScene> next;
      if (attached.empty() && model_->attached().empty()) {
        next = scene_->clone();
      } else {
        model = base_model_->withAttached(attached);
        next = std::make_unique<core::CollisionScene>(model, core::makeBackend(backend_));
        next->setTimeMargin(scene_->timeMargin());
      }
      next->setObjects(wanted);
      model_ = model;
      scene_ = std::move(next);
      environment_version_ = msg->version;
      ROS_INFO_STREAM("rework_server: environment version " << environment_version_ << ", " << msg->objects.size()
                                                            << " objects");
    } catch (const std::exception& e) {
      ROS_ERROR_STREAM("rework_server: cannot mirror environment version " << msg->version << ": " << e.what());
    }
  }

  bool rework(Rework::Request& req, Rework::Response& res) {
    res.success = false;
    res.environment_version = environment_version_;
    core::ReworkRequest request;
    std::unique_ptr<core::StateChecker> checker;
    try {
      request.arm = model_->requireArm(req.arm);
      const core::ArmModel& arm = model_->arms()[request.arm];
      request.from = armVector(req.start, arm, "start");
      request.to = armVector(req.goal, arm, "goal");
      if (!std::isfinite(req.start_time) || req.start_time < 0.0 ||
          req.start_time > static_cast<double>(std::numeric_limits<std::uint32_t>::max()))
        throw std::invalid_argument("start_time must be a finite, non-negative time in seconds (a ros::Time)");
      request.t_from = req.start_time;
      request.planner = req.planner.empty() ? core::ReworkPlanner::BiRrt : core::parseReworkPlanner(req.planner);
      request.sampler = req.sampler.empty() ? core::ReworkSampler::Uniform : core::parseReworkSampler(req.sampler);
      if (!std::isfinite(req.time_margin) || req.time_margin < 0.0)
        throw std::invalid_argument("time_margin must be a finite number of seconds >= 0");
      if (!std::isfinite(req.budget) || req.budget < 0.0)
        throw std::invalid_argument("budget must be a finite number of seconds >= 0 (0 = " +
                                    std::to_string(kDefaultBudget) + " s)");
      request.budget = req.budget == 0.0 ? kDefaultBudget : req.budget;
      if (!std::isfinite(req.refine) || req.refine < 0.0)
        throw std::invalid_argument("refine must be a finite number of seconds >= 0");
      request.refine = req.refine;

      core::World world;
      for (std::size_t i = 0; i < req.others.size(); ++i) {
        const std::string where = "others[" + std::to_string(i) + "]: ";
        int other = -1;
        core::Trajectory traj;
        try {
          traj = trajectoryFromMsg(req.others[i], *model_, other);
        } catch (const std::exception& e) {
          throw std::invalid_argument(where + e.what());
        }
        if (other == request.arm)
          throw std::invalid_argument(where + "is a trajectory of " + arm.name() +
                                      ", the arm being planned (others holds the other arms only)");
        if (world.count(other))
          throw std::invalid_argument(where + "a second trajectory of " + model_->arms()[other].name());
        world.emplace(other, std::move(traj));
      }
      parkIdleArms(req.current, request.arm, world);
      checker = std::make_unique<core::StateChecker>(*scene_);
      checker->scene().setTimeMargin(std::max(req.time_margin, scene_->timeMargin()));
      checker->setWorld(world, request.arm);
    } catch (const std::exception& e) {
      res.error = e.what();
      ROS_WARN_STREAM("rework_server: rejected request: " << res.error);
      return true;
    }

    try {
      const core::ReworkResult result = core::rework(*checker, request);
      res.success = result.success;
      res.planning_time = result.planning_time;
      res.solution_time = result.solution_time;
      res.reason = result.reason;
      if (result.success) res.trajectory = trajectoryToMsg(result.trajectory, model_->arms()[request.arm]);
      ROS_INFO_STREAM("rework_server: " << req.arm << " with " << core::reworkPlannerName(request.planner) << ": "
                                        << (result.success ? "solved" : "failed") << " in " << result.planning_time
                                        << " s" << (result.success ? "" : " (" + result.reason + ")"));
    } catch (const std::exception& e) {
      res.success = false;
      res.trajectory = trajectory_msgs::JointTrajectory();
      res.error = e.what();
      ROS_WARN_STREAM("rework_server: rework failed: " << res.error);
    }
    return true;
  }

  // Arms without a trajectory in `others` stay where `current` puts them (all of an arm's joints, or none of
  // them: then it stays at home). Entries for the planned arm and for moving arms are ignored, so a whole
  // /joint_states message can be passed as it is.
  void parkIdleArms(const sensor_msgs::JointState& current, int planned, core::World& world) const {
    if (current.name.size() != current.position.size())
      throw std::invalid_argument("current has " + std::to_string(current.name.size()) + " names but " +
                                  std::to_string(current.position.size()) + " positions");
    Eigen::VectorXd q = model_->home();
    std::vector<bool> given(model_->numJoints(), false);
    for (std::size_t i = 0; i < current.name.size(); ++i) {
      const int j = model_->jointIndex(current.name[i]);
      if (j < 0) throw std::invalid_argument("current: unknown joint name '" + current.name[i] + "'");
      if (given[j]) throw std::invalid_argument("current: joint '" + current.name[i] + "' appears twice");
      if (!std::isfinite(current.position[i]))
        throw std::invalid_argument("current: joint " + current.name[i] + " is not finite");
      given[j] = true;
      q[j] = current.position[i];
    }
    for (std::size_t a = 0; a < model_->arms().size(); ++a) {
      if (static_cast<int>(a) == planned || world.count(static_cast<int>(a))) continue;
      const core::ArmModel& arm = model_->arms()[a];
      const std::size_t off = model_->jointOffset(static_cast<int>(a)), n = arm.numJoints();
      std::size_t count = 0;
      for (std::size_t j = 0; j < n; ++j) count += given[off + j] ? 1 : 0;
      if (count == 0) continue;  // stays at home (the world's default)
      if (count != n)
        throw std::invalid_argument("current gives " + std::to_string(count) + " of the " + std::to_string(n) +
                                    " joints of " + arm.name() + ": give all of them or none");
      world.emplace(static_cast<int>(a), Eigen::VectorXd(q.segment(off, n)));  // limits: checked by setWorld
    }
  }

  std::shared_ptr<const core::CellModel> model_;
  std::shared_ptr<const core::CellModel> base_model_;  // without attached objects
  std::string backend_;
  std::unique_ptr<core::CollisionScene> scene_;  // the mirrored environment; each request checks against a copy
  std::uint64_t environment_version_;
  ros::Subscriber environment_sub_;
  ros::ServiceServer service_;
};

}  // namespace multi_arm_planner

int main(int argc, char** argv) {
  ros::init(argc, argv, "rework_server");
  ros::NodeHandle nh;  // the service and the environment topic live in the node's namespace, e.g. /two_arms
  ros::NodeHandle pnh("~");
  std::string backend;
  pnh.param<std::string>("backend", backend, "fcl");
  try {
    auto model = multi_arm_planner::loadModelFromParams(nh);
    double time_margin = model->config().time_margin;  // unless the launch file sets it
    pnh.getParam("time_margin", time_margin);
    if (!std::isfinite(time_margin) || time_margin < 0.0)
      throw std::invalid_argument("~time_margin must be a finite number of seconds >= 0");
    multi_arm_planner::ReworkServer server(nh, model, backend, time_margin);
    ROS_INFO_STREAM("rework_server ready: " << model->arms().size() << " arms, backend " << backend
                                            << ", time margin " << time_margin << " s");
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL_STREAM("rework_server: " << e.what());
    return 1;
  }
  return 0;
}
