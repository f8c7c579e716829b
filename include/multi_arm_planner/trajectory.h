#pragma once
/// \file The one trajectory type and the one interpolation routine of the system. A trajectory is a list of
/// points (time_from_start, positions, velocities, accelerations) plus an absolute start time. Between points it
/// is the quintic Hermite spline through both points' positions, velocities and accelerations — the spline ROS's
/// joint_trajectory_controller uses when a trajectory carries all three — so the planner, the simulated
/// controllers and the safety monitor evaluate exactly what a real controller executes.

#include <cstddef>
#include <string>
#include <vector>

#include "multi_arm_planner/arm_model.h"

namespace multi_arm_planner::core {

/// \brief A timed joint-space motion of one arm. Points are added in strictly increasing time.
class Trajectory {
 public:
  Trajectory() = default;
  /// \brief An empty trajectory of `dof` joints starting at absolute time `start_time` (s).
  explicit Trajectory(std::size_t dof, double start_time = 0.0) : dof_(dof), start_time_(start_time) {}

  /// \brief Appends a point; velocities and accelerations default to zero. Throws std::invalid_argument when the
  /// time does not increase or a value is not finite.
  void addPoint(double time_from_start, const double* q, const double* qd = nullptr, const double* qdd = nullptr);

  std::size_t dof() const { return dof_; }
  std::size_t size() const { return times_.size(); }
  bool empty() const { return times_.empty(); }
  double startTime() const { return start_time_; }
  /// \brief Moves the whole trajectory in time (the points keep their time_from_start).
  void setStartTime(double t) { start_time_ = t; }
  double timeFromStart(std::size_t i) const { return times_[i]; }
  /// \brief Absolute time of point i.
  double time(std::size_t i) const { return start_time_ + times_[i]; }
  double duration() const { return times_.empty() ? 0.0 : times_.back(); }
  double endTime() const { return start_time_ + duration(); }
  const double* position(std::size_t i) const { return &positions_[i * dof_]; }
  const double* velocity(std::size_t i) const { return &velocities_[i * dof_]; }
  const double* acceleration(std::size_t i) const { return &accelerations_[i * dof_]; }

  /// \brief State at absolute time t: the first point before the start, the last after the end, the quintic
  /// spline in between (segment found by binary search). Outputs may be null.
  void sample(double t, double* q, double* qd = nullptr, double* qdd = nullptr) const;
  /// \brief Index i of the segment [point i, point i+1] holding absolute time t (clamped to the valid range).
  std::size_t segmentAt(double t) const;
  /// \brief Per joint, the largest |velocity| over absolute times [ta, tb] (exact: from the spline's extrema).
  void speedBound(double ta, double tb, double* out) const;
  /// \brief Empty when every point is within the position limits and the spline never exceeds the velocity,
  /// acceleration and jerk limits (checked at its extrema), else what is exceeded.
  std::string checkLimits(const std::vector<JointLimits>& limits, double tolerance = 1e-9) const;

  /// \brief Indices of the points where the arm is at rest (zero velocity and acceleration): the waypoints of the
  /// path, where a reworked stretch can start or end without a jump in velocity.
  std::vector<std::size_t> restPoints() const;
  /// \brief A copy whose points after index `from` are shifted by `delta` seconds (delta may be negative as long
  /// as times keep increasing).
  Trajectory shiftedAfter(std::size_t from, double delta) const;
  /// \brief Appends another trajectory's points (absolute times preserved); its first point may coincide with
  /// this one's last point in time and position, in which case it is merged.
  void append(const Trajectory& other);

 private:
  struct Segment {
    std::vector<double> c;      // 6 coefficients per joint, ascending powers of (t - t_i)
    std::vector<double> vmax;   // per joint max |velocity| over the segment
  };
  void buildSegment(std::size_t i);

