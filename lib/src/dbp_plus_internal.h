// Internal: the DBP+ stages that follow Plan()'s regions (dbp_plus.h).
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "isa.h"

namespace dbp::internal {

/// static_cast<int>(std::lround(x)), inline for |x| < 2^30 (the call to libm was a third of
/// DBP+'s walks along the closing lines): x - trunc(x) is exact, so halves round away from zero
/// as lround does.
inline int RoundHalfAway(double x) {
  if (!(std::abs(x) < 1073741824.0)) return static_cast<int>(std::lround(x));
  const int t = static_cast<int>(x);
  const double f = x - t;
  return t + (f >= 0.5) - (f <= -0.5);
}

/// The pixels of `count` steps along a closing line: (u[j], v[j]) = (RoundHalfAway(c.x + (first +
/// j) d.x), RoundHalfAway(c.y + (first + j) d.y)) for j < count, for positions within +-2^31 (the
/// caller makes sure: RoundHalfAway's call to libm for larger values would keep the loop from
/// vectorising). One function per instruction set, all giving the same pixels.
using RoundStepsFn = void (*)(cv::Point2d c, cv::Point2d d, int first, int count, int* u, int* v);
RoundStepsFn RoundStepsFor(Isa isa);

/// Grasp frame G in C: x_G along the closing direction `angle_deg` in the image plane, z_G = +z_C
/// (the approach), y_G = z_G x x_G.
Eigen::Matrix3d GraspRotation(double angle_deg);

/// DBP+ on `depth_m` (the input's depth without far readings) after Plan() has filled
/// result.diagnostics' kept pixels, clusters, regions and labels; `reachable[i]` says whether
/// region i is within kMaxOpeningPx. Fills result.grasps (ranked), status, message, timing_ms
/// (except "total"), diagnostics.ddi_m and diagnostics.candidates (the clear candidates whose cost
/// was computed).
void PlanDbpPlus(const cv::Mat& depth_m, const PlanInput& input, const PlannerOptions& options,
                 const std::vector<char>& reachable, PlanResult& result);

}  // namespace dbp::internal
