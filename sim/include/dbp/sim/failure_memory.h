// Failure memory of a clutter-removal round: the places of failed grasps, which the next plans keep
// away from (PlanInput::avoid), and when they are forgotten.
//
// A real cell that saw a grasp fail does not try the same place again until the scene has changed.
// The older rule (ForgetRule::kOnSuccess) forgot every place at the next successful grasp,
// anywhere in the container; a deterministic planner then proposed the same failing grasp again
// wherever nothing had changed around it, after every success elsewhere. The default
// (ForgetRule::kOnChange) looks at what a cell can see, the depth image: at a success it forgets
// only the places around which the depth has changed since the frame their failed plan saw (the
// object there was moved by the failure or since, or a neighbour was taken out); the others stay
// until a later success finds them changed.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "dbp/types.h"

namespace dbp::sim {

/// When a remembered place is forgotten.
enum class ForgetRule {
  kOnChange,   ///< at a success, if the depth around it changed since its failure (ForgetOptions)
  kOnSuccess,  ///< every place at the next successful grasp
};
/// "on-change", "on-success".
const char* ToString(ForgetRule rule);
/// Parses "on-change" or "on-success"; throws std::invalid_argument naming `field` and the value.
ForgetRule ParseForgetRule(const std::string& text, const std::string& field);

/// Throws std::invalid_argument "<field> must be in (0, 1] m, got <value>" unless a remembered
/// place's radius (RoundOptions::avoid_radius_m) lies in (0, 1] m.
void ValidateAvoidRadius(double radius_m, const std::string& field);

struct ForgetOptions {
  /// Default kOnChange (see the file comment).
  ForgetRule rule = ForgetRule::kOnChange;
  /// Radius of the disc around a place whose depth is compared, across the optical axis [m], in
  /// (0, 1]. Default 0.05: the 2F-85's open fingers span 85 mm plus their pads, so an object
  /// taken out or moved within 5 cm of the grasp centre is one the fingers or the object may have
  /// met.
  double radius_m = 0.05;
  /// A pixel has changed when its depth moved by more than this [m], in (0, 1], after the
  /// median move of the disc's pixels is taken off (a sensor's per-frame offset or scale error,
  /// as noise.h's kGamma, moves the whole disc alike). Default 0.01: the settle after an attempt
  /// moves objects by nanometres to a fraction of a millimetre, and the D435-like noise's sigma
  /// at 0.85 m is 1.7 mm (noise.h).
  double depth_m = 0.01;
  /// The place is forgotten when more than this share of the disc's pixels that have a reading
  /// in both frames has changed, in [0, 1). Default 0.1: 7.9 cm^2 of the 78.5 cm^2 disc, about
  /// half of a golf ball's outline. A disc with no pixel read in both frames counts as changed.
  double share = 0.1;

  /// Throws std::invalid_argument naming "round.forget.<field>" and the bad value.
  void Validate() const;
};

/// The memory of one round. Deterministic: the same frames and outcomes give the same places.
class FailureMemory {
 public:
  /// `enabled` false: remembers nothing (places() stays empty). `avoid_radius_m` is each place's
  /// radius (AvoidPlace::radius_m). Throws std::invalid_argument for invalid options.
  FailureMemory(bool enabled, double avoid_radius_m, const ForgetOptions& forget);

  /// Shows the memory the frame the next plan will see (CV_32FC1 depth [m], 0 or non-finite =
  /// no reading). With kOnChange, after a success, it forgets every place whose disc in this
  /// frame has changed from its disc in the frame of its failed plan.
  void See(const cv::Mat& depth_m);

  /// Records an attempt's outcome. A failure remembers its grasp point p_CG (camera frame) and,
  /// with kOnChange, the disc around it in `depth_m`, the frame its plan saw. A success forgets
  /// every place (kOnSuccess) or has the next See compare them (kOnChange).
  void Record(bool success, const Eigen::Vector3d& p_CG, const cv::Mat& depth_m,
              const Intrinsics& intrinsics);

  /// The places the next plan keeps away from.
  const std::vector<AvoidPlace>& places() const { return places_; }
  /// Places forgotten so far because their surroundings changed (kOnChange) or at a success.
  int forgotten() const { return forgotten_; }

 private:
  struct Reference {
    std::vector<cv::Point> pixels;  // the disc, clipped to the image
    std::vector<float> depth_m;     // its depth in the frame of the failed plan
    cv::Size size;                  // that frame's
  };

  bool Changed(const Reference& reference, const cv::Mat& depth_m);

  bool enabled_;
  double avoid_radius_m_;
  ForgetOptions forget_;
  std::vector<AvoidPlace> places_;
  std::vector<Reference> references_;  // one per place (kOnChange)
  bool compare_ = false;               // a success since the last See (kOnChange)
  int forgotten_ = 0;
  std::vector<float> moves_;  // scratch
};

}  // namespace dbp::sim
