// state_validity_server: the cell's one collision scene behind ROS services. Each callback converts the request,
// calls the core, converts the answer. Callbacks run one at a time (single-threaded spinner), so every caller
// sees the same world, including environment edits. ~contacts (visualization_msgs/MarkerArray, latched, cell frame)
// shows the contact points of the latest check_state_validity that found contacts, for rviz.
#include <ros/ros.h>
#include <visualization_msgs/MarkerArray.h>

#include <multi_arm_planner/ApplyEnvironment.h>
#include <multi_arm_planner/AttachObject.h>
#include <multi_arm_planner/CheckStateValidity.h>
#include <multi_arm_planner/CheckStates.h>
#include <multi_arm_planner/ComputeFK.h>
#include <multi_arm_planner/ComputeIK.h>
#include <multi_arm_planner/EditEnvironment.h>
#include <multi_arm_planner/Environment.h>
#include <xmlrpcpp/XmlRpcException.h>

#include <memory>

#include "conversions.h"
#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision_scene.h"

namespace multi_arm_planner {

class StateValidityServer {
 public:
  StateValidityServer(ros::NodeHandle& nh, ros::NodeHandle& pnh, std::shared_ptr<const core::CellModel> model,
                      const std::string& backend)
      : model_(model),
        base_model_(model),
        backend_(backend),
        scene_(std::make_unique<core::CollisionScene>(model, core::makeBackend(backend))),
        order_(*model),
        pnh_(pnh) {
    restoreEnvironment();
    services_.push_back(nh.advertiseService("check_state_validity", &StateValidityServer::checkState, this));
    services_.push_back(nh.advertiseService("check_states", &StateValidityServer::checkStates, this));
    services_.push_back(nh.advertiseService("compute_fk", &StateValidityServer::computeFk, this));
    services_.push_back(nh.advertiseService("compute_ik", &StateValidityServer::computeIk, this));
    services_.push_back(nh.advertiseService("edit_environment", &StateValidityServer::editEnvironment, this));
    services_.push_back(nh.advertiseService("apply_environment", &StateValidityServer::applyObjects, this));
    services_.push_back(nh.advertiseService("attach_object", &StateValidityServer::attachObject, this));
    // Latched: a node that starts later (e.g. rework_server) gets the current environment at once.
    environment_pub_ = nh.advertise<Environment>("environment", 1, true);
    contacts_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("contacts", 1, true);
    publishEnvironment();
  }

 private:
  bool checkState(CheckStateValidity::Request& req, CheckStateValidity::Response& res) {
    try {
      order_.toCellOrder(req.joint_names, req.positions, state_);
      if (state_.size() != model_->numJoints()) throw std::invalid_argument("expected exactly one state");
      const core::StateCheck check = scene_->check(state_.data());
      const core::Clearance clear = scene_->clearance(state_.data());
      res.valid = check.valid;
      res.within_limits = check.within_limits;
      for (const auto& c : check.contacts) res.contacts.push_back(contactToMsg(c));
      res.min_distance = clear.minimum();
      res.min_arm_arm_distance = clear.arm_arm;
      res.min_arm_environment_distance = clear.arm_environment;
      publishContacts(res.contacts);
    } catch (const std::exception& e) {
      res.valid = false;
      res.error = e.what();
    }
    return true;
  }

  // A sphere per contact point after a DELETEALL (so a shorter list leaves no stale spheres); a check without
  // contacts clears the display once.
  void publishContacts(const std::vector<Contact>& contacts) {
    if (contacts.empty() && !contacts_shown_) return;
    visualization_msgs::Marker clear;
    clear.header.frame_id = model_->config().frame;
    clear.header.stamp = ros::Time::now();
    clear.ns = "contacts";
    clear.action = visualization_msgs::Marker::DELETEALL;
    visualization_msgs::MarkerArray msg;
    msg.markers.push_back(clear);
    for (std::size_t i = 0; i < contacts.size(); ++i) {
      visualization_msgs::Marker m;
      m.header = clear.header;
      m.ns = clear.ns;
      m.id = static_cast<int>(i);
      m.type = visualization_msgs::Marker::SPHERE;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.position = contacts[i].position;
      m.pose.orientation.w = 1.0;
      m.scale.x = m.scale.y = m.scale.z = 0.03;
      m.color.r = 1.0;
      m.color.a = 0.9;
      msg.markers.push_back(m);
    }
    contacts_pub_.publish(msg);
    contacts_shown_ = !contacts.empty();
  }

  bool checkStates(CheckStates::Request& req, CheckStates::Response& res) {
    try {
      order_.toCellOrder(req.joint_names, req.positions, state_);
      const std::size_t count = state_.size() / model_->numJoints();
      std::vector<std::uint8_t> valid(count);
      scene_->checkMany(state_.data(), count, valid.data());
      res.valid.assign(valid.begin(), valid.end());
    } catch (const std::exception& e) {
      res.error = e.what();
    }
    return true;
  }

