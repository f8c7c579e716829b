#include "multi_arm_planner/ur_kinematics.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Cholesky>

namespace multi_arm_planner::core {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
// acos arguments may leave [-1, 1] by rounding; further out the pose is genuinely out of reach.
constexpr double kAcosTolerance = 1e-9;
// Below this |sin(q5)| joint 6 is parallel to joints 2-4, which can take up its rotation: q6 is free.
constexpr double kWristSingular = 1e-10;
// Position (m) and rotation (Frobenius norm of R - R_target) error a returned solution may have.
constexpr double kAcceptTolerance = 1e-9;
// Closed-form candidates typically land near 1e-15; refining below this buys nothing.
constexpr double kConverged = 1e-13;
constexpr int kMaxRefineSteps = 3;
// Candidates closer than this (rad, every joint) are the same solution: double roots at the shoulder,
// elbow and wrist singularities come out split by rounding, up to ~sqrt(machine epsilon).
constexpr double kDuplicateTolerance = 1e-6;
// Keeps the Gauss-Newton normal equations solvable at singular configurations.
constexpr double kDamping = 1e-12;

// Exact values: cos(pi / 2) evaluates to 6e-17, which would tilt every frame slightly.
constexpr double kCosAlpha[6] = {0.0, 1.0, 1.0, 0.0, 0.0, 1.0};
constexpr double kSinAlpha[6] = {1.0, 0.0, 0.0, 1.0, -1.0, 0.0};

struct Pose {
  Eigen::Matrix3d r;
  Eigen::Vector3d p;
};

// Per-joint axis and a point on it in the base frame, for the geometric Jacobian.
struct JointFrames {
  std::array<Eigen::Vector3d, 6> axis;
  std::array<Eigen::Vector3d, 6> origin;
};

// Most inputs are already in range; the branch skips the division and ceil for them.
double normalizeAngle(double x) {
  if (x > kPi || x <= -kPi) x -= kTwoPi * std::ceil((x - kPi) / kTwoPi);
  return x;
}

// Chains standard DH transforms column by column instead of multiplying 4x4 matrices.
Pose forwardChain(const UrParameters& prm, const double* q, JointFrames* frames) {
  const double a[6] = {0.0, prm.a2, prm.a3, 0.0, 0.0, 0.0};
  const double d[6] = {prm.d1, 0.0, 0.0, prm.d4, prm.d5, prm.d6};
  Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(), z = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < 6; ++i) {
    if (frames) {
      frames->axis[i] = z;
      frames->origin[i] = p;
    }
    const double c = std::cos(q[i]), s = std::sin(q[i]);
    const Eigen::Vector3d xr = c * x + s * y;
    const Eigen::Vector3d yr = c * y - s * x;
    p += a[i] * xr + d[i] * z;
    x = xr;
    y = kCosAlpha[i] * yr + kSinAlpha[i] * z;
    z = kCosAlpha[i] * z - kSinAlpha[i] * yr;
  }
  Pose out;
  out.r << x, y, z;
  out.p = p;
  return out;
}

double poseError(const Pose& f, const Pose& target) {
  return std::max((f.p - target.p).norm(), (f.r - target.r).norm());
}

// Gauss-Newton on [dp; dw]; a step is kept only if it lowers the error, so a near-singular Jacobian cannot
// push a good candidate away. Most candidates are converged already and cost one forward pass. Returns the
// final error.
double refine(const UrParameters& prm, const Pose& target, Vector6d& q) {
  Pose f = forwardChain(prm, q.data(), nullptr);
  double err = poseError(f, target);
  for (int step = 0; step < kMaxRefineSteps && err > kConverged; ++step) {
    JointFrames frames;
    forwardChain(prm, q.data(), &frames);
    Matrix6d jac;
    for (int i = 0; i < 6; ++i) {
      jac.col(i) << frames.axis[i].cross(f.p - frames.origin[i]), frames.axis[i];
    }
    Vector6d e;
    // Small-angle rotation vector w with R_target ~ (I + [w]x) R.
    e << target.p - f.p, 0.5 * (f.r.col(0).cross(target.r.col(0)) + f.r.col(1).cross(target.r.col(1)) +
                                 f.r.col(2).cross(target.r.col(2)));
    Matrix6d normal = jac.transpose() * jac;
    normal.diagonal().array() += kDamping;
    const Vector6d trial = q + normal.llt().solve(jac.transpose() * e);
    const Pose trial_f = forwardChain(prm, trial.data(), nullptr);
    const double trial_err = poseError(trial_f, target);
    if (!(trial_err < err)) break;
    q = trial;
    f = trial_f;
    err = trial_err;
  }
  return err;
}

bool sameSolution(const Vector6d& a, const Vector6d& b) {
  for (int i = 0; i < 6; ++i) {
    const double diff = std::abs(a[i] - b[i]);  // both in (-pi, pi], so diff < 2 pi
    if (std::min(diff, kTwoPi - diff) > kDuplicateTolerance) return false;
  }
  return true;
}

}  // namespace

