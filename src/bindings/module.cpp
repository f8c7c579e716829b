// multi_arm_planner._core: the private compiled module. The public Python API is multi_arm_planner.Cell.
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace multi_arm_planner::core {
void defineCell(py::module_& m);
void defineMotion(py::module_& m);
}  // namespace multi_arm_planner::core

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++ core of multi_arm_planner (kinematics, collision scene). Use multi_arm_planner.Cell instead.";
  multi_arm_planner::core::defineCell(m);
  multi_arm_planner::core::defineMotion(m);
}