  std::size_t dof_ = 0;
  double start_time_ = 0.0;
  std::vector<double> times_;
  std::vector<double> positions_, velocities_, accelerations_;
  std::vector<Segment> segments_;
};

/// \brief One point of a trajectory message (trajectory_msgs/JointTrajectoryPoint) as plain data.
struct TrajectoryMsgPoint {
  double time_from_start = 0.0;  ///< s
  std::vector<double> positions;
  std::vector<double> velocities;     ///< empty: zeros
  std::vector<double> accelerations;  ///< empty: zeros
};

/// \brief The one validator of trajectory messages (the ROS nodes' trajectoryFromMsg and Python's
/// Trajectory.from_msg both use it): the Trajectory of `points`, columns in the order of `joint_names`, starting
/// at absolute time `start_time`. Throws std::invalid_argument, its message starting with `what`, unless the joint
/// names are non-empty and distinct, there is at least one point, every point has one position per name and
/// velocities and accelerations each either empty (zeros) or one per name, every value and start_time is finite,
/// times are non-negative and strictly increasing, and — when `limits` is not empty (one per name, in their
/// order) — every position is within its joint's [lower, upper].
Trajectory trajectoryFromMessage(const std::vector<std::string>& joint_names,
                                 const std::vector<TrajectoryMsgPoint>& points, double start_time,
                                 const std::vector<JointLimits>& limits = {}, const std::string& what = "trajectory");

/// \brief The rest-to-rest minimum-jerk move of Rework's space-time edges: q(t) = from + s(t / T) (to - from) with
/// s(u) = 10u^3 - 15u^4 + 6u^5, at rest at both ends. Any duration from the minimum on is a valid edge (the planner
/// chooses when the arm arrives); what StateChecker::isEdgeValid certifies and what appendRestToRest writes into a
/// trajectory (and a controller executes) are this one profile. Paths are timed with SCurve instead.
class RestToRest {
 public:
  /// Peak of |ds/du| (at u = 1/2), of |d2s/du2| (at u = 1/2 -+ sqrt(3)/6) and of |d3s/du3| (at u = 0 and 1).
  static constexpr double kPeakSpeed = 1.875;
  static constexpr double kPeakAccel = 5.773502691896258;  // 10 / sqrt(3)
  static constexpr double kPeakJerk = 60.0;

  /// \brief The move of `dof` joints from `from` to `to` over `duration` s (> 0; throws std::invalid_argument).
  RestToRest(std::size_t dof, const double* from, const double* to, double duration);

  /// \brief Shortest duration of the move by dq within the limits:
  /// max over joints of max(kPeakSpeed |dq| / v, sqrt(kPeakAccel |dq| / a), cbrt(kPeakJerk |dq| / j)).
  static double minimumDuration(const double* dq, const std::vector<JointLimits>& limits);

  std::size_t dof() const { return from_.size(); }
  double duration() const { return duration_; }
  /// \brief The state `t` seconds after the move's start, t clamped to [0, duration] (exactly `to` at rest at the
  /// end). Outputs may be null.
  void state(double t, double* q, double* qd = nullptr, double* qdd = nullptr) const;
  /// \brief Per joint, the largest |velocity| of the move: kPeakSpeed |dq| / duration.
  void peakSpeed(double* out) const;

 private:
  std::vector<double> from_, to_;
  double duration_;
};

/// \brief RestToRest::minimumDuration (the rework's edges use it by this name).
inline double minimumDuration(const double* dq, const std::vector<JointLimits>& limits) {
  return RestToRest::minimumDuration(dq, limits);
}

/// \brief Appends to `traj` (which must end at `from` at rest, or be empty) the RestToRest move from `from` to
/// `to` lasting `duration` (>= minimumDuration; nothing when <= 0), as exact samples of it every `max_spacing`
/// seconds or less: the quintic Hermite spline through exact samples of a quintic is that quintic, so the
/// trajectory reproduces the move exactly.
void appendRestToRest(Trajectory& traj, const double* from, const double* to, double duration,
                      double max_spacing = 0.1);

/// \brief The time-optimal jerk-limited rest-to-rest move along the straight joint-space line from `from` to `to`:
/// q(t) = from + s(t) (to - from), the path parameter s running from 0 to 1 through the seven phases of constant
/// jerk (+J, 0, -J, 0, -J, 0, +J) with |ds/dt| <= V, |d2s/dt2| <= A, |d3s/dt3| <= J, where V = min over moving
/// joints of v_j / |dq_j| and likewise A (acceleration) and J (jerk) — so every joint keeps its own limits and the
/// joint that needs longest sets the pace (the profile Ruckig computes for a straight rest-to-rest move). Phases
/// that are not needed have zero length (no cruise when V is not reached, no constant acceleration when A is not).
/// A longer `duration` stretches the profile uniformly in time (speeds scale by 1/k, accelerations 1/k^2, jerks
/// 1/k^3: still within the limits). The limits are kept with a margin of 1e-5 of themselves, so that a trajectory
/// message's nanosecond times cannot push a cruise at the velocity limit past it.
class SCurve {
 public:
  /// \brief The move of `limits.size()` joints; `duration` <= 0 means the shortest, else it must be at least that
  /// (throws std::invalid_argument).
  SCurve(const double* from, const double* to, const std::vector<JointLimits>& limits, double duration = 0.0);

