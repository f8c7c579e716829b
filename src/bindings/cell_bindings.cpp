// Bindings of the cell model and its collision scene. numpy in, numpy out; shapes checked with ValueError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>

#include "py_scene.h"

namespace py = pybind11;

namespace multi_arm_planner::core {
namespace {

py::dict contactDict(const Contact& c) {
  py::dict d;
  d["body_a"] = c.body_a;
  d["body_b"] = c.body_b;
  d["depth"] = c.depth;
  d["point"] = toArray(Eigen::VectorXd(c.point));
  return d;
}

}  // namespace

namespace {

Shape shapeOf(const std::string& type, const std::vector<double>& dims, const std::string& mesh, const Array& vertices,
              const std::vector<std::uint32_t>& triangles) {
  if (vertices.size() % 3 != 0) throw std::invalid_argument("mesh vertices must be N x 3");
  std::vector<Eigen::Vector3d> corners;
  for (py::ssize_t i = 0; i + 2 < vertices.size(); i += 3)
    corners.emplace_back(vertices.data()[i], vertices.data()[i + 1], vertices.data()[i + 2]);
  return Shape::fromDescription(type, dims, mesh, corners, triangles);
}

py::dict objectDict(const EnvironmentObject& o) {
  py::dict d;
  d["name"] = o.name;
  d["type"] = o.shape.typeName();
  d["dimensions"] = o.shape.dimensions();
  d["pose"] = toArray(o.pose);
  if (o.shape.type == Shape::Type::Mesh) {
    const Mesh& m = *o.shape.mesh;
    Array vertices({static_cast<py::ssize_t>(m.vertices.size()), py::ssize_t(3)});
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) vertices.mutable_at(i, k) = m.vertices[i][k];
    py::array_t<std::uint32_t> triangles({static_cast<py::ssize_t>(m.triangles.size()), py::ssize_t(3)});
    for (std::size_t i = 0; i < m.triangles.size(); ++i)
      for (int k = 0; k < 3; ++k) triangles.mutable_at(i, k) = m.triangles[i][k];
    d["mesh"] = m.resource;
    d["vertices"] = vertices;
    d["triangles"] = triangles;
  }
  return d;
}

}  // namespace

