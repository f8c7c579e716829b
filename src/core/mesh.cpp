#include "multi_arm_planner/mesh.h"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace fs = std::filesystem;

namespace {

// Convexity is decided by comparing every vertex with every triangle's plane; beyond this many comparisons a mesh
// is taken as non-convex (still exact in FCL, its hull in Bullet) rather than spend seconds at load.
constexpr double kMaxConvexityChecks = 5e7;

bool isConvex(const Mesh& m) {
  if (static_cast<double>(m.vertices.size()) * m.triangles.size() > kMaxConvexityChecks) return false;
  const double tolerance = 1e-9 * std::max(1.0, (m.aabb_max - m.aabb_min).norm());
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d& a = m.vertices[t[0]];
    const Eigen::Vector3d n = (m.vertices[t[1]] - a).cross(m.vertices[t[2]] - a);
    const double area2 = n.norm();
    if (area2 < 1e-15) continue;  // a degenerate triangle spans no plane
    const Eigen::Vector3d unit = n / area2;
    bool above = false, below = false;
    for (const auto& v : m.vertices) {
      const double d = unit.dot(v - a);
      above |= d > tolerance;
      below |= d < -tolerance;
      if (above && below) return false;
    }
  }
  return true;
}

// Möller–Trumbore: does the ray from p along dir cross the triangle (a, b, c) at a positive distance?
bool rayCrosses(const Eigen::Vector3d& p, const Eigen::Vector3d& dir, const Eigen::Vector3d& a,
                const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  const Eigen::Vector3d h = dir.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-15) return false;
  const Eigen::Vector3d s = p - a;
  const double u = s.dot(h) / det;
  if (u < 0.0 || u > 1.0) return false;
  const Eigen::Vector3d q = s.cross(e1);
  const double v = dir.dot(q) / det;
  if (v < 0.0 || u + v > 1.0) return false;
  return e2.dot(q) / det > 0.0;
}

void collectTriangles(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, const Eigen::Vector3d& scale,
                      std::vector<Eigen::Vector3d>& vertices, std::vector<std::array<std::uint32_t, 3>>& triangles) {
  // The root's transform carries the file's up-axis conversion, which ROS tools (rviz, MoveIt) do not apply.
  const aiMatrix4x4 transform = node == scene->mRootNode ? parent : parent * node->mTransformation;
  for (unsigned m = 0; m < node->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[node->mMeshes[m]];
    const auto offset = static_cast<std::uint32_t>(vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D p = transform * mesh->mVertices[v];
      vertices.emplace_back(Eigen::Vector3d(p.x, p.y, p.z).cwiseProduct(scale));
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices == 3)  // points and lines (left by triangulation) have no surface
        triangles.push_back({offset + face.mIndices[0], offset + face.mIndices[1], offset + face.mIndices[2]});
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c)
    collectTriangles(scene, node->mChildren[c], transform, scale, vertices, triangles);
}

// COLLADA states its unit in metres (<unit meter="0.001"/>); rviz and MoveIt scale by it, so we do too.
double colladaUnit(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  std::smatch match;
  const std::string s = text.str();
  static const std::regex unit(R"re(<unit[^>]*meter\s*=\s*"([0-9.eE+-]+)")re");
  if (std::regex_search(s, match, unit)) {
    const double metres = std::strtod(match[1].str().c_str(), nullptr);
    if (std::isfinite(metres) && metres > 0.0) return metres;
  }
  return 1.0;
}

}  // namespace