  /// \brief The shortest duration of the straight move by `dq` within the limits (0 when nothing moves).
  static double minimumDuration(const double* dq, const std::vector<JointLimits>& limits);

  std::size_t dof() const { return from_.size(); }
  double duration() const { return duration_; }
  /// \brief Joint j where the move starts.
  double state0(std::size_t j) const { return from_[j]; }
  /// \brief Joint j where the move ends.
  double target(std::size_t j) const { return to_[j]; }
  /// \brief The state `t` seconds after the start, t clamped to [0, duration] (exactly `to` at rest at the end).
  /// Outputs may be null.
  void state(double t, double* q, double* qd = nullptr, double* qdd = nullptr) const;
  /// \brief Seconds from the start at which the jerk changes, with 0 and the duration: between two of them each
  /// joint is a cubic in time, so the quintic spline through exact states there reproduces the move exactly.
  std::vector<double> breakpoints() const;

 private:
  void pathState(double t, double& s, double& sd, double& sdd) const;

  std::vector<double> from_, to_;
  double duration_ = 0.0;
  double stretch_ = 1.0;  // duration / shortest duration
  double phase_[7] = {0, 0, 0, 0, 0, 0, 0};  // durations of the unstretched profile
  double jerk_[7] = {0, 0, 0, 0, 0, 0, 0};
  double s0_[8] = {0}, v0_[8] = {0}, a0_[8] = {0};  // path state at the start of each phase (and at the end)
};

/// \brief Appends to `traj` (which must end at `from` at rest, or be empty) the SCurve from `from` to `to`
/// (`duration` <= 0: the shortest), as exact samples at its breakpoints and at most `max_spacing` s apart. Returns
/// the duration appended.
double appendSCurve(Trajectory& traj, const double* from, const double* to, const std::vector<JointLimits>& limits,
                    double duration = 0.0, double max_spacing = 0.1);

/// \brief The time parameterisation of a joint-space path: rest at every waypoint, each segment the SCurve (the
/// time-optimal jerk-limited straight move within every joint's velocity, acceleration and jerk limit).
Trajectory timeParameterize(const std::vector<Eigen::VectorXd>& waypoints, const std::vector<JointLimits>& limits,
                            double start_time, double max_spacing = 0.1);

/// \brief The path through `waypoints` without stopping at the intermediate ones: the SCurves of consecutive
/// segments overlap in time (the next one starts while the one before still brakes) and the motion is their sum,
/// q_j(t) = w0_j + sum_i (S_ij(t - tau_ij) - w_(i-1)j). It rests at both ends, passes near (not through) each
/// corner, and stays within every limit: each overlap is the largest (at most half of either segment, so no three
/// segments ever overlap) for which the two segments' sum keeps the velocity, acceleration, jerk and position
/// limits, found on a grid from the largest down (feasibility is not monotonic in the overlap) and checked on the
/// exact spline. `per_joint`: each joint by the largest overlap that keeps its own limits (tau_ij apart: a corner
/// where one joint turns back and another goes on fits no single overlap), its breakpoints kept off the other
/// joints' by at least 1 ms (a joint no overlap fits waits that much longer); else one overlap for all (tau_i: the
/// motion stays in the plane of the corner's two segments), which is also the fallback. The segments may be
/// stretched in time to leave room for larger overlaps — all by one factor up to 1.5, then the two of each corner
/// that still stops by up to 2 — whenever that arrives sooner. Like every trajectory it must be certified before
/// use: the corners are cut.
Trajectory timeParameterizeBlended(const std::vector<Eigen::VectorXd>& waypoints,
                                   const std::vector<JointLimits>& limits, double start_time,
                                   double max_spacing = 0.1, bool per_joint = true);

}  // namespace multi_arm_planner::core
