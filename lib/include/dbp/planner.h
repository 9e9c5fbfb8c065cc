// The whole DBP planner: depth image -> ranked top-down two-finger grasps.
//
//   FilterDepth -> Cluster [-> KeepClusterTops -> Cluster] -> DescribeRegions/GenerateCandidates -> ComputeDdi ->
//   EvaluateCandidates -> ModifyGrasp -> ReachDepth
//
// Frames: the camera frame C (OpenCV: x right, y down, z forward). A grasp approaches along +z_C
// and closes along an axis in the image plane.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "dbp/ann.h"
#include "dbp/candidates.h"
#include "dbp/ddi.h"
#include "dbp/dbp_plus.h"
#include "dbp/dbscan.h"
#include "dbp/evaluate.h"
#include "dbp/filter.h"
#include "dbp/footprint.h"
#include "dbp/refine.h"
#include "dbp/types.h"

namespace dbp {

/// kDbpPlus is DBP+ (dbp_plus.h), a planner of its own beside the paper's DBP; kAnn is the
/// paper's ANN baseline (ann.h), which needs a build with DBP_BUILD_ANN and a model.
enum class Method { kDbp, kPca, kRandom, kDbpPlus, kAnn };
/// "dbp", "pca", "random", "dbp+" or "ann".
const char* ToString(Method method);
/// Parses "dbp", "dbp+", "pca", "random" or "ann"; throws std::invalid_argument naming `field`
/// otherwise.
Method ParseMethod(const std::string& text, const std::string& field = "method");

struct PlannerOptions {
  Method method = Method::kDbp;
  /// Seed of the Random baseline (other methods are deterministic without it).
  uint64_t seed = 0;
  /// Grasps reported per cluster (the best ones of that cluster), >= 1. Default 1.
  int grasps_per_cluster = 1;
  DepthFilterOptions filter;
  DbscanOptions dbscan;
  RegionOptions regions;
  CandidateOptions candidates;
  DdiOptions ddi;
  EvaluatorOptions evaluator;
  ModifierOptions modifier;
  ReachOptions reach;
  /// DBP+ only: the gripper its footprint check uses, and its candidates and ranking.
  FootprintOptions footprint;
  DbpPlusOptions plus;
  /// ANN only (ann.h): the model and how its best cells become grasps.
  AnnOptions ann;

  /// Validates every stage's options; throws std::invalid_argument naming the field (with its
  /// stage prefix, e.g. "dbscan.eps_px") and the value.
  void Validate() const;
};

/// One grasp, ready for a robot.
struct Grasp {
  int cluster_id = 0;
  int angle_index = -1;          ///< candidate angle index (DBP), -1 for the baselines
  cv::Point2d center_px;         ///< grasp centre in the image (after the modifier)
  double angle_deg = 0.0;        ///< closing direction in the image, from +u towards +v, [0, 180)
  double width_px = 0.0;         ///< opening [px]
  double width_m = 0.0;          ///< opening [m]
  double reach_depth_m = 0.0;    ///< depth along z_C the finger tips descend to [m]
  Eigen::Vector3d p_CG = Eigen::Vector3d::Zero();  ///< grasp point in C [m]: centre at reach depth
  /// Orientation of the grasp frame G in C: x_G = closing axis, z_G = approach (+z_C),
  /// y_G = z_G x x_G.
  Eigen::Matrix3d R_CG = Eigen::Matrix3d::Identity();
  double score = 0.0;            ///< e (DBP) or the region's median depth (baselines); lower is better
  CostTerms terms;               ///< DBP cost terms (default-constructed for the baselines)
};

enum class PlanStatus { kOk, kNoGrasp };
const char* ToString(PlanStatus status);

/// Everything needed to explain a result.
struct PlanDiagnostics {
  PixelSet kept;
  Clusters clusters;
  std::vector<Region> regions;
  std::vector<ScoredCandidate> candidates;  ///< DBP: every candidate with its cost terms
  cv::Mat ddi_m;                             ///< DBP only
  cv::Mat labels;                            ///< LabelImage
};

struct PlanResult {
  PlanStatus status = PlanStatus::kNoGrasp;
  std::string message;          ///< the reason when no grasp was found
  std::vector<Grasp> grasps;    ///< ranked, best first
  std::map<std::string, double> timing_ms;  ///< per stage and "total"
  PlanDiagnostics diagnostics;
};

/// A place the planner must keep its grasp centres away from: where an earlier grasp of the same
/// clutter-removal round failed (failure memory). Without it a deterministic planner proposes the
/// same failing grasp again, since a failed grasp barely changes the scene.
struct AvoidPlace {
  /// The failed grasp's point in the camera frame C [m] (its p_CG: centre at reach depth).
  Eigen::Vector3d p_C = Eigen::Vector3d::Zero();
  /// A grasp whose p_CG lies closer than this to p_C, measured across the optical axis (in the
  /// x_C-y_C plane, depth ignored), is not proposed [m], finite, in (0, 1].
  double radius_m = 0.02;
};

/// Whether the grasp point `p_CG` (camera frame) lies inside one of the places of `avoid`.
bool InAvoidPlace(const std::vector<AvoidPlace>& avoid, const Eigen::Vector3d& p_CG);

/// Throws std::invalid_argument naming "avoid[i].p_C" or "avoid[i].radius_m" and the bad value
/// unless every place is finite with a radius in (0, 1].
void ValidateAvoidPlaces(const std::vector<AvoidPlace>& avoid);

struct PlanInput {
  cv::Mat depth_m;          ///< CV_32FC1 [m]
  Intrinsics intrinsics;
  Workspace workspace;
  cv::Mat background_m;     ///< optional: the empty bin, CV_32FC1, same size
  /// Places to keep away from (failure memory); empty = none. Every planner skips the grasps
  /// whose point p_CG lies in one (InAvoidPlace) and proposes its next best instead; when every
  /// grasp lies in one, the result is kNoGrasp saying so.
  std::vector<AvoidPlace> avoid;
};

/// Largest gripper opening, in pixels, that the planner evaluates [px]: twice the largest image
/// side the loaders accept. A cluster whose maximum opening spans more at its median depth
/// (fx * max_opening_m / depth, with the larger of evaluator.max_opening_m and
/// modifier.max_opening_m) is out of reach and gets no grasp: such a cluster is a reading
/// micrometres from the lens or comes from a wrong depth scale or focal length, and sampling its
/// closing line would take unbounded time and memory.
inline constexpr double kMaxOpeningPx = 32768.0;

/// Depth readings farther than this [m] are treated as "no reading" by Plan (a float image can
/// carry values up to 3.4e38 m, which no sensor measures and which would overflow the evaluator).
inline constexpr double kMaxDepthM = 1e4;

/// Plans grasps. Throws std::invalid_argument for bad input or options (message names the field);
/// returns kNoGrasp with a reason when the image has nothing to grasp (also when every cluster is
/// out of reach, see kMaxOpeningPx).
PlanResult Plan(const PlanInput& input, const PlannerOptions& options);

/// Back-projects pixel (u, v) at depth z into the camera frame.
Eigen::Vector3d BackProject(const Intrinsics& intrinsics, cv::Point2d uv, double z_m);

}  // namespace dbp
