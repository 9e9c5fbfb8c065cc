// Stages 6 and 7 of DBP (paper Sec. 2.3, the "grasp pose decider"): the grasp pose modifier
// (width and centre fitted to the chosen cluster) and the reaching distance estimator (eq. 6).
#pragma once

#include <opencv2/core.hpp>

#include "dbp/candidates.h"

namespace dbp {

struct ModifierOptions {
  /// Added to the measured extent of the cluster along the closing line to give the opening [m]
  /// (in total, i.e. half on each side), >= 0. Default 0.01 m: our choice (paper: "a margin").
  double margin_m = 0.01;
  /// Maximum opening [m] the width is clamped to, > 0. Default 0.085 m (Robotiq 2F-85).
  double max_opening_m = 0.085;
  /// If > 0, the opening is fixed to this [m] instead of fitted (paper Sec. 3, heavy clutter:
  /// "the width of the gripper was fixed"); the centre is still moved to the extent's middle.
  /// Range 0 (off) or (0, max_opening_m]. Default 0 (off).
  double fixed_width_m = 0.0;
  /// DBP only: a candidate whose cluster, measured along its closing line, is wider than the
  /// maximum opening less the margin (the width would be clamped) is skipped, and the cluster's
  /// next best candidate is taken; a cluster with no other candidate gets no grasp, unless no
  /// cluster has one, when the best clamped grasps are returned as before. The paper's modifier
  /// clamps and grasps anyway: on a lying box wider than the stroke the fingers then land on its
  /// top. Default false (off: the paper). The baselines choose their angle without the
  /// evaluator, so this does not apply to them.
  bool skip_too_wide = false;

  void Validate() const;
};

/// The modified grasp in the image.
struct ModifiedGrasp {
  cv::Point2d center_px;     ///< middle of the cluster's extent along the closing line
  double extent_px = 0.0;    ///< the cluster's extent along the line [px]
  double width_px = 0.0;     ///< opening [px] (extent + margin, clamped; or the fixed width)
  double width_m = 0.0;      ///< opening [m] at the region's median depth
  bool clamped = false;      ///< width was limited to the maximum opening
};

/// Walks the closing line through `center_px` at `angle_deg` over `labels` (LabelImage) and
/// measures the extent (min to max t) of the pixels labelled `cluster_id` within half the maximum
/// opening plus the margin on each side of the centre. Pixel sizes are converted to metres with
/// fx and the region's median depth. If no pixel of the cluster lies on the line, the centre and
/// the candidate width are kept. Throws std::invalid_argument for bad options, labels that are
/// not a non-empty CV_32SC1 image, fx not finite and > 0, a region without a finite positive
/// median depth or with an empty bbox, a non-finite centre or angle, or an opening that is not
/// finite in pixels.
ModifiedGrasp ModifyGrasp(const cv::Mat& labels, const Region& region, cv::Point2d center_px,
                          double angle_deg, double fx, const ModifierOptions& options);

struct ReachOptions {
  /// k of paper eq. 6, >= 0 and <= 10. Default 0.5: paper Sec. 3 (0.5-1 in Sec. 2.3).
  double k = 0.5;
  /// The finger tips go at least this far below the region's top (h_min) [m], >= 0 and <= 1.
  /// Eq. 6 gives h = h_max = h_min on a flat top that was kept whole (a box lid), where fingers
  /// would close on nothing; this floor is not in the paper. Default 0 (off: the paper's eq. 6).
  double min_grip_depth_m = 0.0;
  /// The finger tips go at most this far below the region's top (h_min) [m]: 0 (off) or in
  /// [min_grip_depth_m, 1]. A real gripper's fingers reach only so far below its palm (60 mm on
  /// the 2F-85); a cluster that kept a tall object's side wall or a lower neighbour has a large
  /// h_max - h_min, and eq. 6 then sends the palm into the object's top. Not in the paper.
  /// Default 0 (off: the paper's eq. 6).
  double max_grip_depth_m = 0.0;
  void Validate() const;
};

/// Reach depth h = max(h_max + k (h_max - h_min), h_min + min_grip_depth_m) [m] along the camera
/// axis (eq. 6 with the optional floor), over the region's kept depths; then, if
/// max_grip_depth_m > 0, at most h_min + max_grip_depth_m.
double ReachDepth(const Region& region, const ReachOptions& options);

}  // namespace dbp
