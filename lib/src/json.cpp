#include "dbp/json.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace dbp {
namespace {

using nlohmann::json;

json Num(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

json Array(const double* values, int n) {
  json a = json::array();
  for (int i = 0; i < n; ++i) a.push_back(Num(values[i]));
  return a;
}

json TermsToJson(const CostTerms& t) {
  json j;
  j["d_p"] = Num(t.d_p);
  j["d_h"] = Num(t.d_h);
  j["w_c"] = Num(t.w_c);
  j["x_d"] = Num(t.x_d);
  j["e"] = Num(t.e);
  j["p"] = Array(t.p, 3);
  j["h_m"] = Array(t.h, 3);
  j["x_px"] = Array(t.x, 3);
  j["num_samples"] = t.num_samples;
  j["gmm_iterations"] = t.gmm_iterations;
  j["gmm_converged"] = t.gmm_converged;
  return j;
}

// --- Reading: every accessor names the field's path and what was expected in its message, and
// records it rather than throwing, so that a checker can list every problem of a document at
// once. ---

// Whether `j` nests more than `limit` levels, found without recursion.
bool NestsDeeperThan(const json& j, int limit) {
  std::vector<std::pair<const json*, int>> stack = {{&j, 0}};
  while (!stack.empty()) {
    const auto [node, depth] = stack.back();
    stack.pop_back();
    if (depth > limit) return true;
    if (node->is_structured()) {
      for (const json& child : *node) stack.emplace_back(&child, depth + 1);
    }
  }
  return false;
}

// The value for a message, at most 60 characters. A deeply nested value is only named: dump()
// recurses and would overflow the stack on a document nested 10^5 deep. Invalid UTF-8 in a
// string (possible in a document built in memory) is replaced rather than thrown about.
std::string Shown(const json& j) {
  if (j.is_structured() && NestsDeeperThan(j, 8)) {
    return std::string("a deeply nested ") + j.type_name();
  }
  std::string s = j.dump(-1, ' ', false, json::error_handler_t::replace);
  return s.size() > 60 ? s.substr(0, 57) + "..." : s;
}

const json* Find(const json& object, const std::string& key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

std::string Join(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

// Problems found so far, each "path: what" (at most kMaxPlanJsonProblems are kept).
class Reader {
 public:
  explicit Reader(std::vector<std::string>* problems) : problems_(problems) {}

  void Problem(const std::string& path, const std::string& what) {
    if (problems_->size() < kMaxPlanJsonProblems) {
      problems_->push_back(path + ": " + what);
    } else if (problems_->size() == kMaxPlanJsonProblems) {
      problems_->push_back("(further problems not listed)");
    }
  }

  // The value of `key`, or a "missing (expected ...)" problem and nullptr.
  const json* Require(const json& object, const std::string& key, const std::string& path,
                      const char* expected) {
    const json* j = Find(object, key);
    if (j == nullptr) Problem(path, std::string("missing (expected ") + expected + ")");
    return j;
  }

  bool Object(const json& j, const std::string& path) {
    if (j.is_object()) return true;
    Problem(path.empty() ? "(document)" : path, "expected an object, got " + Shown(j));
    return false;
  }

  // A finite number; when `nullable`, a null reads as `null_value` (a non-finite number written
  // as null).
  bool Number(const json& j, const std::string& path, double* out, bool nullable = false,
              double null_value = std::numeric_limits<double>::quiet_NaN()) {
    if (j.is_null() && nullable) {
      *out = null_value;
      return true;
    }
    if (!j.is_number()) {
      Problem(path, "expected a number, got " + Shown(j));
      return false;
    }
    const double value = j.get<double>();
    if (!std::isfinite(value)) {
      Problem(path, "expected a finite number, got " + Shown(j));
      return false;
    }
    *out = value;
    return true;
  }

  bool Integer(const json& j, const std::string& path, int* out) {
    if (!j.is_number_integer()) {
      Problem(path, "expected an integer, got " + Shown(j));
      return false;
    }
    constexpr int64_t kMin = std::numeric_limits<int>::min();
    constexpr int64_t kMax = std::numeric_limits<int>::max();
    const bool in_range = j.is_number_unsigned()
                              ? j.get<uint64_t>() <= static_cast<uint64_t>(kMax)
                              : j.get<int64_t>() >= kMin && j.get<int64_t>() <= kMax;
    if (!in_range) {
      Problem(path, "integer out of range, got " + Shown(j));
      return false;
    }
    *out = j.get<int>();
    return true;
  }

  bool Numbers(const json& j, const std::string& path, int n, double* out,
               bool nullable = false) {
    if (!j.is_array() || static_cast<int>(j.size()) != n) {
      Problem(path, "expected an array of " + std::to_string(n) + " numbers, got " + Shown(j));
      return false;
    }
    bool ok = true;
    for (int i = 0; i < n; ++i) {
      ok &= Number(j[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]", &out[i],
                   nullable);
    }
    return ok;
  }

  CostTerms Terms(const json& j, const std::string& path) {
    CostTerms t;
    if (!Object(j, path)) return t;
    constexpr double kInf = std::numeric_limits<double>::infinity();
    if (const json* v = Find(j, "d_p")) Number(*v, Join(path, "d_p"), &t.d_p, true);
    if (const json* v = Find(j, "d_h")) Number(*v, Join(path, "d_h"), &t.d_h, true);
    if (const json* v = Find(j, "w_c")) Number(*v, Join(path, "w_c"), &t.w_c, true, kInf);
    if (const json* v = Find(j, "x_d")) Number(*v, Join(path, "x_d"), &t.x_d, true);
    if (const json* v = Find(j, "e")) Number(*v, Join(path, "e"), &t.e, true, kInf);
    if (const json* v = Find(j, "p")) Numbers(*v, Join(path, "p"), 3, t.p, true);
    if (const json* v = Find(j, "h_m")) Numbers(*v, Join(path, "h_m"), 3, t.h, true);
    if (const json* v = Find(j, "x_px")) Numbers(*v, Join(path, "x_px"), 3, t.x, true);
    if (const json* v = Find(j, "num_samples")) {
      Integer(*v, Join(path, "num_samples"), &t.num_samples);
    }
    if (const json* v = Find(j, "gmm_iterations")) {
      Integer(*v, Join(path, "gmm_iterations"), &t.gmm_iterations);
    }
    if (const json* v = Find(j, "gmm_converged")) {
      if (v->is_boolean()) {
        t.gmm_converged = v->get<bool>();
      } else {
        Problem(Join(path, "gmm_converged"), "expected true or false, got " + Shown(*v));
      }
    }
    return t;
  }

  Grasp ReadGrasp(const json& j, const std::string& path) {
    Grasp g;
    g.cluster_id = -1;
    g.score = std::numeric_limits<double>::infinity();
    if (!Object(j, path)) return g;
    auto required = [&](const char* key, const char* expected) {
      return Require(j, key, Join(path, key), expected);
    };
    if (const json* v = Find(j, "cluster_id")) Integer(*v, Join(path, "cluster_id"), &g.cluster_id);
    if (const json* v = Find(j, "angle_index")) {
      Integer(*v, Join(path, "angle_index"), &g.angle_index);
    }
    double c[2];
    if (const json* v = required("center_px", "[u, v] in pixels")) {
      if (Numbers(*v, Join(path, "center_px"), 2, c)) g.center_px = {c[0], c[1]};
    }
    if (const json* v = required("angle_deg", "a number of degrees")) {
      Number(*v, Join(path, "angle_deg"), &g.angle_deg);
    }
    if (const json* v = required("width_px", "a number of pixels")) {
      Number(*v, Join(path, "width_px"), &g.width_px);
    }
    if (const json* v = required("width_m", "a number of metres")) {
      Number(*v, Join(path, "width_m"), &g.width_m);
    }
    if (const json* v = required("reach_depth_m", "a number of metres")) {
      Number(*v, Join(path, "reach_depth_m"), &g.reach_depth_m);
    }
    double p[3];
    if (const json* v = required("position_m", "[x, y, z] in metres, camera frame")) {
      if (Numbers(*v, Join(path, "position_m"), 3, p)) g.p_CG = Eigen::Vector3d(p[0], p[1], p[2]);
    }
    const std::string rpath = Join(path, "rotation");
    if (const json* r = required("rotation", "R_CG as 3 rows of 3 numbers")) {
      ReadRotation(*r, rpath, &g.R_CG);
    }
    if (const json* v = Find(j, "score")) {
      Number(*v, Join(path, "score"), &g.score, true, std::numeric_limits<double>::infinity());
    }
    if (const json* v = Find(j, "terms")) g.terms = Terms(*v, Join(path, "terms"));
    return g;
  }

 private:
  void ReadRotation(const json& r, const std::string& rpath, Eigen::Matrix3d* out) {
    if (!r.is_array() || r.size() != 3) {
      Problem(rpath, "expected 3 rows of 3 numbers, got " + Shown(r));
      return;
    }
    Eigen::Matrix3d R;
    bool ok = true;
    for (int row = 0; row < 3; ++row) {
      double values[3];
      if (!Numbers(r[static_cast<std::size_t>(row)], rpath + "[" + std::to_string(row) + "]", 3,
                   values)) {
        ok = false;
        continue;
      }
      for (int col = 0; col < 3; ++col) R(row, col) = values[col];
    }
    if (!ok) return;
    const double orthogonality =
        (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (!(orthogonality <= 1e-6) || !(R.determinant() > 0.0)) {
      Problem(rpath, "not a rotation matrix (|R^T R - I| = " + std::to_string(orthogonality) +
                         ", det = " + std::to_string(R.determinant()) +
                         "; expected orthonormal within 1e-6 with det +1)");
      return;
    }
    *out = R;
  }

  std::vector<std::string>* problems_;
};

}  // namespace

nlohmann::json ToJson(const PlanResult& result, Method method) {
  const PlanDiagnostics& d = result.diagnostics;
  json doc;
  doc["status"] = result.status == PlanStatus::kOk ? "ok" : "no_grasp";
  doc["message"] = result.message;
  doc["method"] = ToString(method);
  json timing = json::object();
  for (const auto& [stage, ms] : result.timing_ms) timing[stage] = Num(ms);
  doc["timing_ms"] = timing;
  int width = d.kept.width, height = d.kept.height;
  if ((width == 0 || height == 0) && !d.labels.empty()) {
    width = d.labels.cols;
    height = d.labels.rows;
  }
  doc["image"] = {{"width", width}, {"height", height}};
  doc["counts"] = {{"valid", d.kept.num_valid},
                   {"kept", d.kept.pixels.size()},
                   {"clusters", d.clusters.num_clusters},
                   {"noise", d.clusters.num_noise},
                   {"candidates", d.candidates.size()}};
  json grasps = json::array();
  for (std::size_t i = 0; i < result.grasps.size(); ++i) {
    const Grasp& g = result.grasps[i];
    json j;
    j["rank"] = i;
    j["cluster_id"] = g.cluster_id;
    j["angle_index"] = g.angle_index;
    j["center_px"] = {Num(g.center_px.x), Num(g.center_px.y)};
    j["angle_deg"] = Num(g.angle_deg);
    j["width_px"] = Num(g.width_px);
    j["width_m"] = Num(g.width_m);
    j["reach_depth_m"] = Num(g.reach_depth_m);
    j["position_m"] = {Num(g.p_CG.x()), Num(g.p_CG.y()), Num(g.p_CG.z())};
    json rotation = json::array();
    for (int row = 0; row < 3; ++row) {
      rotation.push_back({Num(g.R_CG(row, 0)), Num(g.R_CG(row, 1)), Num(g.R_CG(row, 2))});
    }
    j["rotation"] = rotation;
    j["score"] = Num(g.score);
    j["terms"] = TermsToJson(g.terms);
    grasps.push_back(j);
  }
  doc["grasps"] = grasps;
  return doc;
}

PlanResult PlanResultFromJson(const nlohmann::json& document,
                              std::vector<std::string>* problems) {
  Reader reader(problems);
  PlanResult result;
  if (!reader.Object(document, "")) return result;
  if (const json* status = reader.Require(document, "status", "status", "\"ok\" or \"no_grasp\"")) {
    if (*status == "ok") {
      result.status = PlanStatus::kOk;
    } else if (*status == "no_grasp") {
      result.status = PlanStatus::kNoGrasp;
    } else {
      reader.Problem("status", "expected \"ok\" or \"no_grasp\", got " + Shown(*status));
    }
  }
  if (const json* message = Find(document, "message")) {
    if (message->is_string()) {
      result.message = message->get<std::string>();
    } else {
      reader.Problem("message", "expected a string, got " + Shown(*message));
    }
  }
  if (const json* timing = Find(document, "timing_ms")) {
    if (reader.Object(*timing, "timing_ms")) {
      for (const auto& item : timing->items()) {
        double ms = 0.0;
        if (reader.Number(item.value(), "timing_ms." + item.key(), &ms, true)) {
          result.timing_ms[item.key()] = ms;
        }
      }
    }
  }
  if (const json* grasps = reader.Require(document, "grasps", "grasps",
                                          "an array of grasps, best first; [] for none")) {
    if (!grasps->is_array()) {
      reader.Problem("grasps", "expected an array, got " + Shown(*grasps));
    } else {
      for (std::size_t i = 0; i < grasps->size(); ++i) {
        result.grasps.push_back(
            reader.ReadGrasp((*grasps)[i], "grasps[" + std::to_string(i) + "]"));
      }
    }
  }
  return result;
}

PlanResult PlanResultFromJson(const nlohmann::json& document) {
  std::vector<std::string> problems;
  PlanResult result = PlanResultFromJson(document, &problems);
  if (!problems.empty()) throw std::invalid_argument(problems.front());
  return result;
}

}  // namespace dbp
