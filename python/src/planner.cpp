// dbp.plan, its result and grasp classes, each stage on its own, files and overlays. Arrays are
// shared with their owner (no copy) wherever the memory layout allows: input images that are
// C-contiguous float32 (depth) or uint8/bool (masks), output images, and the pixel, label and
// member lists of the stage results (views that keep their owner alive).
#include "planner.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "bindings.h"
#include "convert.h"
#include "dbp/baselines.h"
#include "dbp/candidates.h"
#include "dbp/dbscan.h"
#include "dbp/ddi.h"
#include "dbp/evaluate.h"
#include "dbp/filter.h"
#include "dbp/gmm.h"
#include "dbp/io.h"
#include "dbp/json.h"
#include "dbp/overlay.h"
#include "dbp/refine.h"
#include "options_class.h"

namespace dbp::python {
namespace {

// A numpy view of `count` rows of `cols` values of T at `data`, kept alive by `owner`.
template <typename T>
py::array View(const py::handle& owner, const T* data, std::size_t count, py::ssize_t cols = 1) {
  std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(count)};
  if (cols > 1) shape.push_back(cols);
  if (count == 0) return py::array_t<T>(shape);
  return py::array_t<T>(shape, data, owner);
}

// The std::vector member of a bound object as a numpy view kept alive by the object.
template <typename Owner, typename T, std::vector<T> Owner::*member>
py::array MemberView(const py::object& self) {
  const std::vector<T>& v = self.cast<const Owner&>().*member;
  return View(self, v.data(), v.size());
}

py::array Point2(cv::Point2d p) { return py::array_t<double>(2, &p.x); }

cv::Point2d PointFromPython(const py::handle& value, const std::string& what) {
  const Eigen::Vector2d v = Vector2FromPython(value, what);
  return {v.x(), v.y()};
}

template <typename T>
T OptionsOr(const py::handle& value, const char* what) {
  if (value.is_none()) return T();
  if (!py::isinstance<T>(value)) {
    throw py::type_error(std::string(what) + ": expected " +
                         py::str(py::type::of<T>().attr("__name__")).cast<std::string>() +
                         " or None, got " + Repr(value));
  }
  T options = value.cast<T>();
  options.Validate();
  return options;
}

std::string Dims(const cv::Mat& m) { return SizeText(m.cols, m.rows); }

// The workspace and background of a depth image from the plan()/filter_depth() arguments, with
// the CLI's checks and messages (argument names instead of its flags).
struct WorkspaceInput {
  Workspace workspace;
  cv::Mat background_m;
};

WorkspaceInput WorkspaceFromPython(const cv::Mat& depth, const py::handle& roi,
                                   const py::handle& mask, const py::handle& background,
                                   double depth_scale) {
  WorkspaceInput in;
  if (!roi.is_none()) in.workspace.roi = RoiFromPython(roi, depth.cols, depth.rows, "roi");
  if (!mask.is_none()) {
    in.workspace.mask = MaskFromArray(mask, "mask");
    if (in.workspace.mask.size() != depth.size()) {
      throw py::value_error("mask is " + Dims(in.workspace.mask) + " but the depth image is " +
                            Dims(depth));
    }
  }
  if (!background.is_none()) {
    in.background_m = DepthFromArray(background, "background", depth_scale);
    if (in.background_m.size() != depth.size()) {
      throw py::value_error("background is " + Dims(in.background_m) + " but the depth image is " +
                            Dims(depth));
    }
  }
  return in;
}

PyPlanResult RunPlan(const py::object& depth, const py::object& intrinsics, const py::object& roi,
                     const py::object& mask, const py::object& background, const py::object& method,
                     const py::object& config, const py::object& seed, int top, double depth_scale,
                     const py::object& avoid) {
  if (top < 1) throw py::value_error("top: expected an integer >= 1, got " + std::to_string(top));
  PlannerOptions options = PlannerOptionsFromPython(config, "config");
  if (!method.is_none())
    options.method = ParseMethod(py::str(method).cast<std::string>(), "method");
  if (!seed.is_none()) options.seed = SeedFromPython(seed, "seed");
  options.Validate();

  PlanInput input;
  input.depth_m = DepthFromArray(depth, "depth", depth_scale);
  input.intrinsics = IntrinsicsFromPython(intrinsics, "intrinsics");
  const int width = input.depth_m.cols, height = input.depth_m.rows;
  if (input.intrinsics.width != 0 &&
      (input.intrinsics.width != width || input.intrinsics.height != height)) {
    throw py::value_error("depth is " + SizeText(width, height) + " but intrinsics is for a " +
                          SizeText(input.intrinsics.width, input.intrinsics.height) + " image");
  }
  WorkspaceInput ws = WorkspaceFromPython(input.depth_m, roi, mask, background, depth_scale);
  input.workspace = std::move(ws.workspace);
  input.background_m = std::move(ws.background_m);
  input.avoid = AvoidFromPython(avoid);

  PyPlanResult out;
  out.method = options.method;
  {
    py::gil_scoped_release release;
    out.result = Plan(input, options);
  }
  out.total_grasps = out.result.grasps.size();
  if (out.result.grasps.size() > static_cast<std::size_t>(top)) out.result.grasps.resize(top);
  return out;
}

std::string ToJsonText(const PyPlanResult& r, int indent) {
  return ToJson(r.result, r.method).dump(indent) + "\n";
}

const PixelSet& PixelsArg(const py::handle& value, const char* what) {
  if (!py::isinstance<PixelSet>(value)) {
    throw py::type_error(std::string(what) + ": expected dbp.PixelSet (from filter_depth), got " +
                         Repr(value));
  }
  return value.cast<const PixelSet&>();
}

std::vector<cv::Point> PointsFromArray(const py::handle& value, const char* what) {
  const py::array raw = py::module_::import("numpy").attr("asarray")(value);
  const std::string kind = py::str(raw.dtype().attr("kind")).cast<std::string>();
  if (kind != "i" && kind != "u") {
    throw py::type_error(std::string(what) + ": expected integer pixel coordinates, got dtype " +
                         py::str(raw.dtype()).cast<std::string>());
  }
  if (raw.ndim() != 2 || raw.shape(1) != 2) {
    throw py::value_error(std::string(what) + ": expected shape (N, 2) of (u, v), got ndim " +
                          std::to_string(raw.ndim()));
  }
  const auto a = raw.cast<py::array_t<int64_t, py::array::c_style | py::array::forcecast>>();
  const auto p = a.unchecked<2>();
  std::vector<cv::Point> points(static_cast<std::size_t>(p.shape(0)));
  for (py::ssize_t i = 0; i < p.shape(0); ++i) {
    for (int c = 0; c < 2; ++c) {
      if (p(i, c) < std::numeric_limits<int>::min() || p(i, c) > std::numeric_limits<int>::max()) {
        throw py::value_error(std::string(what) + "[" + std::to_string(i) + "]: coordinate " +
                              std::to_string(p(i, c)) + " is out of the int range");
      }
    }
    points[i] = cv::Point(static_cast<int>(p(i, 0)), static_cast<int>(p(i, 1)));
  }
  return points;
}

cv::Mat Float32Image(const py::handle& value, const char* what) {
  return DepthFromArray(value, what, 1.0);
}

void BindResults(py::module_& m) {
  py::class_<CostTerms>(m, "CostTerms", "DBP cost terms of one candidate (evaluate.h).")
      .def(py::init<>())
      .def_property_readonly(
          "p", [](const CostTerms& t) { return py::array_t<double>(3, t.p); },
          "share of the samples (or DDI weight) in G1, G2, G3")
      .def_property_readonly(
          "h_m", [](const CostTerms& t) { return py::array_t<double>(3, t.h); },
          "max DDI of each component's samples [m]")
      .def_property_readonly(
          "x_px", [](const CostTerms& t) { return py::array_t<double>(3, t.x); },
          "mean t of each component's samples [px]")
      .def_readwrite("d_p", &CostTerms::d_p)
      .def_readwrite("d_h", &CostTerms::d_h)
      .def_readwrite("w_c", &CostTerms::w_c)
      .def_readwrite("x_d", &CostTerms::x_d)
      .def_readwrite("e", &CostTerms::e)
      .def_readwrite("num_samples", &CostTerms::num_samples)
      .def_readwrite("gmm_iterations", &CostTerms::gmm_iterations)
      .def_readwrite("gmm_converged", &CostTerms::gmm_converged)
      .def("__repr__", [](const CostTerms& t) {
        std::ostringstream os;
        os << "CostTerms(e=" << t.e << ", d_p=" << t.d_p << ", d_h=" << t.d_h << ", w_c=" << t.w_c
           << ", x_d=" << t.x_d << ")";
        return os.str();
      });

  OptionsClass<Grasp>(m, "Grasp", "grasp",
                      "One top-down grasp in the camera frame C (planner.h); Grasp.top_down builds "
                      "one from its image-plane description.")
      .Field("cluster_id", &Grasp::cluster_id, "cluster of the grasp")
      .Field("angle_index", &Grasp::angle_index, "candidate angle index, -1 for the baselines")
      .Property(
          "center_px", [](const Grasp& g) { return Point2(g.center_px); },
          [](Grasp& g, const py::object& v) { g.center_px = PointFromPython(v, "center_px"); },
          "grasp centre (u, v) in the image [px]")
      .Field("angle_deg", &Grasp::angle_deg, "closing direction, from +u towards +v [deg]")
      .Field("width_px", &Grasp::width_px, "opening [px]")
      .Field("width_m", &Grasp::width_m, "opening [m]")
      .Field("reach_depth_m", &Grasp::reach_depth_m, "depth the finger tips descend to [m]")
      .Property(
          "position_m", [](const Grasp& g) { return Eigen::Vector3d(g.p_CG); },
          [](Grasp& g, const py::object& v) { g.p_CG = Vector3FromPython(v, "position_m"); },
          "p_CG: centre at reach depth in the camera frame [m]")
      .Property(
          "rotation", [](const Grasp& g) { return Eigen::Matrix3d(g.R_CG); },
          [](Grasp& g, const py::object& v) { g.R_CG = Matrix3FromPython(v, "rotation"); },
          "R_CG: columns x_G (closing axis), y_G, z_G (approach, +z_C)")
      .Field("score", &Grasp::score, "e (DBP) or the median depth (baselines); lower is better")
      .Field("terms", &Grasp::terms, "CostTerms (DBP)")
      .Finish(
          +[](const Grasp&) {}, /*comparable=*/false)
      .def_static(
          "top_down",
          [](const py::object& center_px, double angle_deg, double width_m, double reach_depth_m,
             const py::object& intrinsics, double score) {
            const Intrinsics k = IntrinsicsFromPython(intrinsics, "intrinsics");
            Grasp g;
            g.center_px = PointFromPython(center_px, "center_px");
            g.angle_deg = angle_deg;
            g.width_m = width_m;
            g.reach_depth_m = reach_depth_m;
            if (!(std::isfinite(angle_deg) && std::isfinite(width_m) && width_m > 0 &&
                  std::isfinite(reach_depth_m) && reach_depth_m > 0)) {
              std::ostringstream os;
              os << "Grasp.top_down: expected a finite angle_deg, width_m > 0 and reach_depth_m "
                    "> 0, got "
                 << angle_deg << ", " << width_m << ", " << reach_depth_m;
              throw py::value_error(os.str());
            }
            g.width_px = width_m * k.fx / reach_depth_m;
            g.p_CG = BackProject(k, g.center_px, reach_depth_m);
            // The planner's grasp frame: x_G the closing axis in the image plane, z_G = +z_C.
            const double a = angle_deg * M_PI / 180.0;
            const Eigen::Vector3d x(std::cos(a), std::sin(a), 0.0), z(0.0, 0.0, 1.0);
            g.R_CG.col(0) = x;
            g.R_CG.col(1) = z.cross(x);
            g.R_CG.col(2) = z;
            g.score = score;
            return g;
          },
          py::arg("center_px"), py::arg("angle_deg"), py::arg("width_m"), py::arg("reach_depth_m"),
          py::arg("intrinsics"), py::arg("score") = 0.0,
          "A grasp at image point center_px closing at angle_deg, opening width_m, with the finger "
          "tips at depth reach_depth_m: position_m and rotation as the planner sets them.");

  py::class_<PixelSet>(m, "PixelSet", "The kept pixels of the depth filter (filter.h).")
      .def_readonly("width", &PixelSet::width)
      .def_readonly("height", &PixelSet::height)
      .def_property_readonly(
          "pixels",
          [](const py::object& self) {
            const PixelSet& s = self.cast<const PixelSet&>();
            return View(self, reinterpret_cast<const int*>(s.pixels.data()), s.pixels.size(), 2);
          },
          "(N, 2) int32 (u, v) of each kept pixel, raster order (a view)")
      .def_property_readonly("depth_m", &MemberView<PixelSet, float, &PixelSet::depth_m>,
                             "(N,) float32 depth of each kept pixel [m] (a view)")
      .def_readonly("threshold_m", &PixelSet::threshold_m)
      .def_readonly("num_valid", &PixelSet::num_valid)
      .def("__len__", [](const PixelSet& s) { return s.pixels.size(); })
      .def(
          "to_mask", [](const PixelSet& s) { return ArrayFromMat(ToMask(s)); },
          "The kept pixels as a uint8 mask (255 = kept) of the image's size.");

  py::class_<Clusters>(m, "Clusters", "DBSCAN's result, one entry per input point (dbscan.h).")
      .def_property_readonly("labels", &MemberView<Clusters, int, &Clusters::labels>,
                             "(N,) int32 cluster id, -1 = noise (a view)")
      .def_property_readonly("is_core", &MemberView<Clusters, uint8_t, &Clusters::is_core>,
                             "(N,) uint8, 1 = core point (a view)")
      .def_readonly("num_clusters", &Clusters::num_clusters)
      .def_readonly("num_noise", &Clusters::num_noise);

  py::class_<Region>(m, "Region", "One cluster's summary (candidates.h).")
      .def_readonly("id", &Region::id)
      .def_readonly("num_pixels", &Region::num_pixels)
      .def_property_readonly("centroid_px", [](const Region& r) { return Point2(r.centroid_px); })
      .def_property_readonly(
          "bbox",
          [](const Region& r) {
            return py::make_tuple(r.bbox.x, r.bbox.y, r.bbox.width, r.bbox.height);
          },
          "(u, v, width, height) [px]")
      .def_readonly("median_depth_m", &Region::median_depth_m)
      .def_readonly("min_depth_m", &Region::min_depth_m)
      .def_readonly("max_depth_m", &Region::max_depth_m)
      .def_property_readonly("members", &MemberView<Region, int, &Region::members>,
                             "(M,) int32 indices into the PixelSet (a view)")
      .def("__repr__", [](const Region& r) {
        std::ostringstream os;
        os << "Region(id=" << r.id << ", num_pixels=" << r.num_pixels << ", centroid_px=("
           << r.centroid_px.x << ", " << r.centroid_px.y << "), median_depth_m=" << r.median_depth_m
           << ")";
        return os.str();
      });

  py::class_<Candidate>(m, "Candidate", "One grasp candidate (candidates.h).")
      .def_readonly("region_index", &Candidate::region_index)
      .def_readonly("cluster_id", &Candidate::cluster_id)
      .def_readonly("angle_index", &Candidate::angle_index)
      .def_property_readonly("center_px", [](const Candidate& c) { return Point2(c.center_px); })
      .def_readonly("angle_deg", &Candidate::angle_deg)
      .def_readonly("width_px", &Candidate::width_px);

  py::class_<ScoredCandidate>(m, "ScoredCandidate", "An evaluated candidate (evaluate.h).")
      .def_readonly("candidate", &ScoredCandidate::candidate)
      .def_readonly("x_l_px", &ScoredCandidate::x_l_px)
      .def_readonly("terms", &ScoredCandidate::terms);

  py::class_<Profile>(m, "Profile", "The DDI along a closing line (evaluate.h).")
      .def(py::init([](const py::object& t_px, const py::object& ddi_m) {
             Profile p;
             p.t_px = t_px.cast<std::vector<double>>();
             p.ddi_m = ddi_m.cast<std::vector<double>>();
             return p;
           }),
           py::arg("t_px"), py::arg("ddi_m"))
      .def_property_readonly("t_px", &MemberView<Profile, double, &Profile::t_px>)
      .def_property_readonly("ddi_m", &MemberView<Profile, double, &Profile::ddi_m>);

  py::class_<GaussianComponent>(m, "GaussianComponent")
      .def_readonly("weight", &GaussianComponent::weight)
      .def_readonly("mean", &GaussianComponent::mean)
      .def_readonly("covariance", &GaussianComponent::covariance);
  py::class_<GmmFit>(m, "GmmFit", "A fitted mixture (gmm.h).")
      .def_readonly("components", &GmmFit::components)
      .def_property_readonly("assignment", &MemberView<GmmFit, int, &GmmFit::assignment>)
      .def_readonly("log_likelihood_history", &GmmFit::log_likelihood_history)
      .def_readonly("log_likelihood", &GmmFit::log_likelihood)
      .def_readonly("iterations", &GmmFit::iterations)
      .def_readonly("converged", &GmmFit::converged);

  py::class_<ModifiedGrasp>(m, "ModifiedGrasp", "The modifier's width and centre (refine.h).")
      .def_property_readonly("center_px",
                             [](const ModifiedGrasp& g) { return Point2(g.center_px); })
      .def_readonly("extent_px", &ModifiedGrasp::extent_px)
      .def_readonly("width_px", &ModifiedGrasp::width_px)
      .def_readonly("width_m", &ModifiedGrasp::width_m)
      .def_readonly("clamped", &ModifiedGrasp::clamped);

  py::class_<PyPlanResult>(m, "PlanResult", "The result of dbp.plan (planner.h, json.h).")
      .def_property_readonly(
          "status", [](const PyPlanResult& r) { return std::string(ToString(r.result.status)); },
          "'ok' or 'no_grasp'")
      .def_property_readonly("ok",
                             [](const PyPlanResult& r) {
                               return r.result.status == PlanStatus::kOk &&
                                      !r.result.grasps.empty();
                             })
      .def_property_readonly(
          "message", [](const PyPlanResult& r) { return r.result.message; },
          "the reason when no grasp was found")
      .def_property_readonly("method",
                             [](const PyPlanResult& r) { return std::string(ToString(r.method)); })
      .def_property_readonly(
          "timing_ms", [](const PyPlanResult& r) { return r.result.timing_ms; },
          "per stage and 'total' [ms]")
      .def_property_readonly(
          "grasps", [](const PyPlanResult& r) { return r.result.grasps; },
          "the best `top` grasps, best first")
      .def_property_readonly(
          "total_grasps", [](const PyPlanResult& r) { return r.total_grasps; },
          "how many grasps the planner found before the cut to `top`")
      .def_static(
          "from_grasps",
          [](const std::vector<Grasp>& grasps, const std::string& method,
             const std::string& message) {
            PyPlanResult r;
            r.result.grasps = grasps;
            r.result.status = grasps.empty() ? PlanStatus::kNoGrasp : PlanStatus::kOk;
            r.result.message = message;
            r.method = ParseMethod(method, "method");
            r.total_grasps = grasps.size();
            return r;
          },
          py::arg("grasps"), py::arg("method") = "dbp", py::arg("message") = "",
          "A result holding `grasps` (no diagnostics): what an external planner writes with "
          "to_json().")
      .def("to_json", &ToJsonText, py::arg("indent") = 2,
           "The JSON document `dbp plan --json` writes (the same bytes with indent=2).")
      .def_property_readonly(
          "kept",
          [](const py::object& self) {
            return py::cast(&self.cast<const PyPlanResult&>().result.diagnostics.kept,
                            py::return_value_policy::reference_internal, self);
          },
          "the kept pixels (PixelSet)")
      .def_property_readonly(
          "kept_mask",
          [](const PyPlanResult& r) {
            const PixelSet& kept = r.result.diagnostics.kept;
            return kept.width > 0 ? ArrayFromMat(ToMask(kept)) : py::object(py::none());
          },
          "uint8 (H, W), 255 = kept by the depth filter")
      .def_property_readonly(
          "labels", [](const PyPlanResult& r) { return ArrayFromMat(r.result.diagnostics.labels); },
          "int32 (H, W) cluster ids, -1 = not kept or noise (shared, no copy)")
      .def_property_readonly(
          "ddi", [](const PyPlanResult& r) { return ArrayFromMat(r.result.diagnostics.ddi_m); },
          "float32 (H, W) depth difference image [m] (DBP only, else None; shared, no copy)")
      .def_property_readonly("clusters",
                             [](const py::object& self) {
                               return py::cast(
                                   &self.cast<const PyPlanResult&>().result.diagnostics.clusters,
                                   py::return_value_policy::reference_internal, self);
                             })
      .def_property_readonly("regions",
                             [](const PyPlanResult& r) { return r.result.diagnostics.regions; })
      .def_property_readonly(
          "candidates", [](const PyPlanResult& r) { return r.result.diagnostics.candidates; },
          "DBP: every candidate with its cost terms")
      .def("__repr__", [](const PyPlanResult& r) {
        std::ostringstream os;
        os << "PlanResult(status='" << ToString(r.result.status) << "', method='"
           << ToString(r.method) << "', grasps=" << r.result.grasps.size() << "/" << r.total_grasps;
        if (!r.result.message.empty()) os << ", message='" << r.result.message << "'";
        os << ")";
        return os.str();
      });
}

void BindStages(py::module_& m) {
  m.def(
      "filter_depth",
      [](const py::object& depth, const py::object& roi, const py::object& mask,
         const py::object& background, const py::object& options, double depth_scale) {
        const cv::Mat d = DepthFromArray(depth, "depth", depth_scale);
        const WorkspaceInput ws = WorkspaceFromPython(d, roi, mask, background, depth_scale);
        const DepthFilterOptions o = OptionsOr<DepthFilterOptions>(options, "options");
        py::gil_scoped_release release;
        return FilterDepth(d, ws.workspace, o, ws.background_m);
      },
      py::arg("depth"), py::kw_only(), py::arg("roi") = py::none(), py::arg("mask") = py::none(),
      py::arg("background") = py::none(), py::arg("options") = py::none(),
      py::arg("depth_scale") = 0.001, "Stage 1: the pixels closest to the camera (filter.h).");
  m.def(
      "dbscan",
      [](const py::object& points, py::object width, py::object height, const py::object& options) {
        const DbscanOptions o = OptionsOr<DbscanOptions>(options, "options");
        if (py::isinstance<PixelSet>(points)) {
          const PixelSet& s = points.cast<const PixelSet&>();
          py::gil_scoped_release release;
          return Cluster(s.pixels, s.width, s.height, o);
        }
        if (width.is_none() || height.is_none()) {
          throw py::type_error("dbscan: width and height are required with an array of points");
        }
        const std::vector<cv::Point> p = PointsFromArray(points, "points");
        const int w = width.cast<int>(), h = height.cast<int>();
        py::gil_scoped_release release;
        return Cluster(p, w, h, o);
      },
      py::arg("points"), py::arg("width") = py::none(), py::arg("height") = py::none(),
      py::arg("options") = py::none(),
      "Stage 2: DBSCAN of a PixelSet (no copy) or of (N, 2) integer (u, v) points in a "
      "width x height image (dbscan.h).");
  m.def(
      "describe_regions",
      [](const py::object& pixels, const Clusters& clusters) {
        return DescribeRegions(PixelsArg(pixels, "pixels"), clusters);
      },
      py::arg("pixels"), py::arg("clusters"), "One Region per cluster (candidates.h).");
  m.def(
      "label_image",
      [](const py::object& pixels, const Clusters& clusters) {
        return ArrayFromMat(LabelImage(PixelsArg(pixels, "pixels"), clusters));
      },
      py::arg("pixels"), py::arg("clusters"),
      "int32 (H, W) cluster ids, -1 = not kept or noise (candidates.h).");
  m.def(
      "keep_cluster_tops",
      [](const py::object& pixels, const Clusters& clusters, double band_m) {
        return KeepClusterTops(PixelsArg(pixels, "pixels"), clusters, band_m);
      },
      py::arg("pixels"), py::arg("clusters"), py::arg("band_m"));
  m.def(
      "grow_cluster_tops",
      [](const py::object& pixels, const Clusters& clusters, const py::object& candidates,
         double band_m) {
        return GrowClusterTops(PixelsArg(pixels, "pixels"), clusters,
                               PixelsArg(candidates, "candidates"), band_m);
      },
      py::arg("pixels"), py::arg("clusters"), py::arg("candidates"), py::arg("band_m"));
  m.def(
      "generate_candidates",
      [](const std::vector<Region>& regions, const py::object& options) {
        return GenerateCandidates(regions, OptionsOr<CandidateOptions>(options, "options"));
      },
      py::arg("regions"), py::arg("options") = py::none(),
      "Stage 3: n candidates per region (candidates.h).");
  m.def(
      "ddi",
      [](const py::object& depth, const py::object& options, double depth_scale) {
        const cv::Mat d = DepthFromArray(depth, "depth", depth_scale);
        const DdiOptions o = OptionsOr<DdiOptions>(options, "options");
        cv::Mat out;
        {
          py::gil_scoped_release release;
          out = ComputeDdi(d, o);
        }
        return ArrayFromMat(out);
      },
      py::arg("depth"), py::arg("options") = py::none(), py::arg("depth_scale") = 0.001,
      "Stage 4: the depth difference image, float32 [m] (ddi.h).");
  m.def(
      "sample_profile",
      [](const py::object& ddi, const py::object& center_px, double angle_deg, double length_px,
         double step_px) {
        return SampleProfile(Float32Image(ddi, "ddi"), PointFromPython(center_px, "center_px"),
                             angle_deg, length_px, step_px);
      },
      py::arg("ddi"), py::arg("center_px"), py::arg("angle_deg"), py::arg("length_px"),
      py::arg("step_px") = 1.0, "The DDI along a closing line (evaluate.h).");
  m.def(
      "evaluate_profile",
      [](const Profile& profile, double x_l_px, const py::object& options) {
        return EvaluateProfile(profile, x_l_px, OptionsOr<EvaluatorOptions>(options, "options"));
      },
      py::arg("profile"), py::arg("x_l_px"), py::arg("options") = py::none(),
      "Cost terms of one profile (evaluate.h).");
  m.def(
      "evaluate",
      [](const py::object& ddi, const std::vector<Region>& regions,
         const std::vector<Candidate>& candidates, double fx, const py::object& options) {
        const cv::Mat d = Float32Image(ddi, "ddi");
        const EvaluatorOptions o = OptionsOr<EvaluatorOptions>(options, "options");
        py::gil_scoped_release release;
        return EvaluateCandidates(d, regions, candidates, fx, o);
      },
      py::arg("ddi"), py::arg("regions"), py::arg("candidates"), py::arg("fx"),
      py::arg("options") = py::none(),
      "Stage 5: every candidate's cost terms (evaluate.h EvaluateCandidates).");
  m.def("width_index", &WidthIndex, py::arg("x_d_px"), py::arg("c_px"), py::arg("x_l_px"),
        "w_c of eq. 4 (evaluate.h).");
  m.def(
      "fit_gmm_2d",
      [](const py::object& points, int k, const py::object& options) {
        const auto a =
            py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(points);
        if (!a || a.ndim() != 2 || a.shape(1) != 2) {
          throw py::value_error("points: expected an (N, 2) array of numbers, got " + Repr(points));
        }
        std::vector<Eigen::Vector2d> p(static_cast<std::size_t>(a.shape(0)));
        for (py::ssize_t i = 0; i < a.shape(0); ++i) p[i] = {a.at(i, 0), a.at(i, 1)};
        const GmmOptions o = OptionsOr<GmmOptions>(options, "options");
        py::gil_scoped_release release;
        return FitGmm2d(p, k, o);
      },
      py::arg("points"), py::arg("k"), py::arg("options") = py::none(), "EM fit (gmm.h).");
  m.def(
      "fit_gmm_1d_weighted",
      [](const std::vector<double>& x, const std::vector<double>& w, int k,
         const py::object& options) {
        return FitGmm1dWeighted(x, w, k, OptionsOr<GmmOptions>(options, "options"));
      },
      py::arg("x"), py::arg("w"), py::arg("k"), py::arg("options") = py::none(),
      "Weighted 1-D EM fit (gmm.h).");
  m.def(
      "modify_grasp",
      [](const py::object& labels, const Region& region, const py::object& center_px,
         double angle_deg, double fx, const py::object& options) {
        const py::array a = py::module_::import("numpy").attr("ascontiguousarray")(labels);
        if (py::str(a.dtype()).cast<std::string>() != "int32" || a.ndim() != 2) {
          throw py::type_error("labels: expected an int32 (H, W) array (label_image), got " +
                               py::str(a.dtype()).cast<std::string>());
        }
        const cv::Mat l(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_32SC1,
                        const_cast<void*>(a.data()));
        return ModifyGrasp(l, region, PointFromPython(center_px, "center_px"), angle_deg, fx,
                           OptionsOr<ModifierOptions>(options, "options"));
      },
      py::arg("labels"), py::arg("region"), py::arg("center_px"), py::arg("angle_deg"),
      py::arg("fx"), py::arg("options") = py::none(), "Stage 6: the modifier (refine.h).");
  m.def(
      "reach_depth",
      [](const Region& region, const py::object& options) {
        return ReachDepth(region, OptionsOr<ReachOptions>(options, "options"));
      },
      py::arg("region"), py::arg("options") = py::none(),
      "Stage 7: the reach depth of eq. 6 [m] (refine.h).");
  m.def(
      "pca_angle_deg",
      [](const py::object& pixels, const Region& region) {
        return PcaAngleDeg(PixelsArg(pixels, "pixels"), region);
      },
      py::arg("pixels"), py::arg("region"), "The PCA baseline's angle (baselines.h).");
  m.def(
      "random_angle_deg",
      [](const py::object& seed) { return RandomAngleDeg(SeedFromPython(seed, "seed")); },
      py::arg("seed"), "The Random baseline's angle (baselines.h).");
  m.def(
      "back_project",
      [](const py::object& intrinsics, const py::object& uv, double z_m) {
        return BackProject(IntrinsicsFromPython(intrinsics, "intrinsics"),
                           PointFromPython(uv, "uv"), z_m);
      },
      py::arg("intrinsics"), py::arg("uv"), py::arg("z_m"),
      "Pixel (u, v) at depth z into the camera frame [m].");
}

void BindFiles(py::module_& m) {
  auto path = [](const py::object& p) {
    return py::module_::import("os").attr("fspath")(p).cast<std::string>();
  };
  m.def(
      "load_depth",
      [path](const py::object& p, double scale) { return ArrayFromMat(LoadDepth(path(p), scale)); },
      py::arg("path"), py::arg("depth_scale") = 0.001,
      "A 16-bit PNG or NPY depth image as float32 metres (io.h).");
  m.def(
      "load_mask", [path](const py::object& p) { return ArrayFromMat(LoadMask(path(p))); },
      py::arg("path"), "A mask PNG as uint8 0/255 (io.h).");
  m.def(
      "load_intrinsics", [path](const py::object& p) { return LoadIntrinsics(path(p)); },
      py::arg("path"), "Intrinsics from a 3x3 K text file or JSON (io.h).");
  m.def(
      "save_png",
      [path](const py::object& p, const py::array& image) {
        const py::array a = py::module_::import("numpy").attr("ascontiguousarray")(image);
        const std::string dtype = py::str(a.dtype()).cast<std::string>();
        const int depth = dtype == "uint8" ? CV_8U : dtype == "uint16" ? CV_16U : -1;
        const int channels = a.ndim() == 2 ? 1 : a.ndim() == 3 ? static_cast<int>(a.shape(2)) : 0;
        if (depth < 0 || (channels != 1 && channels != 3)) {
          throw py::type_error("image: expected uint8 or uint16 with 1 or 3 channels, got " +
                               dtype + " with ndim " + std::to_string(a.ndim()));
        }
        const cv::Mat m(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)),
                        CV_MAKETYPE(depth, channels), const_cast<void*>(a.data()));
        SavePng(path(p), m);
      },
      py::arg("path"), py::arg("image"), "Writes a PNG (BGR for 3 channels) (io.h).");
  m.def(
      "save_npy",
      [path](const py::object& p, const py::object& image) {
        SaveNpy(path(p), Float32Image(image, "image"));
      },
      py::arg("path"), py::arg("image"), "Writes a float32 (H, W) NPY (io.h).");
  m.def(
      "draw_overlay",
      [](const py::object& depth, const py::object& intrinsics, const PyPlanResult& result,
         int top_n, bool draw_candidates, double depth_scale) {
        OverlayOptions o;
        o.top_n = top_n;
        o.draw_candidates = draw_candidates;
        return ArrayFromMat(DrawOverlay(DepthFromArray(depth, "depth", depth_scale),
                                        IntrinsicsFromPython(intrinsics, "intrinsics"),
                                        result.result, o));
      },
      py::arg("depth"), py::arg("intrinsics"), py::arg("result"), py::kw_only(),
      py::arg("top_n") = OverlayOptions().top_n,
      py::arg("draw_candidates") = OverlayOptions().draw_candidates, py::arg("depth_scale") = 0.001,
      "BGR uint8 (H, W, 3) picture of a plan, as `dbp plan --overlay` draws it (overlay.h).");
}

}  // namespace

