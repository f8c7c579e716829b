// Bindings of motion in time: the trajectory type, the time-aware StateChecker, the naive planner and Rework.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "multi_arm_planner/naive_planner.h"
#include "multi_arm_planner/rework/rework.h"
#include "multi_arm_planner/state_checker.h"
#include "py_scene.h"

namespace multi_arm_planner::core {
namespace {

py::array_t<double> rows(const Trajectory& t, const double* (Trajectory::*row)(std::size_t) const) {
  py::array_t<double> out({t.size(), t.dof()});
  for (std::size_t i = 0; i < t.size(); ++i) std::copy((t.*row)(i), (t.*row)(i) + t.dof(), out.mutable_data(i, 0));
  return out;
}

const double* optionalRow(const py::object& o, std::size_t dof, Array& keep) {
  if (o.is_none()) return nullptr;
  keep = Array::ensure(o);
  if (!keep || keep.ndim() != 1 || static_cast<std::size_t>(keep.shape(0)) != dof)
    throw py::value_error("velocities and accelerations need " + std::to_string(dof) + " values per point");
  return keep.data();
}

int armIndex(const PyScene& s, const std::string& arm) { return s.model().requireArm(arm); }

py::dict trajectoryFree(const CollisionSpan& span) {
  py::dict d;
  d["collides"] = span.collides;
  d["first_point"] = span.first_point;
  d["last_point"] = span.last_point;
  d["first_time"] = span.first_time;
  d["last_time"] = span.last_time;
  return d;
}

}  // namespace

void defineMotion(py::module_& m) {
  py::class_<Trajectory>(m, "Trajectory", "Timed joint positions/velocities/accelerations (quintic spline between points).")
      .def(py::init<std::size_t, double>(), py::arg("dof"), py::arg("start_time") = 0.0)
      .def("add_point", [](Trajectory& t, double time, const Array& q, py::object qd, py::object qdd) {
        if (q.ndim() != 1 || static_cast<std::size_t>(q.shape(0)) != t.dof())
          throw py::value_error("a point needs " + std::to_string(t.dof()) + " positions");
        Array kv, ka;
        t.addPoint(time, q.data(), optionalRow(qd, t.dof(), kv), optionalRow(qdd, t.dof(), ka));
      }, py::arg("time_from_start"), py::arg("positions"), py::arg("velocities") = py::none(),
         py::arg("accelerations") = py::none())
      .def_property_readonly("dof", &Trajectory::dof)
      .def("__len__", &Trajectory::size)
      .def_property("start_time", &Trajectory::startTime, &Trajectory::setStartTime)
      .def_property_readonly("duration", &Trajectory::duration)
      .def_property_readonly("end_time", &Trajectory::endTime)
      .def_property_readonly("times", [](const Trajectory& t) {
        py::array_t<double> out(t.size());
        for (std::size_t i = 0; i < t.size(); ++i) out.mutable_data()[i] = t.timeFromStart(i);
        return out;
      })
      .def_property_readonly("positions", [](const Trajectory& t) { return rows(t, &Trajectory::position); })
      .def_property_readonly("velocities", [](const Trajectory& t) { return rows(t, &Trajectory::velocity); })
      .def_property_readonly("accelerations", [](const Trajectory& t) { return rows(t, &Trajectory::acceleration); })
      .def("sample", [](const Trajectory& t, double time) {
        if (t.empty()) throw py::value_error("sampling an empty trajectory");
        Eigen::VectorXd q(t.dof()), qd(t.dof()), qdd(t.dof());
        t.sample(time, q.data(), qd.data(), qdd.data());
        return py::make_tuple(toArray(q), toArray(qd), toArray(qdd));
      }, py::arg("time"), "(positions, velocities, accelerations) at absolute time `time`")
      .def("sample_many", [](const Trajectory& t, const py::array_t<double, py::array::c_style | py::array::forcecast>& times) {
        if (t.empty()) throw py::value_error("sampling an empty trajectory");
        if (times.ndim() != 1) throw py::value_error("times must be a 1-D array");
        const std::size_t n = static_cast<std::size_t>(times.shape(0)), dof = t.dof();
        py::array_t<double> q({n, dof}), qd({n, dof}), qdd({n, dof});
        for (std::size_t k = 0; k < n; ++k)
          t.sample(times.data()[k], q.mutable_data() + k * dof, qd.mutable_data() + k * dof,
                   qdd.mutable_data() + k * dof);
        return py::make_tuple(q, qd, qdd);
      }, py::arg("times"), "(positions, velocities, accelerations), one row per absolute time")
      .def("rest_points", &Trajectory::restPoints)
      .def("shifted_after", &Trajectory::shiftedAfter, py::arg("index"), py::arg("delta"));

  m.def("trajectory_from_message", [](const std::vector<std::string>& names, const std::vector<double>& times,
                                      const std::vector<std::vector<double>>& positions,
                                      const std::vector<std::vector<double>>& velocities,
                                      const std::vector<std::vector<double>>& accelerations, double start_time) {
    if (positions.size() != times.size() || velocities.size() != times.size() || accelerations.size() != times.size())
      throw py::value_error("one row of positions, velocities and accelerations per time");
    std::vector<TrajectoryMsgPoint> points(times.size());
    for (std::size_t k = 0; k < times.size(); ++k) points[k] = {times[k], positions[k], velocities[k], accelerations[k]};
    return trajectoryFromMessage(names, points, start_time);
  }, py::arg("joint_names"), py::arg("times"), py::arg("positions"), py::arg("velocities"),
     py::arg("accelerations"), py::arg("start_time"),
     "core::trajectoryFromMessage: a JointTrajectory's fields, validated; ValueError saying what is wrong");

  m.def("time_parameterize", [](PyScene& s, const std::string& arm, const Array& waypoints, double start_time,
                                 bool stop_at_waypoints, bool per_joint) {
    const ArmModel& a = s.model().arms()[armIndex(s, arm)];
    if (waypoints.ndim() != 2 || static_cast<std::size_t>(waypoints.shape(1)) != a.numJoints() || waypoints.shape(0) < 1)
      throw py::value_error("waypoints must be an (N >= 1, " + std::to_string(a.numJoints()) + ") array");
    std::vector<Eigen::VectorXd> path;
    for (py::ssize_t i = 0; i < waypoints.shape(0); ++i) {
      path.emplace_back(Eigen::Map<const Eigen::VectorXd>(waypoints.data(i, 0), a.numJoints()));
      if (!path.back().allFinite()) throw py::value_error("waypoints must be finite");
    }
    return stop_at_waypoints ? timeParameterize(path, a.limits(), start_time)
                             : timeParameterizeBlended(path, a.limits(), start_time, 0.1, per_joint);
  }, py::arg("scene"), py::arg("arm"), py::arg("waypoints"), py::arg("start_time") = 0.0,
        py::arg("stop_at_waypoints") = true, py::arg("per_joint") = true);

  m.def("check_limits", [](PyScene& s, const std::string& arm, const Trajectory& t) {
    return t.checkLimits(s.model().arms()[armIndex(s, arm)].limits(), 1e-6);
  }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"), "empty when within every limit, else what is exceeded");

  m.def("splice_rework", &spliceRework, py::arg("naive"), py::arg("from_index"), py::arg("to_index"),
        py::arg("segment"));

  py::class_<StateChecker>(m, "StateChecker", "The cell in time: other arms' committed trajectories (not thread safe).")
      .def(py::init([](PyScene& s) { return std::make_unique<StateChecker>(s.scene()); }), py::arg("scene"))
      .def("set_trajectory", [](StateChecker& c, PyScene& s, const std::string& arm, const Trajectory& t) {
        c.setTrajectory(armIndex(s, arm), t);
      }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"))
      .def("set_parked", [](StateChecker& c, PyScene& s, const std::string& arm, const Array& q) {
        const int a = armIndex(s, arm);
        c.setParked(a, s.armState(a, q));
      }, py::arg("scene"), py::arg("arm"), py::arg("q"))
      .def("set_world", [](StateChecker& c, PyScene& s, const py::dict& world, const py::object& planned_arm) {
        World w;
        for (const auto& [key, motion] : world) {
          const int a = armIndex(s, key.cast<std::string>());
          if (py::isinstance<Trajectory>(motion)) {
            w.emplace(a, motion.cast<Trajectory>());
          } else {
            const Array q = Array::ensure(motion);
            if (!q) throw py::value_error("arm " + key.cast<std::string>() + ": a Trajectory or joint values");
            w.emplace(a, Eigen::Map<const Eigen::VectorXd>(s.armState(a, q), q.shape(0)));
          }
        }
        c.setWorld(w, planned_arm.is_none() ? -1 : armIndex(s, planned_arm.cast<std::string>()));
      }, py::arg("scene"), py::arg("world"), py::arg("planned_arm") = py::none(),
         "world: {arm: core Trajectory (the arm's joint order) or joint values}; arms not given stay at home")
      .def("is_valid", [](const StateChecker& c, PyScene& s, const std::string& arm, const Array& q, double t) {
        const int a = armIndex(s, arm);
        return c.isValid(a, s.armState(a, q), t);
      }, py::arg("scene"), py::arg("arm"), py::arg("q"), py::arg("time"))
      .def("is_trajectory_valid", [](const StateChecker& c, PyScene& s, const std::string& arm, const Trajectory& t) {
        py::gil_scoped_release release;
        return c.isTrajectoryValid(armIndex(s, arm), t);
      }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"))
      .def("find_collisions", [](const StateChecker& c, PyScene& s, const std::string& arm, const Trajectory& t) {
        const int a = armIndex(s, arm);
        CollisionSpan span;
        {
          py::gil_scoped_release release;
          span = c.findCollisions(a, t);
        }
        return trajectoryFree(span);
      }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"))
      .def("first_valid_point", [](const StateChecker& c, PyScene& s, const std::string& arm, const Trajectory& t,
                                   std::size_t from) {
        py::gil_scoped_release release;
        return c.firstValidPoint(armIndex(s, arm), t, from);
      }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"), py::arg("from_index"))
      .def("wait_then_go", [](const StateChecker& c, PyScene& s, const std::string& arm, const Trajectory& t,
                              double max_wait, double budget, int steps, double resolution) -> py::object {
        const int a = armIndex(s, arm);
        std::optional<Trajectory> waited;
        {
          py::gil_scoped_release release;
          waited = c.waitThenGo(a, t, max_wait, budget, steps, resolution);
        }
        return waited ? py::cast(std::move(*waited)) : py::none();
      }, py::arg("scene"), py::arg("arm"), py::arg("trajectory"), py::arg("max_wait"), py::arg("budget"),
         py::arg("steps") = 16, py::arg("resolution") = 0.05)
      .def("rework", [](const StateChecker& c, PyScene& s, const std::string& arm, const Array& from, double t_from,
                        const Array& to, const std::string& planner, const std::string& sampler, double budget,
                        double horizon, double refine) {
        ReworkRequest r;
        r.arm = armIndex(s, arm);
        r.from = Eigen::Map<const Eigen::VectorXd>(s.armState(r.arm, from), from.shape(0));
        r.to = Eigen::Map<const Eigen::VectorXd>(s.armState(r.arm, to), to.shape(0));
        r.t_from = t_from;
        r.planner = parseReworkPlanner(planner);
        r.sampler = parseReworkSampler(sampler);
        r.budget = budget;
        r.horizon = horizon;
        r.refine = refine;
        ReworkResult res;
        {
          py::gil_scoped_release release;
          res = rework(c, r);
        }
        return py::make_tuple(res.success, res.trajectory, res.planning_time, res.reason, res.attempts,
                              res.solution_time);
      }, py::arg("scene"), py::arg("arm"), py::arg("start"), py::arg("start_time"), py::arg("goal"),
         py::arg("planner") = "birrt", py::arg("sampler") = "uniform", py::arg("budget") = 1.0,
         py::arg("horizon") = 0.0, py::arg("refine") = 0.0);

  m.def("naive_plan", [](PyScene& s, const std::string& arm, const Array& start, const Array& goal, double start_time,
                         double budget) {
    NaivePlanRequest r;
    r.arm = armIndex(s, arm);
    r.start = Eigen::Map<const Eigen::VectorXd>(s.armState(r.arm, start), start.shape(0));
    if (goal.ndim() == 1)  // a goal configuration
      r.goal_joints = Eigen::Map<const Eigen::VectorXd>(s.armState(r.arm, goal), goal.shape(0));
    else
      r.goal = s.pose(goal);
    r.start_time = start_time;
    r.budget = budget;
    NaivePlanResult res;
    {
      py::gil_scoped_release release;
      res = naivePlan(s.scene(), r);
    }
    static const char* kErrors[] = {"", "unreachable", "outside_limits", "goal_in_collision", "start_invalid", "no_path"};
    py::dict d;
    d["success"] = res.success;
    d["error"] = kErrors[static_cast<int>(res.error)];
    d["reason"] = res.reason;
    d["goal"] = res.goal.size() ? py::object(toArray(res.goal)) : py::object(py::none());
    d["straight"] = res.straight;
    d["trajectory"] = res.trajectory;
    d["planning_time"] = res.planning_time;
    return d;
  }, py::arg("scene"), py::arg("arm"), py::arg("start"), py::arg("goal_pose"), py::arg("start_time") = 0.0,
     py::arg("budget") = 1.0);
}

}  // namespace multi_arm_planner::core