  bool computeFk(ComputeFK::Request& req, ComputeFK::Response& res) {
    try {
      const core::ArmModel& arm = model_->arms()[model_->requireArm(req.arm)];
      if (req.positions.size() != arm.numJoints())
        throw std::invalid_argument("arm " + arm.name() + " has " + std::to_string(arm.numJoints()) + " joints, got " +
                                    std::to_string(req.positions.size()) + " positions");
      for (double v : req.positions)
        if (!std::isfinite(v)) throw std::invalid_argument("joint positions must be finite");
      res.pose.header.frame_id = model_->config().frame;
      res.pose.header.stamp = ros::Time::now();
      res.pose.pose = poseToMsg(arm.toolPose(req.positions.data()));
    } catch (const std::exception& e) {
      res.error = e.what();
    }
    return true;
  }

  bool computeIk(ComputeIK::Request& req, ComputeIK::Response& res) {
    try {
      const core::ArmModel& arm = model_->arms()[model_->requireArm(req.arm)];
      const Eigen::Isometry3d target = poseFromMsg(req.pose, model_->config().frame);
      const double* seed = nullptr;
      if (!req.seed.empty()) {
        if (req.seed.size() != arm.numJoints() || !arm.withinLimits(req.seed.data()))
          throw std::invalid_argument("seed must hold " + std::to_string(arm.numJoints()) + " finite values within limits");
        seed = req.seed.data();
      }
      const auto solutions = arm.inverseKinematics(target, seed);
      res.joint_names = arm.jointNames();
      res.num_solutions = solutions.size();
      for (const auto& q : solutions) res.solutions.insert(res.solutions.end(), q.data(), q.data() + q.size());
      if (solutions.empty()) res.error = "pose is out of reach of " + arm.name();
    } catch (const std::exception& e) {
      res.error = e.what();
    }
    return true;
  }

  // An environment edit (it returns what it did, or throws): saved and published when it succeeds; the answer says
  // how it went and holds the whole environment.
  template <class Response, class Edit>
  bool editAndAnswer(Response& res, const Edit& edit) {
    try {
      const std::string done = edit();
      res.success = true;
      ROS_INFO_STREAM("environment: " << done);
      saveEnvironment();
      publishEnvironment();
    } catch (const std::exception& e) {
      res.success = false;
      res.error = e.what();
    }
    for (const auto& o : scene_->objects()) res.objects.push_back(objectToMsg(o));
    return true;
  }

  bool editEnvironment(EditEnvironment::Request& req, EditEnvironment::Response& res) {
    return editAndAnswer(res, [&] {
      if (req.operation == EditEnvironment::Request::ADD) {
        scene_->addObject(objectFromMsg(req.object));
      } else if (req.operation == EditEnvironment::Request::MOVE) {
        scene_->moveObject(req.object.name, poseFromMsg(req.object.pose));
      } else if (req.operation == EditEnvironment::Request::REMOVE) {
        scene_->removeObject(req.object.name);
      } else {
        throw std::invalid_argument("operation must be add, move or remove, got '" + req.operation + "'");
      }
      return req.operation + " " + req.object.name;
    });
  }

  // All or nothing: the edits are tried on a copy of the scene first, so a bad object leaves the world untouched.
  bool applyObjects(ApplyEnvironment::Request& req, ApplyEnvironment::Response& res) {
    // The objects kept, then the new ones; setObjects only moves an object whose shape is unchanged, so a
    // configured object sent again keeps its standing (a base mounted on it stays exempt).
    auto apply = [&](core::CollisionScene& scene) {
      std::vector<core::EnvironmentObject> wanted;
      for (const auto& have : scene.objects()) {
        bool from_config = false;
        for (const auto& c : model_->config().environment) from_config = from_config || c.name == have.name;
        bool replaced = false;
        for (const auto& o : req.objects) replaced = replaced || o.name == have.name;
        if (!replaced && !(req.replace && !from_config)) wanted.push_back(have);
      }
      for (const auto& o : req.objects) wanted.push_back(objectFromMsg(o));
      scene.setObjects(wanted);
    };
    return editAndAnswer(res, [&] {
      core::CollisionScene trial(*scene_);
      apply(trial);
      apply(*scene_);
      return "applied " + std::to_string(req.objects.size()) + " objects" + (req.replace ? ", replacing" : "");
    });
  }

