// Options structs as Python classes: keyword construction (nested options also as dicts),
// validation by the library's Validate() (ValueError naming the field, e.g. "dbscan.eps_px", and
// the value), repr, to_dict and equality.
#include <sstream>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "convert.h"
#include "dbp/config.h"
#include "dbp/io.h"
#include "options_class.h"

namespace dbp::python {

PlannerOptions PlannerOptionsFromPython(const py::handle& config, const std::string& what) {
  PlannerOptions options;
  if (config.is_none()) {
    // the defaults
  } else if (py::isinstance<PlannerOptions>(config)) {
    options = config.cast<PlannerOptions>();
  } else if (py::isinstance<py::dict>(config)) {
    // JSON is YAML: the library's parser reads the dict with the messages a config file gets.
    const py::object json = py::module_::import("json");
    const py::object to_builtin =
        py::module_::import("builtins")
            .attr("eval")("lambda v: v.item() if hasattr(v, 'item') else str(v)");
    std::string text;
    try {
      text = json.attr("dumps")(config, py::arg("default") = to_builtin).cast<std::string>();
    } catch (const py::error_already_set& e) {
      throw py::type_error(what + ": cannot read the dict: " + std::string(e.what()));
    }
    options = ParsePlannerConfig(text, what);
  } else if (py::isinstance<py::str>(config) ||
             py::isinstance(config, py::module_::import("os").attr("PathLike"))) {
    const std::string path = py::module_::import("os").attr("fspath")(config).cast<std::string>();
    options = LoadPlannerConfig(path);
  } else {
    throw py::type_error(what +
                         ": expected None, a dict, a YAML file path or dbp.PlannerOptions, "
                         "got " +
                         Repr(config));
  }
  options.Validate();
  return options;
}

void BindOptions(py::module_& m) {
  py::class_<Intrinsics>(m, "Intrinsics", "Pinhole intrinsics in pixels (dbp/types.h).")
      .def(py::init([](const py::kwargs& kwargs) {
             py::dict d;
             for (const auto& item : kwargs) d[item.first] = item.second;
             return IntrinsicsFromPython(d, "intrinsics");
           }),
           "Intrinsics(fx=..., fy=..., cx=..., cy=..., width=0, height=0); validated.")
      .def_readwrite("fx", &Intrinsics::fx, "focal length along u [px], > 0")
      .def_readwrite("fy", &Intrinsics::fy, "focal length along v [px], > 0")
      .def_readwrite("cx", &Intrinsics::cx, "principal point u [px]")
      .def_readwrite("cy", &Intrinsics::cy, "principal point v [px]")
      .def_readwrite("width", &Intrinsics::width, "image width [px], 0 = not given")
      .def_readwrite("height", &Intrinsics::height, "image height [px], 0 = not given")
      .def_property_readonly(
          "K",
          [](const Intrinsics& k) {
            Eigen::Matrix3d K;
            K << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
            return K;
          },
          "The 3x3 camera matrix.")
      .def_static(
          "from_value", [](const py::object& v) { return IntrinsicsFromPython(v, "intrinsics"); },
          "From a 3x3 K, a dict or an Intrinsics (validated).")
      .def("validate", &Intrinsics::Validate)
      .def("to_dict",
           [](const Intrinsics& k) {
             return py::dict(py::arg("fx") = k.fx, py::arg("fy") = k.fy, py::arg("cx") = k.cx,
                             py::arg("cy") = k.cy, py::arg("width") = k.width,
                             py::arg("height") = k.height);
           })
      .def("__eq__",
           [](const Intrinsics& a, const Intrinsics& b) {
             return a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy &&
                    a.width == b.width && a.height == b.height;
           })
      .def("__repr__", [](const Intrinsics& k) {
        std::ostringstream os;
        os.precision(17);
        os << "Intrinsics(fx=" << k.fx << ", fy=" << k.fy << ", cx=" << k.cx << ", cy=" << k.cy
           << ", width=" << k.width << ", height=" << k.height << ")";
        return os.str();
      });

  py::class_<AvoidPlace>(m, "AvoidPlace",
                         "A place the planner keeps its grasp centres away from (failure memory).")
      .def(py::init([](const py::object& p_C, double radius_m) {
             AvoidPlace a;
             a.p_C = Vector3FromPython(p_C, "p_C");
             a.radius_m = radius_m;
             ValidateAvoidPlaces({a});
             return a;
           }),
           py::arg("p_C"), py::arg("radius_m") = AvoidPlace().radius_m)
      .def_readwrite("p_C", &AvoidPlace::p_C, "the failed grasp's point in the camera frame [m]")
      .def_readwrite("radius_m", &AvoidPlace::radius_m, "radius across the optical axis [m]")
      .def("__repr__", [](const AvoidPlace& a) {
        std::ostringstream os;
        os << "AvoidPlace(p_C=[" << a.p_C.x() << ", " << a.p_C.y() << ", " << a.p_C.z()
           << "], radius_m=" << a.radius_m << ")";
        return os.str();
      });

  OptionsClass<DepthFilterOptions>(m, "DepthFilterOptions", "filter", "Depth filter (filter.h).")
      .Field("keep_fraction", &DepthFilterOptions::keep_fraction, "p, (0, 1]; paper: 0.1")
      .Field("background_tolerance_m", &DepthFilterOptions::background_tolerance_m, "[m], > 0")
      .Finish(&CallValidate<DepthFilterOptions>);
  OptionsClass<DbscanOptions>(m, "DbscanOptions", "dbscan", "DBSCAN (dbscan.h).")
      .Field("eps_px", &DbscanOptions::eps_px, "neighbourhood radius [px], (0, 100]; paper: 10")
      .Field("min_samples", &DbscanOptions::min_samples, ">= 1; paper: 5")
      .Finish(&CallValidate<DbscanOptions>);
  OptionsClass<RegionOptions>(m, "RegionOptions", "regions", "Cluster tops (candidates.h).")
      .Field("top_band_m", &RegionOptions::top_band_m, "0 (off) or (0, 1] [m]")
      .Finish(&CallValidate<RegionOptions>);
  OptionsClass<CandidateOptions>(m, "CandidateOptions", "candidates", "Candidates (candidates.h).")
      .Field("num_angles", &CandidateOptions::num_angles, "n, 1..3600; paper: 20")
      .Finish(&CallValidate<CandidateOptions>);
  OptionsClass<DdiOptions>(m, "DdiOptions", "ddi", "Depth difference image (ddi.h).")
      .Field("window", &DdiOptions::window, "m, odd, 3..31; paper: 3")
      .Finish(&CallValidate<DdiOptions>);
  OptionsClass<GmmOptions>(m, "GmmOptions", "gmm", "EM of the mixtures (gmm.h).")
      .Field("max_iterations", &GmmOptions::max_iterations, "[1, 100000]")
      .Field("tolerance", &GmmOptions::tolerance, ">= 0")
      .Field("variance_floor", &GmmOptions::variance_floor, "[1e-12, 1e12]")
      .Finish(&CallValidate<GmmOptions>);
  OptionsClass<EvaluatorOptions>(m, "EvaluatorOptions", "evaluator", "Evaluator (evaluate.h).")
      .Field("max_opening_m", &EvaluatorOptions::max_opening_m, "(0, 1] [m]; 2F-85: 0.085")
      .Field("c_px", &EvaluatorOptions::c_px, "c of eq. 4 [px]; paper: 80")
      .Field("c_fraction", &EvaluatorOptions::c_fraction, "0 (off) or (0, 1]")
      .Field("sample_step_px", &EvaluatorOptions::sample_step_px, "(0, 10] [px]")
      .Property(
          "gmm_mode", [](const EvaluatorOptions& o) { return std::string(ToString(o.gmm_mode)); },
          [](EvaluatorOptions& o, const std::string& s) { o.gmm_mode = ParseGmmMode(s); },
          "'points2d' or 'weighted1d'")
      .Field("gmm", &EvaluatorOptions::gmm, "GmmOptions of the 3-component fit")
      .Finish(&CallValidate<EvaluatorOptions>);
  OptionsClass<ModifierOptions>(m, "ModifierOptions", "modifier",
                                "Width/centre modifier (refine.h).")
      .Field("margin_m", &ModifierOptions::margin_m, ">= 0 [m]")
      .Field("max_opening_m", &ModifierOptions::max_opening_m, "> 0 [m]")
      .Field("fixed_width_m", &ModifierOptions::fixed_width_m, "0 (off) or (0, max_opening_m]")
      .Field("skip_too_wide", &ModifierOptions::skip_too_wide, "skip clamped candidates (DBP)")
      .Finish(&CallValidate<ModifierOptions>);
  OptionsClass<ReachOptions>(m, "ReachOptions", "reach", "Reaching distance (refine.h).")
      .Field("k", &ReachOptions::k, "k of eq. 6, [0, 10]; paper: 0.5")
      .Field("min_grip_depth_m", &ReachOptions::min_grip_depth_m, "[0, 1] [m]")
      .Field("max_grip_depth_m", &ReachOptions::max_grip_depth_m, "0 (off) or [min, 1] [m]")
      .Finish(&CallValidate<ReachOptions>);
  OptionsClass<PlannerOptions>(m, "PlannerOptions", "", "Every planner option (planner.h).")
      .Property(
          "method", [](const PlannerOptions& o) { return std::string(ToString(o.method)); },
          [](PlannerOptions& o, const std::string& s) { o.method = ParseMethod(s); },
          "a method name of dbp plan: 'dbp', 'pca', 'random', ...")
      .Field("seed", &PlannerOptions::seed, "seed of the Random baseline")
      .Field("grasps_per_cluster", &PlannerOptions::grasps_per_cluster, ">= 1")
      .Field("filter", &PlannerOptions::filter, "DepthFilterOptions")
      .Field("dbscan", &PlannerOptions::dbscan, "DbscanOptions")
      .Field("regions", &PlannerOptions::regions, "RegionOptions")
      .Field("candidates", &PlannerOptions::candidates, "CandidateOptions")
      .Field("ddi", &PlannerOptions::ddi, "DdiOptions")
      .Field("evaluator", &PlannerOptions::evaluator, "EvaluatorOptions")
      .Field("modifier", &PlannerOptions::modifier, "ModifierOptions")
      .Field("reach", &PlannerOptions::reach, "ReachOptions")
      .Finish(&CallValidate<PlannerOptions>)
      .def(
          "to_yaml", [](const PlannerOptions& o) { return ToYaml(o); },
          "The options as YAML, as `dbp config --print-defaults` writes them.")
      .def_static(
          "from_yaml",
          [](const std::string& text, const std::string& source) {
            return ParsePlannerConfig(text, source);
          },
          py::arg("text"), py::arg("source") = "yaml", "Parses YAML text (dbp/config.h).")
      .def_static(
          "load", [](const py::object& path) { return PlannerOptionsFromPython(path, "config"); },
          py::arg("path"), "Reads a YAML config file (dbp/config.h).");
}

}  // namespace dbp::python
