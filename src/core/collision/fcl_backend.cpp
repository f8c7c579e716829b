// FCL 0.7 narrow phase. FCL's transforms are Eigen isometries, so poses pass through without conversion.
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "multi_arm_planner/collision/collision_backend.h"

namespace multi_arm_planner::core {
namespace {

std::shared_ptr<fcl::CollisionGeometryd> makeGeometry(const Shape& s) {
  switch (s.type) {
    case Shape::Type::Box:
      return std::make_shared<fcl::Boxd>(s.box_size.x(), s.box_size.y(), s.box_size.z());
    case Shape::Type::Sphere:
      return std::make_shared<fcl::Sphered>(s.radius);
    case Shape::Type::Cylinder:
      return std::make_shared<fcl::Cylinderd>(s.radius, s.length);
    case Shape::Type::Capsule:
      return std::make_shared<fcl::Capsuled>(s.radius, s.length);
  }
  throw std::invalid_argument("unknown shape type");
}

class FclBackend : public CollisionBackend {
 public:
  std::string name() const override { return "fcl"; }

  std::unique_ptr<CollisionBackend> clone() const override {
    auto copy = std::make_unique<FclBackend>();
    copy->shapes_ = shapes_;
    for (std::size_t i = 0; i < shapes_.size(); ++i)
      if (geometry_[i]) copy->setShape(i, shapes_[i]);
    return copy;
  }

  void setShape(std::size_t id, const Shape& shape) override {
    if (id >= geometry_.size()) {
      geometry_.resize(id + 1);
      shapes_.resize(id + 1);
    }
    geometry_[id] = makeGeometry(shape);
    shapes_[id] = shape;
  }

  void removeShape(std::size_t id) override {
    if (id < geometry_.size()) geometry_[id].reset();
  }

  bool collide(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const override {
    fcl::CollisionResultd result;
    fcl::collide(get(a), ta, get(b), tb, boolean_request_, result);
    return result.isCollision();
  }

  PairContact contact(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b,
                      const Eigen::Isometry3d& tb) const override {
    PairContact out;
    fcl::CollisionResultd result;
    fcl::collide(get(a), ta, get(b), tb, contact_request_, result);
    if (result.isCollision() && result.numContacts() > 0) {
      const auto& c = result.getContact(0);
      out.distance = -c.penetration_depth;
      out.point = c.pos;
      return out;
    }
    fcl::DistanceResultd d;
    fcl::distance(get(a), ta, get(b), tb, nearest_request_, d);
    out.distance = std::max(0.0, d.min_distance);
    out.point = d.nearest_points[0];
    return out;
  }

  double distance(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const override {
    fcl::DistanceResultd d;
    fcl::distance(get(a), ta, get(b), tb, distance_request_, d);
    return std::max(0.0, d.min_distance);  // FCL reports -1 for overlapping shapes
  }

 private:
  const fcl::CollisionGeometryd* get(std::size_t id) const {
    if (id >= geometry_.size() || !geometry_[id]) throw std::out_of_range("fcl backend: no shape " + std::to_string(id));
    return geometry_[id].get();
  }

  std::vector<std::shared_ptr<fcl::CollisionGeometryd>> geometry_;
  std::vector<Shape> shapes_;
  fcl::CollisionRequestd boolean_request_{1, false};
  fcl::CollisionRequestd contact_request_{1, true};
  fcl::DistanceRequestd distance_request_{false};
  fcl::DistanceRequestd nearest_request_{true};
};

}  // namespace

std::unique_ptr<CollisionBackend> makeFclBackend() { return std::make_unique<FclBackend>(); }

}  // namespace multi_arm_planner::core
