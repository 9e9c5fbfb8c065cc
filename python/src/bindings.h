// The parts of the extension module dbp._dbp, each defined in its own file.
#pragma once

#include <string>

#include <pybind11/pybind11.h>

#include "dbp/planner.h"

namespace dbp::python {

namespace py = pybind11;

/// Intrinsics, AvoidPlace and every options struct as classes with keyword construction
/// (options.cpp).
void BindOptions(py::module_& m);
/// plan(), its result and grasp classes, each stage, files and overlays (planner.cpp).
void BindPlanner(py::module_& m);
/// The validation world: scenarios, worlds, rendering, trials, rounds, sweeps (sim.cpp).
void BindSim(py::module_& m);

/// Planner options from the `config` argument: None (defaults), a PlannerOptions object, a dict
/// (read by the library's config parser like a YAML file's content, so its messages are the
/// same) or a path (str or os.PathLike) of a YAML file (LoadPlannerConfig). Validated.
PlannerOptions PlannerOptionsFromPython(const py::handle& config, const std::string& what);

}  // namespace dbp::python
