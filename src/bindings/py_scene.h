#pragma once
// Shared by the binding files: the scene object the Python Cell holds, and numpy conversions.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision_scene.h"

namespace multi_arm_planner::core {

namespace py = pybind11;

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A scene plus the model it was built from; the Python Cell holds one.
class PyScene {
 public:
  PyScene(const std::string& urdf, const std::string& config_yaml, const std::string& backend, const std::string& srdf)
      : model_(CellModel::load(urdf, parseCellConfig(config_yaml), srdf)),
        base_model_(model_),
        scene_(std::make_unique<CollisionScene>(model_, makeBackend(backend))) {}

  const CellModel& model() const { return *model_; }
  CollisionScene& scene() { return *scene_; }

  // A new model with exactly these objects attached, and a scene over it with this one's environment and settings.
  void setAttached(const std::vector<AttachedObject>& attached) {
    auto model = base_model_->withAttached(attached);
    auto scene = std::make_unique<CollisionScene>(model, makeBackend(scene_->backend().name()));
    scene->setPadding(scene_->padding());
    scene->setMotionClearance(scene_->motionClearance());
    scene->setTimeMargin(scene_->timeMargin());
    scene->setObjects(scene_->objects());
    model_ = model;
    scene_ = std::move(scene);
  }

  // A full-cell state from a 1-D array, validated.
  const double* state(const Array& q) const {
    if (q.ndim() != 1) throw py::value_error("a cell state must be a 1-D array of " + std::to_string(model_->numJoints()) + " values");
    std::string err = model_->validateState(q.data(), static_cast<std::size_t>(q.shape(0)));
    if (!err.empty()) throw py::value_error(err);
    return q.data();
  }

  // One arm's joint values, validated.
  const double* armState(int arm, const Array& q) const {
    const std::size_t n = model_->arms()[arm].numJoints();
    if (q.ndim() != 1 || static_cast<std::size_t>(q.shape(0)) != n)
      throw py::value_error("arm " + model_->arms()[arm].name() + " has " + std::to_string(n) + " joints");
    for (std::size_t j = 0; j < n; ++j)
      if (!std::isfinite(q.data()[j])) throw py::value_error("joint values must be finite");
    return q.data();
  }

  Eigen::Isometry3d pose(const Array& m) const {
    if (m.ndim() != 2 || m.shape(0) != 4 || m.shape(1) != 4) throw py::value_error("a pose must be a 4x4 array");
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) t.matrix()(r, c) = m.at(r, c);
    if (!t.matrix().allFinite()) throw py::value_error("a pose must be finite");
    if (m.at(3, 0) != 0.0 || m.at(3, 1) != 0.0 || m.at(3, 2) != 0.0 || m.at(3, 3) != 1.0)
      throw py::value_error("a pose's bottom row must be (0, 0, 0, 1)");
    const Eigen::Matrix3d rot = t.linear();
    if ((rot * rot.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || rot.determinant() < 0)
      throw py::value_error("the pose's 3x3 block must be a rotation matrix");
    return t;
  }

 private:
  std::shared_ptr<const CellModel> model_;
  std::shared_ptr<const CellModel> base_model_;  // without attached objects
  std::unique_ptr<CollisionScene> scene_;
};

inline py::array_t<double> toArray(const Eigen::Isometry3d& t) {
  py::array_t<double> out({4, 4});
  auto m = out.mutable_unchecked<2>();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = t.matrix()(r, c);
  return out;
}

inline py::array_t<double> toArray(const Eigen::VectorXd& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}


}  // namespace multi_arm_planner::core
