#include "dbp/config.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "dbp/io.h"

namespace dbp {
namespace {

// The config's names of the GMM modes (the option values of evaluator.gmm_mode).
const char* GmmModeName(GmmMode mode) {
  switch (mode) {
    case GmmMode::kPoints2d:
      return "points2d";
    case GmmMode::kWeighted1d:
      return "weighted1d";
  }
  return "unknown";
}

std::string Describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar().substr(0, 60) + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "nothing";
  }
}

// Reads one YAML document into the options, naming the key path of anything it refuses.
class ConfigReader {
 public:
  explicit ConfigReader(const std::string& source) : source_(source) {}

  [[noreturn]] void Fail(const YAML::Node& node, const std::string& key,
                         const std::string& what) const {
    std::ostringstream os;
    os << source_;
    if (!node.Mark().is_null()) os << ":" << node.Mark().line + 1;
    os << ": " << key << ": " << what;
    throw std::invalid_argument(os.str());
  }

  template <typename T>
  T Scalar(const YAML::Node& node, const std::string& key, const char* expected) const {
    if (!node.IsScalar())
      Fail(node, key, std::string("expected ") + expected + ", got " + Describe(node));
    T value{};
    if (!YAML::convert<T>::decode(node, value)) {
      Fail(node, key, std::string("expected ") + expected + ", got " + Describe(node));
    }
    return value;
  }
  double Number(const YAML::Node& n, const std::string& k) const {
    return Scalar<double>(n, k, "a number");
  }
  int Integer(const YAML::Node& n, const std::string& k) const {
    return Scalar<int>(n, k, "an integer");
  }
  uint64_t Unsigned(const YAML::Node& n, const std::string& k) const {
    return Scalar<uint64_t>(n, k, "a non-negative integer");
  }
  std::string String(const YAML::Node& n, const std::string& k) const {
    return Scalar<std::string>(n, k, "a string");
  }
  bool Bool(const YAML::Node& n, const std::string& k) const {
    return Scalar<bool>(n, k, "true or false");
  }

  // Calls `field(name, value, path)` for every entry of the map `node`; unknown keys (not in
  // `known`), duplicate keys and non-scalar keys are errors naming the path.
  void ForEach(const YAML::Node& node, const std::string& prefix,
               const std::vector<std::string>& known,
               const std::function<void(const std::string&, const YAML::Node&, const std::string&)>&
                   field) const {
    const std::string where = prefix.empty() ? "(top level)" : prefix;
    if (!node.IsMap()) Fail(node, where, "expected a map of options, got " + Describe(node));
    std::set<std::string> seen;
    for (const auto& entry : node) {
      if (!entry.first.IsScalar()) Fail(entry.first, where, "keys must be plain names");
      const std::string name = entry.first.Scalar();
      const std::string path = prefix.empty() ? name : prefix + "." + name;
      bool is_known = false;
      for (const std::string& k : known) is_known = is_known || k == name;
      if (!is_known) {
        std::string list;
        for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
        Fail(entry.first, path, "unknown key (expected one of " + list + ")");
      }
      if (!seen.insert(name).second) Fail(entry.first, path, "duplicate key");
      field(name, entry.second, path);
    }
  }