void defineCell(py::module_& m) {
  py::class_<PyScene>(m, "Scene", "A cell model and its collision scene (not thread safe).")
      .def(py::init<const std::string&, const std::string&, const std::string&, const std::string&>(),
           py::arg("urdf"), py::arg("config_yaml"), py::arg("backend") = "fcl", py::arg("srdf") = "")
      .def_property_readonly("arms", [](const PyScene& s) {
        std::vector<std::string> names;
        for (const auto& a : s.model().arms()) names.push_back(a.name());
        return names;
      })
      .def_property_readonly("joint_names", [](const PyScene& s) { return s.model().jointNames(); })
      .def_property_readonly("home", [](const PyScene& s) { return toArray(s.model().home()); })
      .def_property_readonly("backend", [](PyScene& s) { return s.scene().backend().name(); })
      .def("arm_joint_names", [](const PyScene& s, const std::string& arm) {
        return s.model().arms()[s.model().requireArm(arm)].jointNames();
      }, py::arg("arm"))
      .def("joint_offset", [](const PyScene& s, const std::string& arm) {
        return s.model().jointOffset(s.model().requireArm(arm));
      }, py::arg("arm"))
      .def("joint_limits", [](const PyScene& s, const std::string& arm) {
        py::list out;
        for (const auto& l : s.model().arms()[s.model().requireArm(arm)].limits())
          out.append(py::make_tuple(l.lower, l.upper, l.velocity, l.acceleration, l.jerk));
        return out;
      }, py::arg("arm"), "(lower, upper, velocity, acceleration, jerk) per joint")
      .def("check", [](PyScene& s, const Array& q) { return s.scene().isValid(s.state(q)); }, py::arg("q"))
      .def("check_many", [](PyScene& s, const Array& states) {
        const std::size_t n = s.model().numJoints();
        if (states.ndim() != 2 || static_cast<std::size_t>(states.shape(1)) != n)
          throw py::value_error("states must be an (N, " + std::to_string(n) + ") array");
        const std::size_t count = states.shape(0);
        for (std::size_t i = 0; i < count * n; ++i)
          if (!std::isfinite(states.data()[i]))
            throw py::value_error("state " + std::to_string(i / n) + " has a non-finite joint value");
        py::array_t<bool> out(count);
        {
          py::gil_scoped_release release;
          static_assert(sizeof(bool) == sizeof(std::uint8_t), "bool must be one byte");
          s.scene().checkMany(states.data(), count, reinterpret_cast<std::uint8_t*>(out.mutable_data()));
        }
        return out;
      }, py::arg("states"))
      .def("check_contacts", [](PyScene& s, const Array& q, std::size_t max_contacts) {
        StateCheck r = s.scene().check(s.state(q), max_contacts);
        py::dict d;
        d["valid"] = r.valid;
        d["within_limits"] = r.within_limits;
        py::list contacts;
        for (const auto& c : r.contacts) contacts.append(contactDict(c));
        d["contacts"] = contacts;
        return d;
      }, py::arg("q"), py::arg("max_contacts") = 32)
      .def("clearance", [](PyScene& s, const Array& q) {
        Clearance c = s.scene().clearance(s.state(q));
        py::dict d;
        d["arm_arm"] = c.arm_arm;
        d["arm_environment"] = c.arm_environment;
        d["self"] = c.self;
        return d;
      }, py::arg("q"))
      .def("check_segment", [](PyScene& s, const Array& q1, const Array& q2) {
        return s.scene().isSegmentValid(s.state(q1), s.state(q2));
      }, py::arg("q1"), py::arg("q2"))
      .def("fk", [](const PyScene& s, const std::string& arm, const Array& q) {
        const int a = s.model().requireArm(arm);
        return toArray(s.model().arms()[a].toolPose(s.armState(a, q)));
      }, py::arg("arm"), py::arg("q"))
      .def("link_poses", [](const PyScene& s, const std::string& arm, const Array& q) {
        const int a = s.model().requireArm(arm);
        const ArmModel& am = s.model().arms()[a];
        std::vector<Eigen::Isometry3d> poses(am.numLinks());
        am.linkPoses(s.armState(a, q), poses.data());
        py::dict d;
        for (std::size_t l = 0; l < poses.size(); ++l) d[py::str(am.linkNames()[l])] = toArray(poses[l]);
        return d;
      }, py::arg("arm"), py::arg("q"))
      .def("body_arms", [](PyScene& s) {
        py::dict d;
        for (const auto& body : s.model().bodies()) d[py::str(body.link)] = s.model().arms()[body.arm].name();
        return d;
      }, "{robot body (link or attached object) name: its arm's name}")
      .def("attached_poses", [](PyScene& s, const Array& q) {
        const double* state = s.state(q);
        py::dict d;
        for (const auto& body : s.model().bodies()) {
          if (!body.attached) continue;
          const ArmModel& arm = s.model().arms()[body.arm];
          std::vector<Eigen::Isometry3d> poses(arm.numLinks());
          arm.linkPoses(state + s.model().jointOffset(body.arm), poses.data());
          d[py::str(body.link)] = toArray(Eigen::Isometry3d(poses[body.link_index] * body.local));
        }
        return d;
      }, py::arg("q"), "{attached object: its 4x4 world pose} at a full-cell state.")
      .def("ik", [](const PyScene& s, const std::string& arm, const Array& pose, py::object seed) {
        const int a = s.model().requireArm(arm);
        Array seed_array;
        const double* seed_ptr = nullptr;
        if (!seed.is_none()) {
          seed_array = Array::ensure(seed);
          seed_ptr = s.armState(a, seed_array);
        }
        py::list out;
        for (const auto& q : s.model().arms()[a].inverseKinematics(s.pose(pose), seed_ptr)) out.append(toArray(q));
        return out;
      }, py::arg("arm"), py::arg("pose"), py::arg("seed") = py::none())
      .def("has_analytic_ik", [](const PyScene& s, const std::string& arm) {
        return s.model().arms()[s.model().requireArm(arm)].hasAnalyticIk();
      }, py::arg("arm"))
      .def("add_object", [](PyScene& s, const std::string& name, const std::string& type,
                            const std::vector<double>& dims, const Array& pose, const std::string& mesh,
                            const Array& vertices, const std::vector<std::uint32_t>& triangles) {
        s.scene().addObject({name, shapeOf(type, dims, mesh, vertices, triangles), s.pose(pose)});
      }, py::arg("name"), py::arg("type"), py::arg("dimensions"), py::arg("pose"), py::arg("mesh") = "",
         py::arg("vertices") = Array(), py::arg("triangles") = std::vector<std::uint32_t>())
      .def("set_attached", [](PyScene& s, const py::list& objects) {
        std::vector<AttachedObject> attached;
        for (const auto& item : objects) {
          const py::dict d = item.cast<py::dict>();
          attached.push_back({d["name"].cast<std::string>(), d["link"].cast<std::string>(),
                              shapeOf(d["type"].cast<std::string>(), d["dimensions"].cast<std::vector<double>>(),
                                      d["mesh"].cast<std::string>(), d["vertices"].cast<Array>(),
                                      d["triangles"].cast<std::vector<std::uint32_t>>()),
                              s.pose(d["pose"].cast<Array>()), d["touch_links"].cast<std::vector<std::string>>()});
        }
        s.setAttached(attached);
      }, py::arg("objects"), "Exactly these objects attached ({name, link, type, dimensions, pose (in the link's "
         "frame), mesh, vertices, triangles, touch_links}); the environment and settings carry over.")
      .def("attached", [](PyScene& s) {
        py::list out;
        for (const auto& a : s.model().attached()) {
          py::dict d = objectDict({a.name, a.shape, a.pose});
          d["link"] = a.link;
          d["touch_links"] = a.touch_links;
          out.append(d);
        }
        return out;
      })
      .def("move_object", [](PyScene& s, const std::string& name, const Array& pose) {
        s.scene().moveObject(name, s.pose(pose));
      }, py::arg("name"), py::arg("pose"))
      .def("remove_object", [](PyScene& s, const std::string& name) { s.scene().removeObject(name); }, py::arg("name"))
      .def("placement_error", [](PyScene& s, double x, double y, double z) {
        return s.scene().placementError(Eigen::Vector3d(x, y, z));
      }, py::arg("x"), py::arg("y"), py::arg("z"))
      .def("objects", [](PyScene& s) {
        py::list out;
        for (const auto& o : s.scene().objects()) out.append(objectDict(o));
        return out;
      })
      .def_property_readonly("configured_objects", [](PyScene& s) {
        std::vector<std::string> names;
        for (const auto& o : s.model().config().environment) names.push_back(o.name);
        return names;
      })
      .def("allowed_pairs", [](PyScene& s) {
        py::list out;
        for (const auto& p : s.scene().allowedPairs()) out.append(py::make_tuple(p.body_a, p.body_b, p.reason));
        return out;
      })
      .def_property("padding", [](PyScene& s) { return s.scene().padding(); },
                    [](PyScene& s, double p) { s.scene().setPadding(p); })
      .def_property("motion_clearance", [](PyScene& s) { return s.scene().motionClearance(); },
                    [](PyScene& s, double c) { s.scene().setMotionClearance(c); })
      .def_property("time_margin", [](PyScene& s) { return s.scene().timeMargin(); },
                    [](PyScene& s, double m) { s.scene().setTimeMargin(m); });
}

}  // namespace multi_arm_planner::core
