// Stage 5 of DBP (paper Sec. 2.2.2-2.2.3): the grasp pose evaluator. For each candidate, the DDI
// is sampled along the closing line through the candidate's centre; a 3-component GMM splits the
// profile into left space (G1), object (G2) and right space (G3); the cost
//   e = d_p * w_c / d_h                                   (paper eq. 5)
// is computed from the components, and the lowest e wins.
//
// Our readings of what the paper leaves open:
// - The closing line is sampled over the gripper's maximum opening x_l, centred on the
//   candidate: the fingers can only use space within that span.
// - p_i, h_i and x_i come from the hard assignment (argmax responsibility) of the samples.
//   In kPoints2d mode p_i is the share of the samples assigned to G_i (paper eq. 1) and x_i is
//   their mean t. In kWeighted1d mode p_i is the share of the total DDI weight carried by the
//   samples assigned to G_i and x_i is their DDI-weighted mean t. In both modes h_i is the largest
//   DDI [m] among the samples assigned to G_i.
// - A component with no assigned samples (or, weighted, no assigned weight) has p = 0, h = 0,
//   and x = its fitted mean t.
// - e = +inf when d_h = 0 (no depth step, eq. 5 divides by it) or w_c = +inf; otherwise
//   e = d_p * w_c / d_h, which is 0 when d_p = 0. e is never NaN.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "dbp/candidates.h"
#include "dbp/gmm.h"

namespace dbp {

/// What the mixture is fitted to (the paper does not say; see docs/algorithm.md).
enum class GmmMode {
  /// 2-D points (t [px], DDI [mm]) of every sample of the profile. Default.
  kPoints2d,
  /// 1-D mixture over t, each sample weighted by its DDI value. A profile whose DDI is 0
  /// everywhere has nothing to weigh: no fit, e = +inf, and p, h, x stay 0.
  kWeighted1d,
};
/// "points2d" or "weighted1d".
const char* ToString(GmmMode mode);
/// Inverse of ToString; throws std::invalid_argument naming `field` and the text otherwise.
GmmMode ParseGmmMode(const std::string& text, const std::string& field = "evaluator.gmm_mode");

struct EvaluatorOptions {
  /// Maximum opening of the gripper [m], in (0, 1]. Default 0.085 m: Robotiq 2F-85 stroke
  /// (paper Sec. 3). x_l of eq. 4 is this converted to pixels at the region's median depth:
  /// fx * opening / depth; it is also the length of the sampled closing line.
  double max_opening_m = 0.085;
  /// c of eq. 4: the preferred distance x_d between G1 and G3 [px], in (0, 1e5].
  /// Default 80 px: paper Sec. 3.
  double c_px = 80.0;
  /// If > 0, c is this fraction of x_l instead of c_px, per cluster: c = c_fraction * x_l =
  /// c_fraction * fx * max_opening_m / depth, in (0, 1]. The paper says c is proportional to the
  /// gripper's width and the camera's resolution and inversely proportional to the distance, so
  /// its c = 80 px holds for its camera at its distance only; a fraction carries it to another
  /// camera. Default 0 (off: c = c_px, the paper's number). Not in the paper.
  double c_fraction = 0.0;
  /// Spacing of the samples along the closing line [px], in (0, 10]. Default 1 px: our choice
  /// (one sample per pixel, as a profile read off the image).
  double sample_step_px = 1.0;
  /// What the mixture is fitted to. Default kPoints2d: our choice (the paper's Fig. 6 shows
  /// each Gaussian's mean as a point (x_i, D_i) of the profile plane).
  GmmMode gmm_mode = GmmMode::kPoints2d;
  /// EM settings of the 3-component fit; field names in messages are "evaluator.gmm.*".
  GmmOptions gmm;