  void Read(const YAML::Node& root, PlannerOptions& o) const {
    ForEach(root, "",
            {"method", "seed", "grasps_per_cluster", "filter", "dbscan", "regions", "candidates",
             "ddi", "evaluator", "modifier", "reach", "footprint", "dbp_plus"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              if (name == "method") {
                try {
                  o.method = ParseMethod(String(v, path), path);
                } catch (const std::invalid_argument&) {
                  Fail(v, path, std::string("expected dbp, dbp+, pca or random, got ") + Describe(v));
                }
              } else if (name == "seed") {
                o.seed = Unsigned(v, path);
              } else if (name == "grasps_per_cluster") {
                o.grasps_per_cluster = Integer(v, path);
              } else if (name == "filter") {
                ReadFilter(v, path, o.filter);
              } else if (name == "dbscan") {
                ReadDbscan(v, path, o.dbscan);
              } else if (name == "regions") {
                ForEach(v, path, {"top_band_m"},
                        [&](const std::string&, const YAML::Node& x, const std::string& p) {
                          o.regions.top_band_m = Number(x, p);
                        });
              } else if (name == "candidates") {
                ForEach(v, path, {"num_angles"},
                        [&](const std::string&, const YAML::Node& x, const std::string& p) {
                          o.candidates.num_angles = Integer(x, p);
                        });
              } else if (name == "ddi") {
                ForEach(v, path, {"window"},
                        [&](const std::string&, const YAML::Node& x, const std::string& p) {
                          o.ddi.window = Integer(x, p);
                        });
              } else if (name == "evaluator") {
                ReadEvaluator(v, path, o.evaluator);
              } else if (name == "modifier") {
                ReadModifier(v, path, o.modifier);
              } else if (name == "footprint") {
                ReadFootprint(v, path, o.footprint);
              } else if (name == "dbp_plus") {
                ReadDbpPlus(v, path, o.plus);
              } else if (name == "reach") {
                ForEach(v, path, {"k", "min_grip_depth_m", "max_grip_depth_m"},
                        [&](const std::string& key, const YAML::Node& x, const std::string& p) {
                          if (key == "k") {
                            o.reach.k = Number(x, p);
                          } else if (key == "min_grip_depth_m") {
                            o.reach.min_grip_depth_m = Number(x, p);
                          } else {
                            o.reach.max_grip_depth_m = Number(x, p);
                          }
                        });
              }
            });
  }

