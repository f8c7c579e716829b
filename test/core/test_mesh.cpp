// Mesh collision geometry: loading STL / OBJ / DAE, resolving resources, and both backends and the scene against
// meshes whose exact shape is known (tessellated boxes), with pointBoxDistance as the independent oracle.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "multi_arm_planner/bounding_volume.h"
#include "multi_arm_planner/collision/collision_backend.h"
#include "multi_arm_planner/collision_scene.h"
#include "multi_arm_planner/mesh.h"
#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {
namespace fs = std::filesystem;

using Triangles = std::vector<std::array<std::uint32_t, 3>>;

// The 8 corners of a box centred at `centre` with half extents `half`, and its 12 outward triangles.
void boxMesh(const Eigen::Vector3d& centre, const Eigen::Vector3d& half, std::vector<Eigen::Vector3d>& v,
             Triangles& t) {
  const auto o = static_cast<std::uint32_t>(v.size());
  for (int i = 0; i < 8; ++i)
    v.push_back(centre + Eigen::Vector3d(i & 1 ? half.x() : -half.x(), i & 2 ? half.y() : -half.y(),
                                         i & 4 ? half.z() : -half.z()));
  const std::uint32_t faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                      {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& f : faces) t.push_back({o + f[0], o + f[1], o + f[2]});
}

fs::path scratch() {
  const fs::path dir = fs::temp_directory_path() / ("map_test_mesh_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

void writeStl(const fs::path& path, const std::vector<Eigen::Vector3d>& v, const Triangles& t, double unit = 1.0) {
  std::ofstream out(path);
  out.precision(17);
  out << "solid test\n";
  for (const auto& f : t) {
    out << "facet normal 0 0 0\nouter loop\n";
    for (auto i : f) out << "vertex " << v[i].x() / unit << ' ' << v[i].y() / unit << ' ' << v[i].z() / unit << '\n';
    out << "endloop\nendfacet\n";
  }
  out << "endsolid test\n";
}

void writeObj(const fs::path& path, const std::vector<Eigen::Vector3d>& v, const Triangles& t) {
  std::ofstream out(path);
  out.precision(17);
  for (const auto& p : v) out << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  for (const auto& f : t) out << "f " << f[0] + 1 << ' ' << f[1] + 1 << ' ' << f[2] + 1 << '\n';
}

// A minimal COLLADA file in millimetres: the loader must scale by <unit meter="0.001"/>, as rviz does.
void writeDaeMillimetres(const fs::path& path, const std::vector<Eigen::Vector3d>& v, const Triangles& t) {
  std::ofstream out(path);
  out.precision(17);
  out << R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="g" name="g"><mesh>
    <source id="p"><float_array id="pa" count=")" << 3 * v.size() << "\">";
  for (const auto& p : v) out << p.x() * 1000 << ' ' << p.y() * 1000 << ' ' << p.z() * 1000 << ' ';
  out << R"(</float_array>
      <technique_common><accessor source="#pa" count=")" << v.size() << R"(" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="vt"><input semantic="POSITION" source="#p"/></vertices>
    <triangles count=")" << t.size() << R"("><input semantic="VERTEX" source="#vt" offset="0"/><p>)";
  for (const auto& f : t) out << f[0] << ' ' << f[1] << ' ' << f[2] << ' ';
  out << R"(</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
)";
}

Eigen::Isometry3d randomPose(std::mt19937& rng, double spread) {
  std::uniform_real_distribution<double> u(-spread, spread);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
  t.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return t;
}

