#include "dbp/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>

#include "dbp/baselines.h"
#include "dbp/check.h"
#include "candidates_internal.h"
#include "ann_internal.h"
#include "dbp_plus_internal.h"

namespace dbp {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

PlanResult NoGrasp(PlanResult result, const std::string& why) {
  result.status = PlanStatus::kNoGrasp;
  result.message = why;
  result.grasps.clear();
  return result;
}

// Regions ordered closest to the camera first (lowest median depth), then by id.
std::vector<int> RegionsByDepth(const std::vector<Region>& regions) {
  std::vector<int> order(regions.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (regions[a].median_depth_m != regions[b].median_depth_m) {
      return regions[a].median_depth_m < regions[b].median_depth_m;
    }
    return regions[a].id < regions[b].id;
  });
  return order;
}

// The input itself when no reading is beyond kMaxDepthM (the usual case: one pass, no copy), else
// a copy with those readings set to 0.
cv::Mat WithoutFarReadings(const cv::Mat& depth_m) {
  const auto far = [](float d) { return d > static_cast<float>(kMaxDepthM) && std::isfinite(d); };
  // The same test without short-circuit and with an integer flag, so that the scan vectorises.
  constexpr float kFar = static_cast<float>(kMaxDepthM);
  constexpr float kInf = std::numeric_limits<float>::infinity();
  unsigned any = 0;
  for (int v = 0; v < depth_m.rows && any == 0; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      any |= static_cast<unsigned>((row[u] > kFar) & (row[u] < kInf));
    }
  }
  if (!any) return depth_m;
  cv::Mat out = depth_m.clone();
  for (int v = 0; v < out.rows; ++v) {
    float* row = out.ptr<float>(v);
    for (int u = 0; u < out.cols; ++u) {
      if (far(row[u])) row[u] = 0.0f;
    }
  }
  return out;
}

}  // namespace

namespace internal {

Eigen::Matrix3d GraspRotation(double angle_deg) {
  const double a = angle_deg * M_PI / 180.0;
  const Eigen::Vector3d x(std::cos(a), std::sin(a), 0.0);
  const Eigen::Vector3d z(0.0, 0.0, 1.0);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  return r;
}

}  // namespace internal

const char* ToString(Method method) {
  switch (method) {
    case Method::kDbp: return "dbp";
    case Method::kPca: return "pca";
    case Method::kRandom: return "random";
    case Method::kDbpPlus: return "dbp+";
    case Method::kAnn: return "ann";
  }
  return "unknown";
}

Method ParseMethod(const std::string& text, const std::string& field) {
  if (text == "dbp") return Method::kDbp;
  if (text == "pca") return Method::kPca;
  if (text == "random") return Method::kRandom;
  if (text == "dbp+") return Method::kDbpPlus;
  if (text == "ann") return Method::kAnn;
  if (text == "oracle") {
    throw std::invalid_argument(field + ": 'oracle' reads the simulated world's ground truth and "
                                "runs only in dbp-sim (run or trial --method oracle); a depth "
                                "image alone has no world");
  }
  throw std::invalid_argument(field + " must be one of dbp, dbp+, pca, random, ann, got '" + text + "'");
}

const char* ToString(PlanStatus status) {
  switch (status) {
    case PlanStatus::kOk: return "ok";
    case PlanStatus::kNoGrasp: return "no_grasp";
  }
  return "unknown";
}

void PlannerOptions::Validate() const {
  if (grasps_per_cluster < 1) {
    throw std::invalid_argument("grasps_per_cluster must be >= 1, got " +
                                std::to_string(grasps_per_cluster));
  }
  filter.Validate();
  dbscan.Validate();
  regions.Validate();
  candidates.Validate();
  ddi.Validate();
  evaluator.Validate();
  modifier.Validate();
  reach.Validate();
  footprint.Validate();
  plus.Validate();
  ann.Validate();
}