 private:
  void ReadFootprint(const YAML::Node& node, const std::string& prefix, FootprintOptions& o) const {
    ForEach(
        node, prefix,
        {"stroke_m", "finger_width_m", "finger_thickness_m", "finger_length_m", "palm_length_m",
         "palm_width_m", "finger_clearance_m", "palm_clearance_m", "rim_depth_m", "hole_reach_px"},
        [&](const std::string& name, const YAML::Node& v, const std::string& path) {
          if (name == "hole_reach_px") {
            o.hole_reach_px = Integer(v, path);
            return;
          }
          const double x = Number(v, path);
          if (name == "stroke_m") o.stroke_m = x;
          if (name == "finger_width_m") o.finger_width_m = x;
          if (name == "finger_thickness_m") o.finger_thickness_m = x;
          if (name == "finger_length_m") o.finger_length_m = x;
          if (name == "palm_length_m") o.palm_length_m = x;
          if (name == "palm_width_m") o.palm_width_m = x;
          if (name == "finger_clearance_m") o.finger_clearance_m = x;
          if (name == "palm_clearance_m") o.palm_clearance_m = x;
          if (name == "rim_depth_m") o.rim_depth_m = x;
        });
  }
  void ReadDbpPlus(const YAML::Node& node, const std::string& prefix, DbpPlusOptions& o) const {
    ForEach(node, prefix,
            {"top_radius_m", "max_tops", "max_scene_tops", "offset_m", "edge_drop_m",
             "min_extent_m", "min_grip_m", "max_clusters", "max_evaluated", "grip_weight",
             "cost_weight_m", "cost_cap", "max_edge_slant_deg", "max_off_centre", "best_effort",
             "grip_to_outline", "widen_to_edges"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              static const std::pair<const char*, int DbpPlusOptions::*> kIntegers[] = {
                  {"max_tops", &DbpPlusOptions::max_tops},
                  {"max_scene_tops", &DbpPlusOptions::max_scene_tops},
                  {"max_clusters", &DbpPlusOptions::max_clusters},
                  {"max_evaluated", &DbpPlusOptions::max_evaluated}};
              static const std::pair<const char*, bool DbpPlusOptions::*> kBools[] = {
                  {"best_effort", &DbpPlusOptions::best_effort},
                  {"grip_to_outline", &DbpPlusOptions::grip_to_outline},
                  {"widen_to_edges", &DbpPlusOptions::widen_to_edges}};
              for (const auto& [key, member] : kIntegers) {
                if (name == key) {
                  o.*member = Integer(v, path);
                  return;
                }
              }
              for (const auto& [key, member] : kBools) {
                if (name == key) {
                  o.*member = Bool(v, path);
                  return;
                }
              }
              const double x = Number(v, path);
              if (name == "top_radius_m") o.top_radius_m = x;
              if (name == "offset_m") o.offset_m = x;
              if (name == "edge_drop_m") o.edge_drop_m = x;
              if (name == "min_extent_m") o.min_extent_m = x;
              if (name == "min_grip_m") o.min_grip_m = x;
              if (name == "grip_weight") o.grip_weight = x;
              if (name == "cost_weight_m") o.cost_weight_m = x;
              if (name == "cost_cap") o.cost_cap = x;
              if (name == "max_edge_slant_deg") o.max_edge_slant_deg = x;
              if (name == "max_off_centre") o.max_off_centre = x;
            });
  }
  void ReadFilter(const YAML::Node& node, const std::string& prefix, DepthFilterOptions& o) const {
    ForEach(node, prefix, {"keep_fraction", "background_tolerance_m"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              if (name == "keep_fraction") o.keep_fraction = Number(v, path);
              if (name == "background_tolerance_m") o.background_tolerance_m = Number(v, path);
            });
  }
  void ReadDbscan(const YAML::Node& node, const std::string& prefix, DbscanOptions& o) const {
    ForEach(node, prefix, {"eps_px", "min_samples"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              if (name == "eps_px") o.eps_px = Number(v, path);
              if (name == "min_samples") o.min_samples = Integer(v, path);
            });
  }
  void ReadEvaluator(const YAML::Node& node, const std::string& prefix, EvaluatorOptions& o) const {
    ForEach(node, prefix,
            {"max_opening_m", "c_px", "c_fraction", "sample_step_px", "gmm_mode", "gmm"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              if (name == "max_opening_m") o.max_opening_m = Number(v, path);
              if (name == "c_px") o.c_px = Number(v, path);
              if (name == "c_fraction") o.c_fraction = Number(v, path);
              if (name == "sample_step_px") o.sample_step_px = Number(v, path);
              if (name == "gmm_mode") {
                const std::string mode = String(v, path);
                if (mode == GmmModeName(GmmMode::kPoints2d)) {
                  o.gmm_mode = GmmMode::kPoints2d;
                } else if (mode == GmmModeName(GmmMode::kWeighted1d)) {
                  o.gmm_mode = GmmMode::kWeighted1d;
                } else {
                  Fail(v, path, "expected points2d or weighted1d, got " + Describe(v));
                }
              }
              if (name == "gmm") {
                ForEach(v, path, {"max_iterations", "tolerance", "variance_floor"},
                        [&](const std::string& n, const YAML::Node& x, const std::string& p) {
                          if (n == "max_iterations") o.gmm.max_iterations = Integer(x, p);
                          if (n == "tolerance") o.gmm.tolerance = Number(x, p);
                          if (n == "variance_floor") o.gmm.variance_floor = Number(x, p);
                        });
              }
            });
  }
  void ReadModifier(const YAML::Node& node, const std::string& prefix, ModifierOptions& o) const {
    ForEach(node, prefix, {"margin_m", "max_opening_m", "fixed_width_m", "skip_too_wide"},
            [&](const std::string& name, const YAML::Node& v, const std::string& path) {
              if (name == "skip_too_wide") o.skip_too_wide = Bool(v, path);
              if (name == "margin_m") o.margin_m = Number(v, path);
              if (name == "max_opening_m") o.max_opening_m = Number(v, path);
              if (name == "fixed_width_m") o.fixed_width_m = Number(v, path);
            });
  }

  const std::string& source_;
};

// A double as YAML reads it back exactly: the shortest round-trip text, or .inf/.nan.
std::string YamlNumber(double value) {
  if (std::isnan(value)) return ".nan";
  if (std::isinf(value)) return value > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, r.ptr);
}

}  // namespace

PlannerOptions ParsePlannerConfig(const std::string& yaml_text, const std::string& source,
                                  const PlannerOptions& base) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    std::ostringstream os;
    os << source;
    if (!e.mark.is_null()) os << ":" << e.mark.line + 1 << ":" << e.mark.column + 1;
    os << ": invalid YAML: " << e.msg;
    throw std::invalid_argument(os.str());
  }
  PlannerOptions options = base;
  if (root.IsNull()) {
    // An empty document (or only comments) keeps every default.
  } else {
    ConfigReader(source).Read(root, options);
  }
  try {
    options.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
  return options;
}