TEST(Mesh, StlObjAndDaeLoadTheSameBox) {
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  const Eigen::Vector3d centre(0.1, -0.05, 0.2), half(0.15, 0.1, 0.05);
  boxMesh(centre, half, v, t);
  const fs::path dir = scratch();
  writeStl(dir / "box.stl", v, t);
  writeObj(dir / "box.obj", v, t);
  writeDaeMillimetres(dir / "box.dae", v, t);
  for (const char* name : {"box.stl", "box.obj", "box.dae"}) {
    SCOPED_TRACE(name);
    auto mesh = loadMesh((dir / name).string(), Eigen::Vector3d(1, 1, 2));
    EXPECT_EQ(mesh->triangles.size(), 12u);
    EXPECT_TRUE(mesh->convex);
    const Eigen::Vector3d scale(1, 1, 2);
    // assimp reads single-precision floats.
    EXPECT_LT((mesh->aabb_min - (centre - half).cwiseProduct(scale)).norm(), 1e-7);
    EXPECT_LT((mesh->aabb_max - (centre + half).cwiseProduct(scale)).norm(), 1e-7);
  }
}

TEST(Mesh, ResourcesResolveByPathFileUriAndPackage) {
  const fs::path dir = scratch();
  fs::create_directories(dir / "ws" / "src" / "my_robot" / "meshes");
  std::ofstream(dir / "ws" / "src" / "my_robot" / "package.xml") << "<package/>";
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  boxMesh(Eigen::Vector3d::Zero(), Eigen::Vector3d::Constant(0.1), v, t);
  const fs::path file = dir / "ws" / "src" / "my_robot" / "meshes" / "link.stl";
  writeStl(file, v, t);
  const char* saved = std::getenv("ROS_PACKAGE_PATH");
  const std::string restore = saved ? saved : "";
  const std::string search = (dir / "nothing_here").string() + ":" + (dir / "ws" / "src").string();
  ::setenv("ROS_PACKAGE_PATH", search.c_str(), 1);
  EXPECT_EQ(resolveMeshResource("package://my_robot/meshes/link.stl"), file.string());
  ::setenv("ROS_PACKAGE_PATH", restore.c_str(), 1);
  EXPECT_EQ(resolveMeshResource("file://" + file.string()), file.string());
  EXPECT_EQ(resolveMeshResource(file.string()), file.string());
  EXPECT_THROW(resolveMeshResource("meshes/link.stl"), std::invalid_argument);
  EXPECT_THROW(resolveMeshResource("package://no_such_package/link.stl"), std::invalid_argument);
  EXPECT_THROW(resolveMeshResource((dir / "missing.stl").string()), std::invalid_argument);
  std::ofstream(dir / "broken.stl") << "solid nothing\nendsolid\n";
  EXPECT_THROW(loadMesh((dir / "broken.stl").string(), Eigen::Vector3d::Ones()), std::invalid_argument);
}

TEST(Mesh, RefusesMalformedTriangles) {
  std::vector<Eigen::Vector3d> v{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_THROW(Mesh::make(v, {}), std::invalid_argument);
  EXPECT_THROW(Mesh::make(v, {{0, 1, 4}}), std::invalid_argument);
  EXPECT_THROW(Mesh::make({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 1, 2}}), std::invalid_argument);  // a line
  v[3] = Eigen::Vector3d(0, 0, std::nan(""));
  EXPECT_THROW(Mesh::make(v, {{0, 1, 3}}), std::invalid_argument);
}

TEST(Mesh, ContainsExactlyThePointsInsideTheBox) {
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  const Eigen::Vector3d half(0.3, 0.2, 0.1);
  boxMesh(Eigen::Vector3d::Zero(), half, v, t);
  auto mesh = Mesh::make(v, t);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_EQ(mesh->contains(p), (p.cwiseAbs().array() < half.array()).all()) << p.transpose();
  }
}

