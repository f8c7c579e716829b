/// \file Bullet 3 narrow phase: Bullet's GJK for separation, its EPA for penetration, closed forms for sphere and
/// capsule pairs.

// Single-precision Bullet stops GJK at a relative accuracy of 1e-4 (measured errors up to 2e-4 m for a sphere near a
// cylinder rim), far from the 1e-6 m the interface promises.
#ifndef BT_USE_DOUBLE_PRECISION
#error "bullet_backend.cpp needs Bullet's float64 build: -DBT_USE_DOUBLE_PRECISION, pkg-config bullet-float64"
#endif

#include <algorithm>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCapsuleShape.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpa2.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpaPenetrationDepthSolver.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkPairDetector.h>
#include <BulletCollision/NarrowPhaseCollision/btPointCollector.h>
#include <BulletCollision/NarrowPhaseCollision/btVoronoiSimplexSolver.h>

#include "multi_arm_planner/bounding_volume.h"
#include "multi_arm_planner/collision/collision_backend.h"

namespace multi_arm_planner::core {
namespace {

btVector3 toBullet(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

btTransform toBullet(const Eigen::Isometry3d& t) {
  const Eigen::Matrix3d r = t.linear();
  return btTransform(btMatrix3x3(r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)),
                     toBullet(t.translation()));
}

Eigen::Vector3d toEigen(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

// Box and cylinder constructors shrink the core by a default margin (up to 0.04) that GJK adds back as rounded
// edges, so distances near edges and corners would be wrong. setMargin(0) re-adds it to the core, but only up to
// rounding, hence the exact half extents are written back.
template <class T>
std::unique_ptr<btConvexShape> withoutMargin(const btVector3& half_extents) {
  auto shape = std::make_unique<T>(half_extents);
  shape->setMargin(0);
  shape->setImplicitShapeDimensions(half_extents);
  return shape;
}

// Spheres and capsules are left alone: Bullet keeps their whole radius as the margin around a point or segment core
// (btCapsuleShape::setMargin is a no-op, btSphereShape::getMargin returns the radius), which GJK handles exactly.
std::unique_ptr<btConvexShape> makeConvex(const Shape& shape) {
  switch (shape.type) {
    case Shape::Type::Box:
      return withoutMargin<btBoxShape>(toBullet(0.5 * shape.box_size));
    case Shape::Type::Cylinder:
      return withoutMargin<btCylinderShapeZ>(btVector3(shape.radius, shape.radius, 0.5 * shape.length));
    case Shape::Type::Sphere:
      return std::make_unique<btSphereShape>(shape.radius);
    case Shape::Type::Capsule:
      return std::make_unique<btCapsuleShapeZ>(shape.radius, shape.length);
    case Shape::Type::Mesh: {
      // GJK needs a convex shape: the hull, exact for a convex mesh and enclosing (so conservative) for any other.
      auto hull = std::make_unique<btConvexHullShape>();
      for (const auto& v : shape.mesh->vertices) hull->addPoint(toBullet(v), false);
      hull->recalcLocalAabb();
      hull->setMargin(0);
      return hull;
    }
  }
  throw std::invalid_argument("BulletBackend: unknown shape type");
}

bool isRound(const Shape& shape) { return shape.type == Shape::Type::Sphere || shape.type == Shape::Type::Capsule; }

// The core segment (a point for a sphere) whose radius-neighbourhood is the shape.
void coreSegment(const Shape& shape, const Eigen::Isometry3d& pose, Eigen::Vector3d* p, Eigen::Vector3d* q) {
  const double half = shape.type == Shape::Type::Capsule ? 0.5 * shape.length : 0.0;
  const Eigen::Vector3d axis = pose.linear().col(2) * half;
  *p = pose.translation() - axis;
  *q = pose.translation() + axis;
}

// Sphere and capsule pairs in closed form: the signed distance is the core distance minus both radii, which is also
// the exact penetration depth (translating by the depth moves the cores at most that far apart).
PairContact roundContact(const Shape& a, const Eigen::Isometry3d& ta, const Shape& b, const Eigen::Isometry3d& tb) {
  Eigen::Vector3d pa, qa, pb, qb, ca, cb;
  coreSegment(a, ta, &pa, &qa);
  coreSegment(b, tb, &pb, &qb);
  segmentClosestPoints(pa, qa, pb, qb, &ca, &cb);
  const Eigen::Vector3d ba = ca - cb;
  const double core_distance = ba.norm();
  PairContact contact;
  contact.distance = core_distance - a.radius - b.radius;
  // Like Bullet's GJK, report the point on b's surface towards a.
  contact.point = core_distance > 0.0 ? Eigen::Vector3d(cb + ba * (b.radius / core_distance)) : cb;
  return contact;
}

// Pairs closer than this count as touching: GJK's distances for touching shapes scatter by about 1e-11 m.
constexpr double kTouching = 1e-9;

// A GJK result whose duality gap (core distance less the separating-plane bound) is below this is within this of
// the true distance; one with a larger gap is cross-checked.
constexpr double kDualityGap = 1e-9;

// The query behind collide(), distance() and contact() for pairs that are not both round.
struct GjkPair {
  const btConvexShape& a;
  btTransform ta;
  const btConvexShape& b;
  btTransform tb;

  GjkPair(const btConvexShape& shape_a, const Eigen::Isometry3d& pose_a, const btConvexShape& shape_b,
          const Eigen::Isometry3d& pose_b)
      : a(shape_a), ta(toBullet(pose_a)), b(shape_b), tb(toBullet(pose_b)) {}

  // Settles most separated pairs with two support calls: the plane between the origins often separates them.
  bool apartAlongOrigins() const {
    const btVector3 b_to_a = ta.getOrigin() - tb.getOrigin();
    const btScalar length = b_to_a.length();
    return length > 0 && planeBound(b_to_a / length) > margins() + kTouching;
  }

  // Signed distance and a point on b's surface. The penetration depth costs an EPA run, so without `depth` a pair
  // whose cores overlap is reported as touching.
  PairContact query(bool depth) const {
    btGjkEpaSolver2::sResults result;
    PairContact contact;
    // GJK on the cores: a sphere's centre, a capsule's segment, a whole box or cylinder.
    if (btGjkEpaSolver2::Distance(&a, ta, &b, tb, guess(), result)) {
      const btVector3 b_to_a = (result.witnesses[0] - result.witnesses[1]) / result.distance;
      // Exact also when only the margins overlap: the core distance less the radii is then the penetration depth.
      contact.distance = result.distance - margins();
      contact.point = toEigen(result.witnesses[1] + b_to_a * b.getMarginNonVirtual());
      if (result.distance - planeBound(b_to_a) > kDualityGap) crossCheck(&contact);
    } else if (result.status != btGjkEpaSolver2::sResults::Penetrating) {
      contact.distance = BT_LARGE_FLOAT;
      crossCheck(&contact);
      if (contact.distance == BT_LARGE_FLOAT) return touching();
    } else if (depth && btGjkEpaSolver2::Penetration(&a, ta, &b, tb, guess(), result)) {
      contact.distance = result.distance;
      contact.point = toEigen(result.witnesses[1]);
    } else {
      // Overlapping cores with no depth asked for, or EPA gave up (only seen on barely touching shapes).
      return touching();
    }
    return contact;
  }

 private:
  PairContact touching() const {
    PairContact contact;
    contact.point = toEigen(0.5 * (ta.getOrigin() + tb.getOrigin()));
    return contact;
  }

  // Seeds GJK, which works in a's frame, with the offset between the origins.
  btVector3 guess() const { return -ta.invXform(tb.getOrigin()); }

  // Bullet keeps the radius of spheres and capsules as the margin around their cores; boxes and cylinders have none.
  btScalar margins() const { return a.getMarginNonVirtual() + b.getMarginNonVirtual(); }

  // Lower bound on the core distance: the gap between the cores along `b_to_a`.
  btScalar planeBound(const btVector3& b_to_a) const {
    const btVector3 on_a = ta(a.localGetSupportVertexWithoutMarginNonVirtual(-b_to_a * ta.getBasis()));
    const btVector3 on_b = tb(b.localGetSupportVertexWithoutMarginNonVirtual(b_to_a * tb.getBasis()));
    return b_to_a.dot(on_a - on_b);
  }

  // btGjkEpaSolver2 sometimes stops early on box pairs (0.2% of random ones, off by up to 2 cm); btGjkPairDetector
  // does not, but stops early on curved shapes instead (off by up to 3e-6 m). Both overestimate, so keep the closer.
  void crossCheck(PairContact* contact) const {
    btVoronoiSimplexSolver simplex_solver;
    btGjkEpaPenetrationDepthSolver penetration_solver;
    btGjkPairDetector detector(&a, &b, &simplex_solver, &penetration_solver);
    btGjkPairDetector::ClosestPointInput input;
    input.m_transformA = ta;
    input.m_transformB = tb;
    // Any bound would let GJK stop at once with an empty simplex and report garbage.
    input.m_maximumDistanceSquared = BT_LARGE_FLOAT;
    btPointCollector result;
    detector.getClosestPoints(input, result, nullptr);
    if (result.m_hasResult && result.m_distance < contact->distance) {
      contact->distance = result.m_distance;
      contact->point = toEigen(result.m_pointInWorld);
    }
  }
};

// Bullet's GJK and EPA keep their state on the stack, so queries allocate nothing and share no scratch state.
class BulletBackend final : public CollisionBackend {
 public:
  std::string name() const override { return "bullet"; }

  std::unique_ptr<CollisionBackend> clone() const override {
    auto copy = std::make_unique<BulletBackend>();
    copy->entries_.resize(entries_.size());
    for (std::size_t id = 0; id < entries_.size(); ++id) {
      if (entries_[id].convex) copy->setShape(id, entries_[id].shape);
    }
    return copy;
  }

  void setShape(std::size_t id, const Shape& shape) override {
    const std::string problem = shape.validate();
    if (!problem.empty()) throw std::invalid_argument("BulletBackend: shape " + std::to_string(id) + ": " + problem);
    if (id >= entries_.size()) entries_.resize(id + 1);
    entries_[id].convex = makeConvex(shape);
    entries_[id].shape = shape;
  }

  void removeShape(std::size_t id) override {
    if (id < entries_.size()) entries_[id].convex.reset();
  }

  bool collide(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const override {
    const Entry& ea = entry(a);
    const Entry& eb = entry(b);
    if (bothRound(ea, eb)) return roundContact(ea.shape, ta, eb.shape, tb).distance <= kTouching;
    const GjkPair pair(*ea.convex, ta, *eb.convex, tb);
    return !pair.apartAlongOrigins() && pair.query(false).distance <= kTouching;
  }

  PairContact contact(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b,
                      const Eigen::Isometry3d& tb) const override {
    const Entry& ea = entry(a);
    const Entry& eb = entry(b);
    if (bothRound(ea, eb)) return roundContact(ea.shape, ta, eb.shape, tb);
    return GjkPair(*ea.convex, ta, *eb.convex, tb).query(true);
  }

  double distance(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b,
                  const Eigen::Isometry3d& tb) const override {
    const Entry& ea = entry(a);
    const Entry& eb = entry(b);
    const double separation = bothRound(ea, eb) ? roundContact(ea.shape, ta, eb.shape, tb).distance
                                                : GjkPair(*ea.convex, ta, *eb.convex, tb).query(false).distance;
    // Zero exactly when collide() is true.
    return separation <= kTouching ? 0.0 : separation;
  }

 private:
  struct Entry {
    Shape shape;
    std::unique_ptr<btConvexShape> convex;  // null while the id is free
  };

  static bool bothRound(const Entry& a, const Entry& b) { return isRound(a.shape) && isRound(b.shape); }

  const Entry& entry(std::size_t id) const {
    if (id >= entries_.size() || !entries_[id].convex) {
      throw std::out_of_range("BulletBackend: no shape under id " + std::to_string(id));
    }
    return entries_[id];
  }

  std::vector<Entry> entries_;
};

}  // namespace

std::unique_ptr<CollisionBackend> makeBulletBackend() { return std::make_unique<BulletBackend>(); }

}  // namespace multi_arm_planner::core