bool InAvoidPlace(const std::vector<AvoidPlace>& avoid, const Eigen::Vector3d& p_CG) {
  for (const AvoidPlace& a : avoid) {
    const double dx = p_CG.x() - a.p_C.x(), dy = p_CG.y() - a.p_C.y();
    if (dx * dx + dy * dy < a.radius_m * a.radius_m) return true;
  }
  return false;
}

void ValidateAvoidPlaces(const std::vector<AvoidPlace>& avoid) {
  for (std::size_t i = 0; i < avoid.size(); ++i) {
    const std::string field = "avoid[" + std::to_string(i) + "]";
    if (!avoid[i].p_C.allFinite()) {
      std::ostringstream os;
      os << field << ".p_C must be finite, got [" << avoid[i].p_C.transpose() << "]";
      throw std::invalid_argument(os.str());
    }
    const double r = avoid[i].radius_m;
    if (!(r > 0.0 && r <= 1.0)) {
      std::ostringstream os;
      os << field << ".radius_m must be in (0, 1] m, got " << r;
      throw std::invalid_argument(os.str());
    }
  }
}

Eigen::Vector3d BackProject(const Intrinsics& k, cv::Point2d uv, double z_m) {
  return {(uv.x - k.cx) / k.fx * z_m, (uv.y - k.cy) / k.fy * z_m, z_m};
}