// The approximation's capsule contains every point and its surface touches the outermost ones.
TEST(Mesh, BoundingCapsuleContainsThePointsAndTouchesThem) {
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d spread(0.3 * std::abs(n(rng)) + 0.01, 0.1 * std::abs(n(rng)) + 0.01, 0.05);
    const Eigen::Isometry3d placed = randomPose(rng, 0.5);
    std::vector<Eigen::Vector3d> v;
    for (int i = 0; i < 60; ++i) v.push_back(placed * Eigen::Vector3d(n(rng), n(rng), n(rng)).cwiseProduct(spread));
    const Capsule c = boundingCapsule(v);
    const Eigen::Vector3d a = c.pose * Eigen::Vector3d(0, 0, -0.5 * c.length);
    const Eigen::Vector3d b = c.pose * Eigen::Vector3d(0, 0, 0.5 * c.length);
    double outermost = 0.0;
    for (const auto& p : v) {
      const double d = segmentDistance(p, p, a, b);
      EXPECT_LE(d, c.radius) << "trial " << trial;
      outermost = std::max(outermost, d);
    }
    EXPECT_GT(outermost, c.radius - 1e-6) << "trial " << trial;
  }
}

// A T of two boxes: more than one capsule, and every point of every triangle (corners and dense samples inside it)
// lies in one of them.
TEST(Mesh, BoundingCapsulesContainEveryTriangle) {
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  boxMesh(Eigen::Vector3d(0, 0, 0.2), Eigen::Vector3d(0.03, 0.03, 0.2), v, t);  // the stem
  boxMesh(Eigen::Vector3d(0, 0, 0.0), Eigen::Vector3d(0.03, 0.1, 0.03), v, t);  // the bar across its foot
  const auto mesh = Mesh::make(v, t);
  const std::vector<Capsule> capsules = boundingCapsules(*mesh);
  EXPECT_GT(capsules.size(), 1u);
  auto inside_one = [&](const Eigen::Vector3d& p) {
    for (const auto& c : capsules) {
      const Eigen::Vector3d a = c.pose * Eigen::Vector3d(0, 0, -0.5 * c.length);
      const Eigen::Vector3d b = c.pose * Eigen::Vector3d(0, 0, 0.5 * c.length);
      if (segmentDistance(p, p, a, b) <= c.radius) return true;
    }
    return false;
  };
  for (const auto& tri : mesh->triangles)
    for (double u = 0.0; u <= 1.0; u += 0.1)
      for (double w = 0.0; u + w <= 1.0 + 1e-12; w += 0.1) {
        const Eigen::Vector3d p = mesh->vertices[tri[0]] + u * (mesh->vertices[tri[1]] - mesh->vertices[tri[0]]) +
                                  w * (mesh->vertices[tri[2]] - mesh->vertices[tri[0]]);
        EXPECT_TRUE(inside_one(p)) << p.transpose();
      }
}

// A convex mesh is the solid polytope in both backends: distances and verdicts equal the box's own.
TEST(MeshBackends, ConvexMeshMatchesTheExactBoxDistance) {
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  const Eigen::Vector3d centre(0.05, 0.0, -0.02), half(0.2, 0.1, 0.15);
  boxMesh(centre, half, v, t);
  const Shape mesh = Shape::ofMesh(Mesh::make(v, t));
  for (const char* name : {"fcl", "bullet"}) {
    SCOPED_TRACE(name);
    auto backend = makeBackend(name);
    backend->setShape(0, mesh);
    backend->setShape(1, Shape::sphere(0.05));
    std::mt19937 rng(11);
    int touching = 0;
    for (int i = 0; i < 400; ++i) {
      const Eigen::Isometry3d tm = randomPose(rng, 0.1), ts = randomPose(rng, 0.45);
      const double exact = pointBoxDistance(tm.inverse() * ts.translation() - centre, half) - 0.05;
      if (std::abs(exact) < 1e-6) continue;
      EXPECT_EQ(backend->collide(0, tm, 1, ts), exact < 0.0);
      if (exact > 0.0) EXPECT_NEAR(backend->distance(0, tm, 1, ts), exact, 1e-6);
      touching += exact < 0.0;
    }
    EXPECT_GT(touching, 20);  // both verdicts were exercised
  }
}