std::shared_ptr<const Mesh> Mesh::make(std::vector<Eigen::Vector3d> vertices,
                                       std::vector<std::array<std::uint32_t, 3>> triangles, std::string resource) {
  const std::string where = resource.empty() ? "mesh" : "mesh " + resource;
  if (triangles.empty()) throw std::invalid_argument(where + ": has no triangles");
  for (const auto& v : vertices)
    if (!v.allFinite()) throw std::invalid_argument(where + ": vertices must be finite");
  for (const auto& t : triangles)
    for (auto i : t)
      if (i >= vertices.size())
        throw std::invalid_argument(where + ": triangle index " + std::to_string(i) + " is out of range (" +
                                    std::to_string(vertices.size()) + " vertices)");
  auto mesh = std::make_shared<Mesh>();
  mesh->vertices = std::move(vertices);
  mesh->triangles = std::move(triangles);
  mesh->resource = std::move(resource);
  mesh->aabb_min = mesh->aabb_max = mesh->vertices[mesh->triangles[0][0]];
  for (const auto& v : mesh->vertices) {
    mesh->aabb_min = mesh->aabb_min.cwiseMin(v);
    mesh->aabb_max = mesh->aabb_max.cwiseMax(v);
    mesh->bounding_radius = std::max(mesh->bounding_radius, v.norm());
  }
  const Eigen::Vector3d extent = mesh->aabb_max - mesh->aabb_min;
  if ((extent.array() <= 0.0).count() > 1)
    throw std::invalid_argument(where + ": is flat in more than one direction (a line or a point)");
  mesh->convex = isConvex(*mesh);
  mesh->bounding_capsule = boundingCapsule(mesh->vertices);
  return mesh;
}

bool Mesh::contains(const Eigen::Vector3d& p) const {
  if ((p.array() <= aabb_min.array()).any() || (p.array() >= aabb_max.array()).any()) return false;
  // A ray through an edge or a vertex counts a crossing twice or not at all: three rays in skew directions vote.
  static const Eigen::Vector3d directions[3] = {Eigen::Vector3d(1.0, 0.0123, 0.0311).normalized(),
                                                Eigen::Vector3d(-0.0217, 1.0, 0.0157).normalized(),
                                                Eigen::Vector3d(0.0271, -0.0143, 1.0).normalized()};
  int inside_votes = 0;
  for (const auto& dir : directions) {
    int crossings = 0;
    for (const auto& t : triangles) crossings += rayCrosses(p, dir, vertices[t[0]], vertices[t[1]], vertices[t[2]]);
    inside_votes += crossings % 2;
  }
  return inside_votes >= 2;
}

Capsule boundingCapsule(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& v : points) centroid += v;
  centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& v : points) covariance += (v - centroid) * (v - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  const Eigen::Vector3d axis = eigen.eigenvectors().col(2).normalized();  // the largest spread
  double radius = 0.0;
  for (const auto& v : points) radius = std::max(radius, (v - centroid - axis * axis.dot(v - centroid)).norm());
  // The segment [lo, hi] on the axis: a point at axial t and distance d from the axis lies within the radius of the
  // segment when the segment reaches t -+ sqrt(r^2 - d^2).
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& v : points) {
    const double t = axis.dot(v - centroid), d = (v - centroid - axis * t).norm();
    const double reach = std::sqrt(std::max(0.0, radius * radius - d * d));
    lo = std::min(lo, t + reach);
    hi = std::max(hi, t - reach);
  }
  if (lo > hi) {  // short: a sphere about the middle of the two, grown to reach every point
    lo = hi = 0.5 * (lo + hi);
    radius = 0.0;
    for (const auto& v : points) radius = std::max(radius, (v - centroid - axis * lo).norm());
  }
  Capsule c;
  c.radius = radius * (1.0 + 1e-9) + 1e-12;  // rounding must not leave a point a hair outside
  c.length = hi - lo;
  c.pose.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
  c.pose.translation() = centroid + axis * (0.5 * (lo + hi));
  return c;
}