  bool attachObject(AttachObject::Request& req, AttachObject::Response& res) {
    try {
      std::vector<core::AttachedObject> attached = model_->attached();
      const std::string& name = req.object.object.name;
      auto same = [&](const core::AttachedObject& a) { return a.name == name; };
      const bool known = std::any_of(attached.begin(), attached.end(), same);
      if (req.operation == AttachObject::Request::ATTACH) {
        for (const auto& o : scene_->objects())
          if (o.name == name)
            throw std::invalid_argument("'" + name + "' names an environment object; remove it first");
        attached.erase(std::remove_if(attached.begin(), attached.end(), same), attached.end());
        attached.push_back(attachedFromMsg(req.object));
      } else if (req.operation == AttachObject::Request::DETACH) {
        if (!known) throw std::invalid_argument("no attached object named '" + name + "'");
        attached.erase(std::remove_if(attached.begin(), attached.end(), same), attached.end());
      } else {
        throw std::invalid_argument("operation must be attach or detach, got '" + req.operation + "'");
      }
      setAttached(attached);
      res.success = true;
      ROS_INFO_STREAM("attached objects: " << req.operation << " " << name);
      saveEnvironment();
      publishEnvironment();
    } catch (const std::exception& e) {
      res.success = false;
      res.error = e.what();
    }
    for (const auto& a : model_->attached()) res.attached.push_back(attachedToMsg(a));
    return true;
  }

  // A new model with exactly these objects attached, and a scene over it holding the same environment.
  void setAttached(const std::vector<core::AttachedObject>& attached) {
    auto model = base_model_->withAttached(attached);
    auto scene = std::make_unique<core::CollisionScene>(model, core::makeBackend(backend_));
    scene->setObjects(scene_->objects());
    version_base_ += scene_->version() + 1;
    model_ = model;
    scene_ = std::move(scene);
  }

  // One object as a parameter entry {name, type, dimensions, pose: [x, y, z, qx, qy, qz, qw], and for a mesh
  // mesh, vertices (flat), triangles}, and back.
  static XmlRpc::XmlRpcValue objectParam(const EnvironmentObject& m) {
    XmlRpc::XmlRpcValue entry, dims, pose;
    entry["name"] = m.name;
    entry["type"] = m.type;
    dims.setSize(static_cast<int>(m.dimensions.size()));
    for (std::size_t k = 0; k < m.dimensions.size(); ++k) dims[static_cast<int>(k)] = m.dimensions[k];
    entry["dimensions"] = dims;
    const double p[7] = {m.pose.position.x,    m.pose.position.y,    m.pose.position.z,   m.pose.orientation.x,
                         m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w};
    pose.setSize(7);
    for (int k = 0; k < 7; ++k) pose[k] = p[k];
    entry["pose"] = pose;
    if (!m.vertices.empty()) {
      XmlRpc::XmlRpcValue vertices, triangles;
      vertices.setSize(static_cast<int>(3 * m.vertices.size()));
      for (std::size_t k = 0; k < m.vertices.size(); ++k) {
        vertices[static_cast<int>(3 * k)] = m.vertices[k].x;
        vertices[static_cast<int>(3 * k + 1)] = m.vertices[k].y;
        vertices[static_cast<int>(3 * k + 2)] = m.vertices[k].z;
      }
      triangles.setSize(static_cast<int>(m.triangles.size()));
      for (std::size_t k = 0; k < m.triangles.size(); ++k) triangles[static_cast<int>(k)] = int(m.triangles[k]);
      entry["mesh"] = m.mesh;
      entry["vertices"] = vertices;
      entry["triangles"] = triangles;
    }
    return entry;
  }

  static EnvironmentObject objectFromParam(XmlRpc::XmlRpcValue& entry) {
    EnvironmentObject m;
    m.name = static_cast<std::string>(entry["name"]);
    m.type = static_cast<std::string>(entry["type"]);
    for (int k = 0; k < entry["dimensions"].size(); ++k) m.dimensions.push_back(number(entry["dimensions"][k]));
    XmlRpc::XmlRpcValue& p = entry["pose"];
    if (p.size() != 7) throw std::invalid_argument("pose must be [x, y, z, qx, qy, qz, qw]");
    m.pose.position.x = number(p[0]), m.pose.position.y = number(p[1]), m.pose.position.z = number(p[2]);
    m.pose.orientation.x = number(p[3]), m.pose.orientation.y = number(p[4]);
    m.pose.orientation.z = number(p[5]), m.pose.orientation.w = number(p[6]);
    if (entry.hasMember("vertices")) {
      m.mesh = static_cast<std::string>(entry["mesh"]);
      XmlRpc::XmlRpcValue& v = entry["vertices"];
      for (int k = 0; k + 2 < v.size(); k += 3) {
        geometry_msgs::Point corner;
        corner.x = number(v[k]), corner.y = number(v[k + 1]), corner.z = number(v[k + 2]);
        m.vertices.push_back(corner);
      }
      for (int k = 0; k < entry["triangles"].size(); ++k)
        m.triangles.push_back(static_cast<std::uint32_t>(static_cast<int>(entry["triangles"][k])));
    }
    return m;
  }