// A non-convex mesh (two boxes with a gap): FCL measures the triangles themselves, Bullet its convex hull, which
// contains the mesh, so Bullet's distances never exceed the true ones (conservative).
TEST(MeshBackends, NonConvexMeshExactInFclConservativeInBullet) {
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  const Eigen::Vector3d half(0.1, 0.1, 0.1), left(-0.3, 0, 0), right(0.3, 0, 0);
  boxMesh(left, half, v, t);
  boxMesh(right, half, v, t);
  const auto mesh = Mesh::make(v, t);
  EXPECT_FALSE(mesh->convex);
  auto fcl = makeBackend("fcl"), bullet = makeBackend("bullet");
  for (auto* b : {fcl.get(), bullet.get()}) {
    b->setShape(0, Shape::ofMesh(mesh));
    b->setShape(1, Shape::sphere(0.04));
  }
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  const Eigen::Isometry3d id = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 300; ++i) {
    Eigen::Isometry3d ts = Eigen::Isometry3d::Identity();
    ts.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d c = ts.translation();
    const double exact = std::min(pointBoxDistance(c - left, half), pointBoxDistance(c - right, half)) - 0.04;
    if (exact > 1e-6) {
      EXPECT_NEAR(fcl->distance(0, id, 1, ts), exact, 1e-6) << c.transpose();
      EXPECT_FALSE(fcl->collide(0, id, 1, ts));
      EXPECT_LE(bullet->distance(0, id, 1, ts), exact + 1e-6);
    } else if (exact < -1e-6) {
      EXPECT_TRUE(bullet->collide(0, id, 1, ts));
    }
  }
  Eigen::Isometry3d in_gap = Eigen::Isometry3d::Identity();  // between the boxes: free, but inside the hull
  EXPECT_NEAR(fcl->distance(0, id, 1, in_gap), 0.2 - 0.04, 1e-6);
  EXPECT_TRUE(bullet->collide(0, id, 1, in_gap));
}

// The scene with a mesh obstacle answers as with the box it tessellates: states, clearances and certified motions.
TEST(MeshScene, AMeshObstacleActsAsTheBoxItTessellates) {
  const auto cell = test::defaultCell();
  std::vector<Eigen::Vector3d> v;
  Triangles t;
  const Eigen::Vector3d half(0.08, 0.3, 0.2);
  boxMesh(Eigen::Vector3d::Zero(), half, v, t);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0.0, 0.45, 0.45);
  pose.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (const char* name : {"fcl", "bullet"}) {
    SCOPED_TRACE(name);
    CollisionScene with_box(cell, makeBackend(name)), with_mesh(cell, makeBackend(name));
    with_box.addObject({"crate", Shape::box(2 * half.x(), 2 * half.y(), 2 * half.z()), pose});
    with_mesh.addObject({"crate", Shape::ofMesh(Mesh::make(v, t)), pose});
    std::mt19937 rng(3);
    int blocked = 0;
    for (int i = 0; i < 300; ++i) {
      const Eigen::VectorXd q = test::randomState(*cell, rng);
      EXPECT_EQ(with_box.isValid(q.data()), with_mesh.isValid(q.data()));
      const double a = with_box.clearance(q.data()).arm_environment, b = with_mesh.clearance(q.data()).arm_environment;
      if (a > 1e-6) EXPECT_NEAR(a, b, 1e-6);
      const Eigen::VectorXd q2 = test::randomState(*cell, rng);
      const bool box_free = with_box.isSegmentValid(q.data(), q2.data());
      EXPECT_EQ(box_free, with_mesh.isSegmentValid(q.data(), q2.data()));
      blocked += !box_free;
    }
    EXPECT_GT(blocked, 10);
    EXPECT_EQ(with_mesh.placementError(pose.translation()), "the tool point [0.000, 0.450, 0.450] lies inside the "
                                                            "environment object 'crate'");
  }
}

}  // namespace
}  // namespace multi_arm_planner::core
