// FCL 0.7 narrow phase. FCL's transforms are Eigen isometries, so poses pass through without conversion.
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/capsule.h>
#include <fcl/geometry/shape/convex.h>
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

// A convex mesh is the solid polytope (GJK on its vertices, like Bullet's hull: a shape inside it collides); any
// other mesh is its triangle surface in a bounding-volume hierarchy, as MoveIt checks meshes.
std::shared_ptr<fcl::CollisionGeometryd> makeMesh(const Mesh& mesh) {
  if (mesh.convex) {
    auto vertices = std::make_shared<std::vector<Eigen::Vector3d>>(mesh.vertices);
    auto faces = std::make_shared<std::vector<int>>();
    for (const auto& t : mesh.triangles) faces->insert(faces->end(), {3, int(t[0]), int(t[1]), int(t[2])});
    return std::make_shared<fcl::Convexd>(vertices, static_cast<int>(mesh.triangles.size()), faces);
  }
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  std::vector<fcl::Triangle> triangles;
  for (const auto& t : mesh.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  model->beginModel();
  model->addSubModel(mesh.vertices, triangles);
  model->endModel();
  model->computeLocalAABB();
  return model;
}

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
    case Shape::Type::Mesh:
      return makeMesh(*s.mesh);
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
    fcl::distance(get(a), ta, get(b), tb, polytope(a) || polytope(b) ? polytope_request_ : distance_request_, d);
    return std::max(0.0, d.min_distance);  // FCL reports -1 for overlapping shapes
  }

 private:
  bool polytope(std::size_t id) const { return shapes_[id].type == Shape::Type::Mesh && shapes_[id].mesh->convex; }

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
  // libccd's GJK stops at a 1e-6 m step between iterates, which leaves polytope distances up to ~5e-6 m off; FCL's
  // own GJK with a finer tolerance meets the interface's 1e-6 m.
  fcl::DistanceRequestd polytope_request_{false, false, 0.0, 0.0, 1e-10, fcl::GST_INDEP};
};

}  // namespace

std::unique_ptr<CollisionBackend> makeFclBackend() { return std::make_unique<FclBackend>(); }

}  // namespace multi_arm_planner::core
