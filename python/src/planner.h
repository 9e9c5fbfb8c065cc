// The Python form of a plan result, shared by planner.cpp and sim.cpp.
#pragma once

#include <cstddef>

#include <pybind11/pybind11.h>

#include "dbp/planner.h"

namespace dbp::python {

namespace py = pybind11;

/// What dbp.plan returns: the library's result with its grasps cut to `top` (as `dbp plan`
/// reports them), the method it was planned with (for to_json) and how many grasps there were.
struct PyPlanResult {
  PlanResult result;
  Method method = Method::kDbp;
  std::size_t total_grasps = 0;
};

/// The grasps a Python planner returned: None (no grasp), a dbp.Grasp, a sequence of them, or a
/// dbp.PlanResult. `what` names the planner in messages. Raises TypeError for anything else.
PlanResult PlanResultFromPython(const py::handle& value, const std::string& what);

}  // namespace dbp::python
