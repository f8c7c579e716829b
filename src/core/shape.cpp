#include "multi_arm_planner/shape.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace multi_arm_planner::core {

Shape Shape::box(double x, double y, double z) {
  Shape s;
  s.type = Type::Box;
  s.box_size = Eigen::Vector3d(x, y, z);
  return s;
}

Shape Shape::sphere(double r) {
  Shape s;
  s.type = Type::Sphere;
  s.radius = r;
  return s;
}

Shape Shape::cylinder(double r, double l) {
  Shape s;
  s.type = Type::Cylinder;
  s.radius = r;
  s.length = l;
  return s;
}

Shape Shape::capsule(double r, double l) {
  Shape s;
  s.type = Type::Capsule;
  s.radius = r;
  s.length = l;
  return s;
}

Shape Shape::ofMesh(std::shared_ptr<const Mesh> mesh) {
  Shape s;
  s.type = Type::Mesh;
  s.mesh = std::move(mesh);
  return s;
}

bool Shape::sameGeometry(const Shape& o) const {
  if (type != o.type) return false;
  if (type != Type::Mesh) return dimensions() == o.dimensions();
  return mesh == o.mesh || (mesh->vertices == o.mesh->vertices && mesh->triangles == o.mesh->triangles);
}

double Shape::boundingRadius() const {
  switch (type) {
    case Type::Box:
      return 0.5 * box_size.norm();
    case Type::Sphere:
      return radius;
    case Type::Cylinder:
      return std::hypot(radius, 0.5 * length);
    case Type::Capsule:
      return radius + 0.5 * length;
    case Type::Mesh:
      return mesh ? mesh->bounding_radius : 0.0;
  }
  return 0.0;
}

std::string Shape::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  std::ostringstream err;
  switch (type) {
    case Type::Box:
      if (!positive(box_size.x()) || !positive(box_size.y()) || !positive(box_size.z()))
        err << "box size must be three positive finite numbers, got " << box_size.transpose();
      break;
    case Type::Sphere:
      if (!positive(radius)) err << "sphere radius must be positive and finite, got " << radius;
      break;
    case Type::Cylinder:
    case Type::Capsule:
      if (!positive(radius)) err << typeName() << " radius must be positive and finite, got " << radius;
      // A capsule of length 0 is a sphere: allowed. A cylinder needs a height.
      else if (!std::isfinite(length) || length < 0.0 || (type == Type::Cylinder && length == 0.0))
        err << typeName() << " length must be " << (type == Type::Cylinder ? "positive" : "non-negative")
            << " and finite, got " << length;
      break;
    case Type::Mesh:
      if (!mesh) err << "a mesh shape needs its triangles";
      break;
  }
  return err.str();
}

const char* Shape::typeName() const {
  switch (type) {
    case Type::Box:
      return "box";
    case Type::Sphere:
      return "sphere";
    case Type::Cylinder:
      return "cylinder";
    case Type::Capsule:
      return "capsule";
    case Type::Mesh:
      return "mesh";
  }
  return "?";
}

Shape::Type Shape::parseType(const std::string& name) {
  if (name == "box") return Type::Box;
  if (name == "sphere") return Type::Sphere;
  if (name == "cylinder") return Type::Cylinder;
  if (name == "capsule") return Type::Capsule;
  if (name == "mesh") return Type::Mesh;
  throw std::invalid_argument("unknown shape type '" + name + "' (expected box, sphere, cylinder, capsule or mesh)");
}

Shape Shape::fromDimensions(const std::string& type, const std::vector<double>& d) {
  Shape s;
  s.type = parseType(type);
  if (s.type == Type::Mesh) throw std::invalid_argument("a mesh is given by its file or its triangles, not dimensions");
  const std::size_t want = s.type == Type::Box ? 3 : s.type == Type::Sphere ? 1 : 2;
  if (d.size() != want)
    throw std::invalid_argument(std::string("a ") + s.typeName() + " takes " + std::to_string(want) +
                                " dimensions, got " + std::to_string(d.size()));
  if (s.type == Type::Box) s.box_size = Eigen::Vector3d(d[0], d[1], d[2]);
  else s.radius = d[0];
  if (want == 2) s.length = d[1];
  const std::string err = s.validate();
  if (!err.empty()) throw std::invalid_argument(err);
  return s;
}

Shape Shape::fromDescription(const std::string& type, const std::vector<double>& dimensions, const std::string& mesh,
                             const std::vector<Eigen::Vector3d>& vertices,
                             const std::vector<std::uint32_t>& triangles) {
  if (parseType(type) != Type::Mesh) {
    if (!mesh.empty() || !vertices.empty() || !triangles.empty())
      throw std::invalid_argument("a " + type + " takes no mesh, vertices or triangles");
    return fromDimensions(type, dimensions);
  }
  if (!dimensions.empty() && dimensions.size() != 3)
    throw std::invalid_argument("a mesh's dimensions are its scale [x, y, z] (or none), got " +
                                std::to_string(dimensions.size()) + " numbers");
  const Eigen::Vector3d scale = dimensions.empty() ? Eigen::Vector3d::Ones()
                                                   : Eigen::Vector3d(dimensions[0], dimensions[1], dimensions[2]);
  if (vertices.empty()) {
    if (mesh.empty()) throw std::invalid_argument("a mesh needs a file or its vertices and triangles");
    return ofMesh(loadMesh(mesh, scale));
  }
  if (!scale.allFinite() || (scale.array() <= 0.0).any())
    throw std::invalid_argument("a mesh's scale must be positive and finite");
  if (triangles.empty() || triangles.size() % 3 != 0)
    throw std::invalid_argument("a mesh needs three vertex indices per triangle, got " +
                                std::to_string(triangles.size()) + " indices");
  std::vector<Eigen::Vector3d> scaled;
  for (const auto& v : vertices) scaled.push_back(v.cwiseProduct(scale));
  std::vector<std::array<std::uint32_t, 3>> corners;
  for (std::size_t i = 0; i < triangles.size(); i += 3)
    corners.push_back({triangles[i], triangles[i + 1], triangles[i + 2]});
  return ofMesh(Mesh::make(std::move(scaled), std::move(corners), mesh));
}

std::vector<double> Shape::dimensions() const {
  if (type == Type::Mesh) return {};
  if (type == Type::Box) return {box_size.x(), box_size.y(), box_size.z()};
  if (type == Type::Sphere) return {radius};
  return {radius, length};
}

}  // namespace multi_arm_planner::core
