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
  /// \brief Empty when every point is within the position limits and the spline never exceeds the velocity and
  /// acceleration limits (checked at its extrema and at `samples_per_segment` points), else what is exceeded.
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

/// \brief Shortest duration of a rest-to-rest minimum-jerk (quintic) move by dq within the limits:
/// max over joints of max(1.875 |dq| / v, sqrt(5.7735 |dq| / a)).
double minimumDuration(const double* dq, const std::vector<JointLimits>& limits);

/// \brief Appends to `traj` (which must end at `from` at rest, or be empty) the rest-to-rest minimum-jerk move from
/// `from` to `to` lasting `duration` (>= minimumDuration), as one quintic with intermediate points every
/// `max_spacing` seconds (exact samples of the same quintic, so interpolation reproduces it exactly).
void appendRestToRest(Trajectory& traj, const double* from, const double* to, double duration,
                      double max_spacing = 0.1);

/// \brief The time parameterisation of a joint-space path: rest at every waypoint, each segment the fastest
/// minimum-jerk move within every joint's velocity and acceleration limit.
Trajectory timeParameterize(const std::vector<Eigen::VectorXd>& waypoints, const std::vector<JointLimits>& limits,
                            double start_time, double max_spacing = 0.1);

}  // namespace multi_arm_planner::core