std::vector<Capsule> boundingCapsules(const Mesh& mesh) {
  constexpr int kMostSlabs = 6;
  auto volume = [](const Capsule& c) { return M_PI * c.radius * c.radius * (c.length + 4.0 / 3.0 * c.radius); };
  const Capsule whole = boundingCapsule(mesh.vertices);
  const Eigen::Vector3d axis = whole.pose.linear().col(2), centre = whole.pose.translation();
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& v : mesh.vertices) lo = std::min(lo, axis.dot(v - centre)), hi = std::max(hi, axis.dot(v - centre));
  std::vector<Capsule> best{whole};
  double best_volume = volume(whole);
  for (int slabs = 2; slabs <= kMostSlabs; ++slabs) {
    // Each triangle goes to the slab of its centroid, and that slab's capsule takes all three of its corners.
    std::vector<std::vector<Eigen::Vector3d>> points(slabs);
    for (const auto& t : mesh.triangles) {
      const Eigen::Vector3d centroid = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.0;
      const int slab = std::clamp(static_cast<int>((axis.dot(centroid - centre) - lo) / (hi - lo) * slabs), 0,
                                  slabs - 1);
      for (auto i : t) points[slab].push_back(mesh.vertices[i]);
    }
    std::vector<Capsule> capsules;
    double total = 0.0;
    for (const auto& p : points) {
      if (p.empty()) continue;
      capsules.push_back(boundingCapsule(p));
      total += volume(capsules.back());
    }
    if (total * (1.0 + 0.1 * (slabs - 1)) < best_volume) {  // each capsule more costs a pair check
      best = capsules;
      best_volume = total * (1.0 + 0.1 * (slabs - 1));
    }
  }
  return best;
}

std::string resolveMeshResource(const std::string& resource) {
  const std::string file = "file://", package = "package://";
  std::string path;
  if (resource.rfind(file, 0) == 0) {
    path = resource.substr(file.size());
  } else if (resource.rfind(package, 0) == 0) {
    const std::string rest = resource.substr(package.size());
    const auto slash = rest.find('/');
    if (slash == std::string::npos) throw std::invalid_argument("mesh " + resource + ": package:// needs a path");
    const std::string name = rest.substr(0, slash), inside = rest.substr(slash + 1);
    const char* env = std::getenv("ROS_PACKAGE_PATH");
    std::stringstream dirs(env ? env : "");
    for (std::string dir; std::getline(dirs, dir, ':');) {
      if (dir.empty() || !fs::is_directory(dir)) continue;
      // As rospack: a directory named after the package, holding package.xml, at most a few levels down.
      if (fs::path(dir).filename() == name && fs::exists(fs::path(dir) / "package.xml")) {
        path = (fs::path(dir) / inside).string();
        break;
      }
      for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied);
           it != fs::recursive_directory_iterator(); ++it) {
        if (!it->is_directory()) continue;
        if (it->path().filename() == name && fs::exists(it->path() / "package.xml")) {
          path = (it->path() / inside).string();
          break;
        }
        if (it.depth() >= 3) it.disable_recursion_pending();
      }
      if (!path.empty()) break;
    }
    if (path.empty())
      throw std::invalid_argument("mesh " + resource + ": no package '" + name + "' on ROS_PACKAGE_PATH");
  } else if (fs::path(resource).is_absolute()) {
    path = resource;
  } else {
    throw std::invalid_argument("mesh " + resource +
                                ": a relative path has no base; use an absolute path, file:// or package://");
  }
  if (!fs::is_regular_file(path)) throw std::invalid_argument("mesh " + resource + ": no file " + path);
  return path;
}

std::shared_ptr<const Mesh> loadMesh(const std::string& resource, const Eigen::Vector3d& scale) {
  if (!scale.allFinite() || (scale.array() <= 0.0).any())
    throw std::invalid_argument("mesh " + resource + ": scale must be positive and finite");
  const std::string path = resolveMeshResource(resource);
  std::ostringstream key;
  key.precision(17);
  key << path << '|' << scale.transpose();
  static std::mutex cache_mutex;
  static std::map<std::string, std::shared_ptr<const Mesh>> cache;
  {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = cache.find(key.str());
    if (it != cache.end()) return it->second;
  }
  Assimp::Importer importer;
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                                     aiProcess_SortByPType);
  if (!scene || !scene->mRootNode)
    throw std::invalid_argument("mesh " + resource + ": cannot read " + path + " (" + importer.GetErrorString() + ")");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  const double unit = ext == ".dae" ? colladaUnit(path) : 1.0;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  collectTriangles(scene, scene->mRootNode, aiMatrix4x4(), scale * unit, vertices, triangles);
  auto mesh = Mesh::make(std::move(vertices), std::move(triangles), resource);
  std::lock_guard<std::mutex> lock(cache_mutex);
  cache[key.str()] = mesh;
  return mesh;
}

}  // namespace multi_arm_planner::core