PlanResult PlanResultFromPython(const py::handle& value, const std::string& what) {
  PlanResult out;
  if (value.is_none()) {
    out.status = PlanStatus::kNoGrasp;
    out.message = what + " returned None";
    return out;
  }
  if (py::isinstance<PyPlanResult>(value)) return value.cast<const PyPlanResult&>().result;
  if (py::isinstance<Grasp>(value)) {
    out.grasps.push_back(value.cast<Grasp>());
  } else if (py::isinstance<py::sequence>(value) && !py::isinstance<py::str>(value)) {
    for (const py::handle item : value.cast<py::sequence>()) {
      if (!py::isinstance<Grasp>(item)) {
        throw py::type_error(what + " returned a sequence holding " + Repr(item) +
                             ", expected dbp.Grasp objects");
      }
      out.grasps.push_back(item.cast<Grasp>());
    }
  } else {
    throw py::type_error(what + " returned " + Repr(value) +
                         ": expected a dbp.Grasp, a list of them, a dbp.PlanResult or None");
  }
  if (out.grasps.empty()) {
    out.status = PlanStatus::kNoGrasp;
    out.message = what + " returned no grasp";
  } else {
    out.status = PlanStatus::kOk;
  }
  return out;
}

void BindPlanner(py::module_& m) {
  BindResults(m);
  m.def("plan", &RunPlan, py::arg("depth"), py::arg("intrinsics"), py::kw_only(),
        py::arg("roi") = py::none(), py::arg("mask") = py::none(),
        py::arg("background") = py::none(), py::arg("method") = py::none(),
        py::arg("config") = py::none(), py::arg("seed") = py::none(), py::arg("top") = 1,
        py::arg("depth_scale") = 0.001, py::arg("avoid") = py::none(),
        "Plans grasps on one depth image, as `dbp plan` does (planner.h). The GIL is released "
        "while the planner runs.");
  BindStages(m);
  BindFiles(m);
}

}  // namespace dbp::python