Eigen::Isometry3d UrKinematics::forward(const double* q) const {
  const Pose f = forwardChain(p_, q, nullptr);
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = f.r;
  out.translation() = f.p;
  return out;
}

std::vector<Eigen::Matrix<double, 6, 1>> UrKinematics::inverse(const Eigen::Isometry3d& pose) const {
  const Pose target{pose.linear(), pose.translation()};
  const Eigen::Vector3d n = target.r.col(0), o = target.r.col(1), a = target.r.col(2);
  const Eigen::Vector3d p05 = target.p - p_.d6 * a;  // wrist centre, origin of frame 5

  // Frame 1's z axis (s1, -c1, 0) is parallel to joints 2-4, so the wrist centre lies d4 along it.
  const double r_xy = std::hypot(p05.x(), p05.y());
  if (!(r_xy > 0.0) || p_.d4 > r_xy * (1.0 + kAcosTolerance)) return {};
  const double psi = std::atan2(p05.y(), p05.x());
  const double phi = std::acos(std::min(p_.d4 / r_xy, 1.0));

  std::array<Vector6d, 8> candidates;
  int num_candidates = 0;
  for (const double shoulder : {1.0, -1.0}) {
    const double q1 = psi + 0.5 * kPi + shoulder * phi;
    const double c1 = std::cos(q1), s1 = std::sin(q1);
    // z1 expressed in frame 6 is (s5 c6, -s5 s6, c5): gives q5 and q6 without dividing by d6.
    const double nz = n.x() * s1 - n.y() * c1;
    const double oz = o.x() * s1 - o.y() * c1;
    const double c5 = a.x() * s1 - a.y() * c1;
    const double s5_abs = std::hypot(nz, oz);
    const bool wrist_singular = s5_abs < kWristSingular;
    for (const double wrist : {1.0, -1.0}) {
      if (wrist_singular && wrist < 0.0) break;  // both wrist branches coincide
      const double s5 = wrist * s5_abs;
      const double q5 = std::atan2(s5, c5);
      const double q6 = wrist_singular ? 0.0 : std::atan2(-wrist * oz, wrist * nz);
      const double c6 = std::cos(q6), s6 = std::sin(q6);
      // Axes x4 and z4 in the base frame, from R_46 = Rz(q5) Rx(-pi/2) Rz(q6).
      const Eigen::Vector3d x4 = c5 * (c6 * n - s6 * o) - s5 * a;
      const Eigen::Vector3d z4 = -s6 * n - c6 * o;
      const Eigen::Vector3d p04 = p05 - p_.d5 * z4;
      const double q234 = std::atan2(x4.z(), x4.x() * c1 + x4.y() * s1);
      // Planar 3R problem in frame 1's x-y plane: origin 4 = a2 (c2, s2) + a3 (c23, s23).
      const double px = p04.x() * c1 + p04.y() * s1;
      const double py = p04.z() - p_.d1;
      const double c3 = (px * px + py * py - p_.a2 * p_.a2 - p_.a3 * p_.a3) / (2.0 * p_.a2 * p_.a3);
      if (std::abs(c3) > 1.0 + kAcosTolerance) continue;
      const double c3_clamped = std::max(-1.0, std::min(c3, 1.0));
      const double q3_abs = std::acos(c3_clamped);
      const double s3_abs = std::sqrt(1.0 - c3_clamped * c3_clamped);
      for (const double elbow : {1.0, -1.0}) {
        // q2 = atan2(py, px) - atan2(k2, k1) as one atan2 of (px, py) rotated by -atan2(k2, k1).
        const double k1 = p_.a2 + p_.a3 * c3_clamped, k2 = elbow * p_.a3 * s3_abs;
        const double q2 = std::atan2(k1 * py - k2 * px, k1 * px + k2 * py);
        const double q3 = elbow * q3_abs;
        Vector6d& q = candidates[num_candidates++];
        q << q1, q2, q3, q234 - q2 - q3, q5, q6;
      }
    }
  }

  std::array<Vector6d, 8> accepted;
  int num_accepted = 0;
  for (int k = 0; k < num_candidates; ++k) {
    Vector6d& q = candidates[k];
    if (!(refine(p_, target, q) <= kAcceptTolerance)) continue;
    for (int i = 0; i < 6; ++i) q[i] = normalizeAngle(q[i]);
    bool duplicate = false;
    for (int j = 0; j < num_accepted && !duplicate; ++j) duplicate = sameSolution(q, accepted[j]);
    if (!duplicate) accepted[num_accepted++] = q;
  }
  return std::vector<Eigen::Matrix<double, 6, 1>>(accepted.begin(), accepted.begin() + num_accepted);
}

}  // namespace multi_arm_planner::core
