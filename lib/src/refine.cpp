#include "dbp/refine.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "dbp/check.h"

namespace dbp {
namespace {

[[noreturn]] void Bad(const std::string& field, double value, const std::string& range) {
  std::ostringstream os;
  os << field << " must be " << range << ", got " << value;
  throw std::invalid_argument(os.str());
}

// Samples per pixel along the closing line: 2 so that no pixel a diagonal line crosses is missed.
constexpr double kStepPx = 0.5;

}  // namespace

void ModifierOptions::Validate() const {
  if (!(std::isfinite(margin_m) && margin_m >= 0.0)) Bad("modifier.margin_m", margin_m, ">= 0");
  if (!(std::isfinite(max_opening_m) && max_opening_m > 0.0)) {
    Bad("modifier.max_opening_m", max_opening_m, "> 0");
  }
  if (!(std::isfinite(fixed_width_m) && fixed_width_m >= 0.0 && fixed_width_m <= max_opening_m)) {
    Bad("modifier.fixed_width_m", fixed_width_m, "0 (off) or in (0, modifier.max_opening_m]");
  }
}

void ReachOptions::Validate() const {
  if (!(std::isfinite(k) && k >= 0.0 && k <= 10.0)) Bad("reach.k", k, "in [0, 10]");
  if (!(std::isfinite(min_grip_depth_m) && min_grip_depth_m >= 0.0 && min_grip_depth_m <= 1.0)) {
    Bad("reach.min_grip_depth_m", min_grip_depth_m, "in [0, 1]");
  }
  if (!(std::isfinite(max_grip_depth_m) &&
        (max_grip_depth_m == 0.0 ||
         (max_grip_depth_m >= min_grip_depth_m && max_grip_depth_m <= 1.0)))) {
    std::ostringstream os;
    os << "0 (off) or in [reach.min_grip_depth_m = " << min_grip_depth_m << ", 1]";
    Bad("reach.max_grip_depth_m", max_grip_depth_m, os.str());
  }
}

ModifiedGrasp ModifyGrasp(const cv::Mat& labels, const Region& region, cv::Point2d center_px,
                          double angle_deg, double fx, const ModifierOptions& options) {
  options.Validate();
  if (labels.empty() || labels.type() != CV_32SC1) {
    throw std::invalid_argument("labels must be a non-empty CV_32SC1 image");
  }
  if (!(std::isfinite(fx) && fx > 0.0)) Bad("fx", fx, "> 0");
  if (!(std::isfinite(region.median_depth_m) && region.median_depth_m > 0.0)) {
    Bad("region.median_depth_m", region.median_depth_m, "> 0");
  }
  if (!(std::isfinite(center_px.x) && std::isfinite(center_px.y))) {
    std::ostringstream os;
    os << "center_px must be finite, got (" << center_px.x << ", " << center_px.y << ")";
    throw std::invalid_argument(os.str());
  }
  if (!std::isfinite(angle_deg)) Bad("angle_deg", angle_deg, "finite");
  if (region.bbox.width <= 0 || region.bbox.height <= 0) {
    std::ostringstream os;
    os << "region.bbox must be non-empty, got " << region.bbox.width << " x " << region.bbox.height;
    throw std::invalid_argument(os.str());
  }
  const double px_per_m = fx / region.median_depth_m;
  const double max_px = options.max_opening_m * px_per_m;
  const double margin_px = options.margin_m * px_per_m;
  if (!(std::isfinite(max_px) && std::isfinite(margin_px))) {
    std::ostringstream os;
    os << "fx / region.median_depth_m = " << fx << " / " << region.median_depth_m
       << " gives a maximum opening of " << max_px << " px, expected a finite number";
    throw std::invalid_argument(os.str());
  }
  const double a = angle_deg * CV_PI / 180.0;
  const cv::Point2d dir(std::cos(a), std::sin(a));

  // The cluster's extent along the line, searched as far as the widest opening could reach, but
  // not beyond the image: no sample farther from the centre than the farthest corner (plus the
  // rounding to a pixel) can land inside it. This bounds the loop for any opening.
  double farthest_corner = 0.0;
  for (const double u : {0.0, labels.cols - 1.0}) {
    for (const double v : {0.0, labels.rows - 1.0}) {
      farthest_corner = std::max(farthest_corner, std::hypot(u - center_px.x, v - center_px.y));
    }
  }
  const double reach = std::min(0.5 * (max_px + margin_px), farthest_corner + 1.0);
  constexpr double kMaxSteps = 1e8;
  if (!(reach / kStepPx <= kMaxSteps)) {
    std::ostringstream os;
    os << "center_px (" << center_px.x << ", " << center_px.y << ") is " << farthest_corner
       << " px from the labels image, too far to walk the closing line";
    throw std::invalid_argument(os.str());
  }
  double t_min = std::numeric_limits<double>::infinity();
  double t_max = -std::numeric_limits<double>::infinity();
  const int steps = static_cast<int>(std::ceil(reach / kStepPx));
  for (int i = -steps; i <= steps; ++i) {
    const double t = i * kStepPx;
    const int u = static_cast<int>(std::lround(center_px.x + t * dir.x));
    const int v = static_cast<int>(std::lround(center_px.y + t * dir.y));
    if (u < 0 || v < 0 || u >= labels.cols || v >= labels.rows) continue;
    if (labels.at<int>(v, u) != region.id) continue;
    // Measure at the pixel's centre projected on the line, not at the sample: no rounding bias.
    const double t_pixel = (u - center_px.x) * dir.x + (v - center_px.y) * dir.y;
    t_min = std::min(t_min, t_pixel);
    t_max = std::max(t_max, t_pixel);
  }

  ModifiedGrasp out;
  out.center_px = center_px;
  if (t_max >= t_min) {
    // A run of pixels from t_min to t_max covers one more pixel than the distance of their centres.
    out.extent_px = t_max - t_min + 1.0;
    out.center_px = center_px + 0.5 * (t_min + t_max) * dir;
  } else {
    out.extent_px = std::min(region.bbox.width, region.bbox.height);
  }
  out.width_px = options.fixed_width_m > 0.0 ? options.fixed_width_m * px_per_m
                                              : out.extent_px + margin_px;
  if (out.width_px > max_px) {
    out.width_px = max_px;
    out.clamped = true;
  }
  out.width_m = out.width_px / px_per_m;
  DBP_CHECK(std::isfinite(out.width_m) && out.width_m > 0.0);
  return out;
}

double ReachDepth(const Region& region, const ReachOptions& options) {
  options.Validate();
  if (!(std::isfinite(region.min_depth_m) && std::isfinite(region.max_depth_m) &&
        region.min_depth_m > 0.0 && region.max_depth_m >= region.min_depth_m)) {
    std::ostringstream os;
    os << "region depths must satisfy 0 < min_depth_m <= max_depth_m, got " << region.min_depth_m
       << " and " << region.max_depth_m;
    throw std::invalid_argument(os.str());
  }
  const double h =
      std::max(region.max_depth_m + options.k * (region.max_depth_m - region.min_depth_m),
               region.min_depth_m + options.min_grip_depth_m);
  if (options.max_grip_depth_m > 0.0) {
    return std::min(h, region.min_depth_m + options.max_grip_depth_m);
  }
  return h;
}

}  // namespace dbp