  // The environment and the attached objects outlive a restart of this node: every edit is kept on the parameter
  // server (~environment: a list of objectParam entries; ~attached: {link, touch_links, object}), and a restarted
  // node takes them up again. state_validity.launch sets both to "" so that launching the cell starts from the
  // configuration.
  void saveEnvironment() {
    XmlRpc::XmlRpcValue objects, attached;
    objects.setSize(0);
    attached.setSize(0);
    int i = 0;
    for (const auto& o : scene_->objects()) objects[i++] = objectParam(objectToMsg(o));
    i = 0;
    for (const auto& a : model_->attached()) {
      const AttachedObject m = attachedToMsg(a);
      XmlRpc::XmlRpcValue entry, touch;
      entry["link"] = m.link;
      touch.setSize(static_cast<int>(m.touch_links.size()));
      for (std::size_t k = 0; k < m.touch_links.size(); ++k) touch[static_cast<int>(k)] = m.touch_links[k];
      entry["touch_links"] = touch;
      entry["object"] = objectParam(m.object);
      attached[i++] = entry;
    }
    pnh_.setParam("environment", objects);
    pnh_.setParam("attached", attached);
  }

  static double number(XmlRpc::XmlRpcValue& v) {
    if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) return static_cast<double>(v);
    if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) return static_cast<int>(v);
    throw std::invalid_argument("a number was expected");
  }

  void restoreEnvironment() {
    XmlRpc::XmlRpcValue list, attached;
    try {
      if (pnh_.getParam("attached", attached) && attached.getType() == XmlRpc::XmlRpcValue::TypeArray) {
        std::vector<core::AttachedObject> objects;
        for (int i = 0; i < attached.size(); ++i) {
          AttachedObject m;
          m.link = static_cast<std::string>(attached[i]["link"]);
          for (int k = 0; k < attached[i]["touch_links"].size(); ++k)
            m.touch_links.push_back(static_cast<std::string>(attached[i]["touch_links"][k]));
          m.object = objectFromParam(attached[i]["object"]);
          objects.push_back(attachedFromMsg(m));
        }
        setAttached(objects);
        ROS_INFO_STREAM("state_validity_server: " << objects.size() << " attached objects taken up from ~attached");
      }
      if (!pnh_.getParam("environment", list) || list.getType() != XmlRpc::XmlRpcValue::TypeArray) return;
      std::vector<core::EnvironmentObject> objects;
      for (int i = 0; i < list.size(); ++i) objects.push_back(objectFromMsg(objectFromParam(list[i])));
      scene_->setObjects(objects);
      ROS_INFO_STREAM("state_validity_server: environment of " << objects.size()
                                                               << " objects taken up from ~environment");
    } catch (const XmlRpc::XmlRpcException& e) {  // a wrong type somewhere in the list (not a std::exception)
      throw std::runtime_error("~environment or ~attached is malformed: " + e.getMessage());
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("~environment or ~attached is malformed: ") + e.what());
    }
  }

  void publishEnvironment() {
    Environment msg;
    msg.header.stamp = ros::Time::now();
    msg.header.frame_id = model_->config().frame;
    msg.version = version_base_ + scene_->version();
    for (const auto& o : scene_->objects()) msg.objects.push_back(objectToMsg(o));
    for (const auto& a : model_->attached()) msg.attached.push_back(attachedToMsg(a));
    environment_pub_.publish(msg);
  }

  std::shared_ptr<const core::CellModel> model_;
  std::shared_ptr<const core::CellModel> base_model_;  // the robot without attached objects
  std::string backend_;
  std::unique_ptr<core::CollisionScene> scene_;
  std::uint64_t version_base_ = 0;  // versions of the scenes replaced by attachments: published versions only grow
  JointOrder order_;
  std::vector<double> state_;
  std::vector<ros::ServiceServer> services_;
  ros::Publisher environment_pub_;
  ros::Publisher contacts_pub_;
  ros::NodeHandle pnh_;
  bool contacts_shown_ = false;  // the last published contact markers were not a DELETEALL alone
};

}  // namespace multi_arm_planner

int main(int argc, char** argv) {
  ros::init(argc, argv, "state_validity_server");
  ros::NodeHandle nh;  // services live in the node's namespace, e.g. /two_arms
  ros::NodeHandle pnh("~");
  std::string backend;
  pnh.param<std::string>("backend", backend, "fcl");
  try {
    auto model = multi_arm_planner::loadModelFromParams(nh);
    multi_arm_planner::StateValidityServer server(nh, pnh, model, backend);
    ROS_INFO_STREAM("state_validity_server ready: " << model->arms().size() << " arms, " << model->numJoints()
                                                    << " joints, backend " << backend);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL_STREAM("state_validity_server: " << e.what());
    return 1;
  }
  return 0;
}