  /// Throws std::invalid_argument naming the field ("evaluator.c_px", ...) and its value.
  void Validate() const;
};

/// The DDI along a segment: t in [-length/2, +length/2] [px] from the centre, in the closing
/// direction; samples whose position falls outside the image are dropped. Values are read at the
/// nearest pixel.
struct Profile {
  std::vector<double> t_px;   ///< signed distance from the centre [px], ascending
  std::vector<double> ddi_m;  ///< DDI at that sample [m], >= 0
};

/// Samples `ddi_m` (CV_32FC1) along the segment of `length_px` through `center_px` at
/// `angle_deg` (from +u towards +v), every `step_px`. There are N = floor(length / step) + 1
/// samples at t_k = (k - (N - 1) / 2) * step, k = 0..N-1, symmetric about the centre (they span
/// exactly [-length/2, +length/2] when length is a multiple of step). Sample k lies at
/// (u, v) = center + t_k (cos a, sin a) and reads the pixel (floor(u + 0.5), floor(v + 0.5));
/// it is dropped when that pixel is outside the image. cos and sin are exact at multiples of
/// 90 degrees. Throws std::invalid_argument for an empty or non-CV_32FC1 image, a non-finite
/// centre or angle, length_px < 0, step_px <= 0, or more than 1e12 samples.
Profile SampleProfile(const cv::Mat& ddi_m, cv::Point2d center_px, double angle_deg,
                      double length_px, double step_px);

/// Width index w_c of paper eq. 4 (with x read as x_d): +inf for x_d <= 0 or x_d > x_l (and for
/// NaN); -log(x_d / c) + 1 for 0 < x_d < c; 1 at x_d = c; 2^(x_d / c) - 1 for c < x_d <= x_l.
/// Natural logarithm. Continuous at c and minimal there. Throws std::invalid_argument for
/// c_px <= 0, non-finite c_px or NaN x_l_px.
double WidthIndex(double x_d_px, double c_px, double x_l_px);

/// All terms of the cost of one candidate.
struct CostTerms {
  double p[3] = {0, 0, 0};  ///< share of the samples (or of the DDI weight) in G1, G2, G3
  double h[3] = {0, 0, 0};  ///< max DDI among each component's samples [m]
  double x[3] = {0, 0, 0};  ///< mean t of each component's samples [px]
  double d_p = 0.0;         ///< |p1 - p3| / max(p), eq. 2
  double d_h = 0.0;         ///< |h2 - min(h1, h3)| / max(h), eq. 3 (0 when max(h) = 0)
  double x_d = 0.0;         ///< x3 - x1 [px]
  double w_c = std::numeric_limits<double>::infinity();  ///< eq. 4
  double e = std::numeric_limits<double>::infinity();    ///< eq. 5; +inf when d_h = 0
  int num_samples = 0;
  int gmm_iterations = 0;
  bool gmm_converged = false;
};

/// Evaluates one profile. x_l_px is the gripper's maximum opening in pixels (finite, > 0). A
/// profile with fewer than 3 samples gives e = +inf (and no fit). Throws std::invalid_argument
/// for bad options, a bad x_l_px, unequal profile sizes, non-finite t or a DDI value that is
/// negative or not finite.
CostTerms EvaluateProfile(const Profile& profile, double x_l_px, const EvaluatorOptions& options);

/// One evaluated candidate.
struct ScoredCandidate {
  Candidate candidate;
  double x_l_px = 0.0;
  CostTerms terms;
};

/// Evaluates every candidate, in order; `regions` gives each candidate's region (median depth
/// for x_l). `fx` is the focal length [px] used to convert the opening to pixels. Each profile is
/// SampleProfile(ddi_m, center_px, angle_deg, x_l, sample_step_px). Throws
/// std::invalid_argument for a bad DDI image, fx, options, a region_index outside `regions` or a
/// region median depth that is not finite and > 0.
std::vector<ScoredCandidate> EvaluateCandidates(const cv::Mat& ddi_m,
                                                const std::vector<Region>& regions,
                                                const std::vector<Candidate>& candidates, double fx,
                                                const EvaluatorOptions& options);

/// Strict weak order "a is a better grasp than b": lower e first; ties (e.g. the common e = 0
/// when p1 = p3 exactly, or two infinities) are broken by the cost without the d_p factor
/// (w_c / d_h, lower first), then by the region closer to the camera (lower median depth), then
/// lower cluster id, then lower angle index. w_c / d_h is +inf when d_h = 0. Throws
/// std::invalid_argument if either region_index is outside `regions`.
bool BetterCandidate(const ScoredCandidate& a, const ScoredCandidate& b,
                     const std::vector<Region>& regions);

}  // namespace dbp