PlannerOptions LoadPlannerConfig(const std::string& path, const PlannerOptions& base) {
  // An empty file is an empty YAML document (every default), not an error.
  std::error_code ec;
  const bool empty = std::filesystem::is_regular_file(path, ec) &&
                     std::filesystem::file_size(path, ec) == 0 && !ec;
  const std::string text = empty ? std::string() : ReadFileBytes(path, std::size_t{1} << 20);
  return ParsePlannerConfig(text, path, base);
}

std::string ToYaml(const PlannerOptions& o) {
  std::ostringstream os;
  os << "# DBP planner options. Units are in the key names (_m metres, _px pixels).\n"
     << "method: " << ToString(o.method) << "  # dbp | dbp+ | pca | random | ann\n"
     << "seed: " << o.seed << "  # seed of the random baseline\n"
     << "grasps_per_cluster: " << o.grasps_per_cluster << "  # >= 1\n"
     << "filter:\n"
     << "  keep_fraction: " << YamlNumber(o.filter.keep_fraction)
     << "  # p, share of the valid pixels kept, (0, 1]\n"
     << "  background_tolerance_m: " << YamlNumber(o.filter.background_tolerance_m) << "  # > 0\n"
     << "dbscan:\n"
     << "  eps_px: " << YamlNumber(o.dbscan.eps_px) << "  # (0, 100]\n"
     << "  min_samples: " << o.dbscan.min_samples << "  # >= 1\n"
     << "regions:\n"
     << "  top_band_m: " << YamlNumber(o.regions.top_band_m)
     << "  # keep each cluster's top this deep and re-cluster, 0 (off) or (0, 1]\n"
     << "candidates:\n"
     << "  num_angles: " << o.candidates.num_angles << "  # n, 1..3600\n"
     << "ddi:\n"
     << "  window: " << o.ddi.window << "  # m, odd, 3..31\n"
     << "evaluator:\n"
     << "  max_opening_m: " << YamlNumber(o.evaluator.max_opening_m) << "  # > 0\n"
     << "  c_px: " << YamlNumber(o.evaluator.c_px) << "  # c of eq. 4, > 0\n"
     << "  c_fraction: " << YamlNumber(o.evaluator.c_fraction)
     << "  # c = c_fraction * x_l instead, 0 (off) or (0, 1]\n"
     << "  sample_step_px: " << YamlNumber(o.evaluator.sample_step_px) << "  # (0, 10]\n"
     << "  gmm_mode: " << GmmModeName(o.evaluator.gmm_mode) << "  # points2d | weighted1d\n"
     << "  gmm:\n"
     << "    max_iterations: " << o.evaluator.gmm.max_iterations << "  # >= 1\n"
     << "    tolerance: " << YamlNumber(o.evaluator.gmm.tolerance) << "  # >= 0\n"
     << "    variance_floor: " << YamlNumber(o.evaluator.gmm.variance_floor) << "  # > 0\n"
     << "modifier:\n"
     << "  margin_m: " << YamlNumber(o.modifier.margin_m) << "  # >= 0\n"
     << "  max_opening_m: " << YamlNumber(o.modifier.max_opening_m) << "  # > 0\n"
     << "  fixed_width_m: " << YamlNumber(o.modifier.fixed_width_m)
     << "  # 0 = fitted width, else (0, max_opening_m]\n"
     << "  skip_too_wide: " << (o.modifier.skip_too_wide ? "true" : "false")
     << "  # DBP: skip candidates whose cluster is wider than the opening\n"
     << "reach:\n"
     << "  k: " << YamlNumber(o.reach.k) << "  # k of eq. 6, [0, 10]\n"
     << "  min_grip_depth_m: " << YamlNumber(o.reach.min_grip_depth_m)
     << "  # fingers at least this far below the top, [0, 1]; 0 = eq. 6 alone\n"
     << "  max_grip_depth_m: " << YamlNumber(o.reach.max_grip_depth_m)
     << "  # fingers at most this far below the top, 0 (off) or [min_grip_depth_m, 1]\n"
     << "footprint:  # dbp+ only: the gripper (defaults: the 2F-85 of robots/)\n"
     << "  stroke_m: " << YamlNumber(o.footprint.stroke_m) << "  # largest opening, (0, 1]\n"
     << "  finger_width_m: " << YamlNumber(o.footprint.finger_width_m)
     << "  # pad width across the closing axis\n"
     << "  finger_thickness_m: " << YamlNumber(o.footprint.finger_thickness_m)
     << "  # along the closing axis, (0, stroke_m)\n"
     << "  finger_length_m: " << YamlNumber(o.footprint.finger_length_m) << "  # below the palm\n"
     << "  palm_length_m: " << YamlNumber(o.footprint.palm_length_m)
     << "  # along the closing axis, >= stroke_m + 2 finger_thickness_m\n"
     << "  palm_width_m: " << YamlNumber(o.footprint.palm_width_m)
     << "  # across the closing axis, >= finger_width_m\n"
     << "  finger_clearance_m: " << YamlNumber(o.footprint.finger_clearance_m)
     << "  # surfaces under a finger this far below the tips, [0, 0.1]\n"
     << "  palm_clearance_m: " << YamlNumber(o.footprint.palm_clearance_m)
     << "  # surfaces under the palm this far below it, [0, 0.1]\n"
     << "  rim_depth_m: " << YamlNumber(o.footprint.rim_depth_m)
     << "  # depth given to pixels without a reading or outside the workspace, 0 = estimate\n"
     << "  hole_reach_px: " << o.footprint.hole_reach_px
     << "  # a missing pixel this near readings takes the deepest of them, 0..16, 0 = off\n"
     << "dbp_plus:  # dbp+ only: candidates, reach and ranking\n"
     << "  top_radius_m: " << YamlNumber(o.plus.top_radius_m) << "  # one top per disc, (0, 1]\n"
     << "  max_tops: " << o.plus.max_tops << "  # tops per cluster besides the centroid, 0..64\n"
     << "  max_scene_tops: " << o.plus.max_scene_tops << "  # tops outside every cluster, 0..256\n"
     << "  offset_m: " << YamlNumber(o.plus.offset_m)
     << "  # centre offsets across the closing line, 0 (off) or (0, 0.1]\n"
     << "  edge_drop_m: " << YamlNumber(o.plus.edge_drop_m)
     << "  # an object's edge: this far below its top, (0, 1]\n"
     << "  min_extent_m: " << YamlNumber(o.plus.min_extent_m)
     << "  # narrowest object grasped, [0, 1]\n"
     << "  min_grip_m: " << YamlNumber(o.plus.min_grip_m)
     << "  # tips at least this far below the top, (0, 1]\n"
     << "  grip_to_outline: " << (o.plus.grip_to_outline ? "true" : "false")
     << "  # tips down to the object's outline too\n"
     << "  widen_to_edges: " << (o.plus.widen_to_edges ? "true" : "false")
     << "  # pads open past the object's edges over their width\n"
     << "  max_clusters: " << o.plus.max_clusters << "  # clusters with a clear grasp, >= 1\n"
     << "  max_evaluated: " << o.plus.max_evaluated << "  # costs computed per cluster, >= 1\n"
     << "  grip_weight: " << YamlNumber(o.plus.grip_weight) << "  # [0, 10]\n"
     << "  cost_weight_m: " << YamlNumber(o.plus.cost_weight_m) << "  # [0, 1]\n"
     << "  cost_cap: " << YamlNumber(o.plus.cost_cap) << "  # (0, 1e6]\n"
     << "  max_edge_slant_deg: " << YamlNumber(o.plus.max_edge_slant_deg)
     << "  # edges facing the pads, [0, 90], 90: off\n"
     << "  max_off_centre: " << YamlNumber(o.plus.max_off_centre)
     << "  # closing line off the object's middle, [0, 1], 1: off\n"
     << "  best_effort: " << (o.plus.best_effort ? "true" : "false")
     << "  # an oblique or off-centre grasp when nothing else clears\n";
  return os.str();
}

}  // namespace dbp