PlanResult Plan(const PlanInput& input, const PlannerOptions& options) {
  const auto t_total = Clock::now();
  ValidateDepthImage(input.depth_m, "depth");
  input.intrinsics.Validate();
  const int width = input.depth_m.cols, height = input.depth_m.rows;
  if ((input.intrinsics.width != 0 && input.intrinsics.width != width) ||
      (input.intrinsics.height != 0 && input.intrinsics.height != height)) {
    std::ostringstream os;
    os << "depth image is " << width << "x" << height << " but the intrinsics are for "
       << input.intrinsics.width << "x" << input.intrinsics.height;
    throw std::invalid_argument(os.str());
  }
  input.workspace.Validate(width, height);
  ValidateAvoidPlaces(input.avoid);
  options.Validate();
  // Readings beyond kMaxDepthM are sensor garbage, not distances; they count as no reading.
  const cv::Mat depth_m = WithoutFarReadings(input.depth_m);

  PlanResult result;
  if (options.method == Method::kAnn) {
    internal::PlanAnn(depth_m, input, options, result);
    result.timing_ms["total"] = MsSince(t_total);
    return result;
  }
  PlanDiagnostics& diag = result.diagnostics;

  auto t = Clock::now();
  diag.kept = FilterDepth(depth_m, input.workspace, options.filter, input.background_m);
  result.timing_ms["filter"] = MsSince(t);
  if (diag.kept.pixels.empty()) {
    result.timing_ms["total"] = MsSince(t_total);
    return NoGrasp(std::move(result), diag.kept.num_valid == 0
                                          ? "no valid depth reading inside the workspace"
                                          : "the depth filter kept no pixel");
  }

  t = Clock::now();
  diag.clusters = Cluster(diag.kept.pixels, width, height, options.dbscan);
  if (options.regions.top_band_m > 0.0 && diag.clusters.num_clusters > 0) {
    // Each cluster becomes the top band of its object (RegionOptions): grow, cluster, cut,
    // cluster.
    const double band = options.regions.top_band_m;
    diag.kept = internal::GrowClusterTopsOfImage(diag.kept, diag.clusters, depth_m, input.workspace,
                                                 input.background_m,
                                                 options.filter.background_tolerance_m, band);
    diag.clusters = Cluster(diag.kept.pixels, width, height, options.dbscan);
    diag.kept = KeepClusterTops(diag.kept, diag.clusters, band);
    diag.clusters = Cluster(diag.kept.pixels, width, height, options.dbscan);
  }
  result.timing_ms["dbscan"] = MsSince(t);

  t = Clock::now();
  // DescribeRegions and LabelImage, checking the pair once.
  diag.regions = internal::DescribeRegionsAndLabel(diag.kept, diag.clusters, diag.labels);
  result.timing_ms["regions"] = MsSince(t);
  if (diag.regions.empty()) {
    std::ostringstream os;
    os << "DBSCAN found no cluster among the " << diag.kept.pixels.size()
       << " kept pixels (dbscan.eps_px = " << options.dbscan.eps_px
       << ", dbscan.min_samples = " << options.dbscan.min_samples << ")";
    result.timing_ms["total"] = MsSince(t_total);
    return NoGrasp(std::move(result), os.str());
  }

  // The chosen (region index, angle, candidate) triples, best first.
  struct Choice {
    int region_index;
    int angle_index;
    double angle_deg;
    double score;
    CostTerms terms;
  };
  std::vector<Choice> choices;
  const double fx = input.intrinsics.fx;
  // Failure memory: a grasp whose point lies in a place to avoid is never chosen.
  int num_avoided = 0;
  const auto avoided = [&](const Region& region, const ModifiedGrasp& m) {
    if (input.avoid.empty()) return false;
    const Eigen::Vector3d p =
        BackProject(input.intrinsics, m.center_px, ReachDepth(region, options.reach));
    const bool in = InAvoidPlace(input.avoid, p);
    num_avoided += in;
    return in;
  };

  // Clusters whose opening would span more than kMaxOpeningPx are out of reach (planner.h).
  // The product is formed in double and compared so that an overflow to +inf is out of reach too.
  const double opening_m =
      std::max(options.evaluator.max_opening_m, options.modifier.max_opening_m);
  std::vector<char> reachable(diag.regions.size(), 0);
  int num_reachable = 0;
  double closest_m = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < diag.regions.size(); ++i) {
    const double depth_m = diag.regions[i].median_depth_m;
    reachable[i] = fx * opening_m / depth_m <= kMaxOpeningPx;
    num_reachable += reachable[i];
    closest_m = std::min(closest_m, depth_m);
  }
  if (num_reachable == 0) {
    std::ostringstream os;
    os << "all " << diag.regions.size()
       << " clusters are out of reach: at the closest median depth " << closest_m
       << " m the maximum opening of " << opening_m << " m would span "
       << fx * opening_m / closest_m << " px (intrinsics.fx = " << fx
       << "), more than the limit of " << kMaxOpeningPx
       << " px; check the depth scale and the focal length";
    result.timing_ms["total"] = MsSince(t_total);
    return NoGrasp(std::move(result), os.str());
  }

  if (options.method == Method::kDbpPlus) {
    internal::PlanDbpPlus(depth_m, input, options, reachable, result);
    result.timing_ms["total"] = MsSince(t_total);
    return result;
  }

  if (options.method == Method::kDbp) {
    t = Clock::now();
    std::vector<Candidate> candidates = GenerateCandidates(diag.regions, options.candidates);
    candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                    [&](const Candidate& c) { return !reachable[c.region_index]; }),
                     candidates.end());
    result.timing_ms["candidates"] = MsSince(t);

    t = Clock::now();
    diag.ddi_m = ComputeDdi(depth_m, options.ddi);
    result.timing_ms["ddi"] = MsSince(t);

    t = Clock::now();
    diag.candidates = EvaluateCandidates(diag.ddi_m, diag.regions, candidates, fx, options.evaluator);
    std::vector<int> order(diag.candidates.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      return BetterCandidate(diag.candidates[a], diag.candidates[b], diag.regions);
    });
    std::vector<int> taken(diag.regions.size(), 0);
    std::vector<Choice> too_wide;  // modifier.skip_too_wide: the skipped ones, best first
    for (int i : order) {
      const ScoredCandidate& s = diag.candidates[i];
      if (!std::isfinite(s.terms.e)) break;  // sorted: every later one is infinite too
      int& n = taken[s.candidate.region_index];
      if (n >= options.grasps_per_cluster) continue;
      const Choice choice{s.candidate.region_index, s.candidate.angle_index,
                          s.candidate.angle_deg, s.terms.e, s.terms};
      if (options.modifier.skip_too_wide || !input.avoid.empty()) {
        const Region& region = diag.regions[s.candidate.region_index];
        const ModifiedGrasp m = ModifyGrasp(diag.labels, region, region.centroid_px,
                                            s.candidate.angle_deg, fx, options.modifier);
        if (avoided(region, m)) continue;
        if (options.modifier.skip_too_wide && m.clamped) {
          too_wide.push_back(choice);
          continue;
        }
      }
      ++n;
      choices.push_back(choice);
    }
    if (choices.empty() && !too_wide.empty()) {
      // Every finite candidate is too wide: the paper's clamped grasps, best per cluster.
      for (const Choice& c : too_wide) {
        int& n = taken[c.region_index];
        if (n >= options.grasps_per_cluster) continue;
        ++n;
        choices.push_back(c);
      }
    }
    result.timing_ms["evaluate"] = MsSince(t);
    if (choices.empty() && num_avoided > 0) {
      std::ostringstream os;
      os << "every finite-cost grasp of the " << diag.regions.size() << " clusters lies in one of the "
         << input.avoid.size() << " places to avoid (" << num_avoided << " skipped)";
      result.timing_ms["total"] = MsSince(t_total);
      return NoGrasp(std::move(result), os.str());
    }
    if (choices.empty()) {
      std::ostringstream os;
      os << "all " << diag.candidates.size() << " candidates of the " << diag.regions.size()
         << " clusters have an infinite cost (no depth step around them, d_h = 0, or the space "
            "between G1 and G3 is not within (0, x_l])";
      result.timing_ms["total"] = MsSince(t_total);
      return NoGrasp(std::move(result), os.str());
    }
  } else {
    // Baselines: one grasp per region, closest region first, same positions as DBP.
    t = Clock::now();
    std::mt19937_64 rng(options.seed);
    for (int r : RegionsByDepth(diag.regions)) {
      if (!reachable[r]) continue;
      const double angle = options.method == Method::kPca ? PcaAngleDeg(diag.kept, diag.regions[r])
                                                          : RandomAngleDeg(rng);
      const Region& region = diag.regions[r];
      if (!input.avoid.empty() &&
          avoided(region, ModifyGrasp(diag.labels, region, region.centroid_px, angle, fx,
                                      options.modifier))) {
        continue;
      }
      choices.push_back({r, -1, angle, region.median_depth_m, CostTerms()});
    }
    result.timing_ms["angles"] = MsSince(t);
    if (choices.empty()) {
      std::ostringstream os;
      os << "every grasp of the " << diag.regions.size() << " clusters lies in one of the "
         << input.avoid.size() << " places to avoid";
      result.timing_ms["total"] = MsSince(t_total);
      return NoGrasp(std::move(result), os.str());
    }
  }

  t = Clock::now();
  for (const Choice& c : choices) {
    const Region& region = diag.regions[c.region_index];
    const ModifiedGrasp m =
        ModifyGrasp(diag.labels, region, region.centroid_px, c.angle_deg, fx, options.modifier);
    Grasp g;
    g.cluster_id = region.id;
    g.angle_index = c.angle_index;
    g.center_px = m.center_px;
    g.angle_deg = c.angle_deg;
    g.width_px = m.width_px;
    g.width_m = m.width_m;
    g.reach_depth_m = ReachDepth(region, options.reach);
    g.p_CG = BackProject(input.intrinsics, g.center_px, g.reach_depth_m);
    g.R_CG = internal::GraspRotation(c.angle_deg);
    g.score = c.score;
    g.terms = c.terms;
    DBP_CHECK(g.p_CG.allFinite() && std::isfinite(g.width_m));
    result.grasps.push_back(g);
  }
  result.timing_ms["refine"] = MsSince(t);

  result.status = PlanStatus::kOk;
  result.timing_ms["total"] = MsSince(t_total);
  return result;
}

}  // namespace dbp
