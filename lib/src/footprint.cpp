#include "dbp/footprint.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace dbp {
namespace {

[[noreturn]] void Bad(const std::string& field, double value, const std::string& range) {
  std::ostringstream os;
  os << "footprint." << field << " must be " << range << ", got " << value;
  throw std::invalid_argument(os.str());
}

void CheckSize(const char* field, double value, double max) {
  if (!(std::isfinite(value) && value > 0.0 && value <= max)) {
    std::ostringstream range;
    range << "in (0, " << max << "] m";
    Bad(field, value, range.str());
  }
}

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

void FootprintOptions::Validate() const {
  CheckSize("stroke_m", stroke_m, 1.0);
  CheckSize("finger_width_m", finger_width_m, 1.0);
  CheckSize("finger_length_m", finger_length_m, 1.0);
  if (!(std::isfinite(finger_thickness_m) && finger_thickness_m > 0.0 &&
        finger_thickness_m < stroke_m)) {
    std::ostringstream range;
    range << "in (0, footprint.stroke_m = " << stroke_m << ") m (a finger thinner than the stroke)";
    Bad("finger_thickness_m", finger_thickness_m, range.str());
  }
  const double open = stroke_m + 2.0 * finger_thickness_m;
  if (!(std::isfinite(palm_length_m) && palm_length_m >= open && palm_length_m <= 2.0)) {
    std::ostringstream range;
    range << "in [stroke_m + 2 finger_thickness_m = " << open
          << ", 2] m (the palm carries both fingers fully open)";
    Bad("palm_length_m", palm_length_m, range.str());
  }
  if (!(std::isfinite(palm_width_m) && palm_width_m >= finger_width_m && palm_width_m <= 2.0)) {
    std::ostringstream range;
    range << "in [footprint.finger_width_m = " << finger_width_m << ", 2] m";
    Bad("palm_width_m", palm_width_m, range.str());
  }
  if (!(std::isfinite(finger_clearance_m) && finger_clearance_m >= 0.0 &&
        finger_clearance_m <= 0.1)) {
    Bad("finger_clearance_m", finger_clearance_m, "in [0, 0.1] m");
  }
  if (!(std::isfinite(palm_clearance_m) && palm_clearance_m >= 0.0 && palm_clearance_m <= 0.1)) {
    Bad("palm_clearance_m", palm_clearance_m, "in [0, 0.1] m");
  }
  if (!(std::isfinite(rim_depth_m) && rim_depth_m >= 0.0 && rim_depth_m <= 1e4)) {
    Bad("rim_depth_m", rim_depth_m, "0 (estimate) or in (0, 1e4] m");
  }
}

ObstacleMap MakeObstacleMap(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                            const Workspace& workspace, const FootprintOptions& options) {
  ValidateDepthImage(depth_m, "depth");
  intrinsics.Validate();
  options.Validate();
  const int width = depth_m.cols, height = depth_m.rows;
  workspace.Validate(width, height);
  const bool whole_image = !workspace.roi && workspace.mask.empty();

  ObstacleMap map;
  map.intrinsics = intrinsics;
  map.rim_depth_m = options.rim_depth_m;
  if (map.rim_depth_m == 0.0) {
    // Every 4th pixel of every 4th row: outside the workspace first, then anywhere.
    std::vector<float> outside, all;
    for (int v = 0; v < height; v += 4) {
      const float* row = depth_m.ptr<float>(v);
      for (int u = 0; u < width; u += 4) {
        if (!IsValidDepth(row[u])) continue;
        all.push_back(row[u]);
        if (!whole_image && !workspace.Contains(u, v)) outside.push_back(row[u]);
      }
    }
    std::vector<float>& sample = outside.empty() ? all : outside;
    if (sample.empty()) {
      // Denser search before giving up: a tiny frame may have readings between the samples.
      for (int v = 0; v < height; ++v) {
        const float* row = depth_m.ptr<float>(v);
        for (int u = 0; u < width; ++u) {
          if (IsValidDepth(row[u])) sample.push_back(row[u]);
        }
      }
    }
    if (sample.empty()) {
      throw std::invalid_argument(
          "footprint.rim_depth_m: cannot estimate the rim depth of a frame without a valid "
          "reading; set it");
    }
    const std::size_t k = sample.size() / 2;
    std::nth_element(sample.begin(), sample.begin() + k, sample.end());
    map.rim_depth_m = sample[k];
  }
  const float rim = static_cast<float>(map.rim_depth_m);

  map.depth_m.create(height, width, CV_32FC1);
  map.known.create(height, width, CV_8UC1);
  map.inside.create(height, width, CV_8UC1);
  const int cw = (width + ObstacleMap::kCell - 1) / ObstacleMap::kCell;
  const int ch = (height + ObstacleMap::kCell - 1) / ObstacleMap::kCell;
  map.lateral_m.create(height, width, CV_32FC1);
  map.coarse_m.create(ch, cw, CV_32FC1);
  map.coarse_m.setTo(std::numeric_limits<float>::infinity());
  map.coarse_px.create(ch, cw, CV_32SC2);
  map.coarse_lateral_m.create(ch, cw, CV_32FC1);
  float lat_hi = 0.0f;
  float lo = std::numeric_limits<float>::infinity(), hi = 0.0f;
  for (int v = 0; v < height; ++v) {
    const float* in = depth_m.ptr<float>(v);
    float* out = map.depth_m.ptr<float>(v);
    uint8_t* known = map.known.ptr<uint8_t>(v);
    uint8_t* inside = map.inside.ptr<uint8_t>(v);
    float* lateral = map.lateral_m.ptr<float>(v);
    float* coarse = map.coarse_m.ptr<float>(v / ObstacleMap::kCell);
    cv::Vec2i* coarse_px = map.coarse_px.ptr<cv::Vec2i>(v / ObstacleMap::kCell);
    float* coarse_lat = map.coarse_lateral_m.ptr<float>(v / ObstacleMap::kCell);
    const bool row_inside = whole_image ||
                            (!workspace.roi || (v >= workspace.roi->y &&
                                                v < workspace.roi->y + workspace.roi->height));
    for (int u = 0; u < width; ++u) {
      const float d = in[u];
      float o;
      uint8_t k = 0;
      inside[u] = whole_image || (row_inside && workspace.Contains(u, v));
      if (!IsValidDepth(d)) {
        o = rim;
        ++map.num_no_reading;
      } else if (inside[u]) {
        o = d;
        k = 1;
      } else {
        o = std::min(d, rim);
      }
      const float l = IsValidDepth(d) ? d : rim;
      out[u] = o;
      known[u] = k;
      lateral[u] = l;
      const int cu = u / ObstacleMap::kCell;
      if (o < coarse[cu]) {
        coarse[cu] = o;
        coarse_px[cu] = cv::Vec2i(u, v);
        coarse_lat[cu] = l;
      }
      lo = std::min(lo, o);
      hi = std::max(hi, o);
      lat_hi = std::max(lat_hi, l);
    }
  }
  map.min_depth_m = lo;
  map.max_depth_m = hi;
  map.max_lateral_m = lat_hi;
  map.xn.resize(width);
  map.yn.resize(height);
  for (int u = 0; u < width; ++u) map.xn[u] = (u - intrinsics.cx) / intrinsics.fx;
  for (int v = 0; v < height; ++v) map.yn[v] = (v - intrinsics.cy) / intrinsics.fy;
  return map;
}

double MinDepthUnder(const ObstacleMap& map, const LateralRect& rect, double near_m, double far_m,
                     double stop_below_m, bool coarse) {
  near_m = std::max(near_m, map.min_depth_m);
  far_m = std::min(far_m, map.max_depth_m);
  if (!(near_m <= far_m) || !(near_m > 0.0)) return kInf;
  const Intrinsics& k = map.intrinsics;
  const cv::Point2d a = rect.axis;
  const cv::Point2d n(-a.y, a.x);
  const double ha = rect.half_along_m, hc = rect.half_across_m;
  // The pixels that can see a point of the rectangle at a depth in [near, far]: the bounding box
  // of its corners projected at both depths (the projection scales about the principal point).
  double u0 = kInf, u1 = -kInf, v0 = kInf, v1 = -kInf;
  // A pixel's point lies laterally at its lateral depth, which is at least its obstacle depth.
  for (const double d : {near_m, std::max(far_m, map.max_lateral_m)}) {
    for (const double sa : {-1.0, 1.0}) {
      for (const double sc : {-1.0, 1.0}) {
        const cv::Point2d p = rect.center_m + sa * ha * a + sc * hc * n;
        const double u = k.cx + k.fx * p.x / d, v = k.cy + k.fy * p.y / d;
        u0 = std::min(u0, u);
        u1 = std::max(u1, u);
        v0 = std::min(v0, v);
        v1 = std::max(v1, v);
      }
    }
  }
  const int cell = coarse ? ObstacleMap::kCell : 1;
  const cv::Mat& image = coarse ? map.coarse_m : map.depth_m;
  // Cells (pixels) that may hold a pixel inside the box.
  const int iu0 = std::max(0, static_cast<int>(std::floor(u0 / cell)) - 1);
  const int iv0 = std::max(0, static_cast<int>(std::floor(v0 / cell)) - 1);
  const int iu1 = std::min(image.cols - 1, static_cast<int>(std::ceil(u1 / cell)) + 1);
  const int iv1 = std::min(image.rows - 1, static_cast<int>(std::ceil(v1 / cell)) + 1);
  const float fnear = static_cast<float>(near_m), ffar = static_cast<float>(far_m);
  double best = kInf;
  float fbest = std::numeric_limits<float>::infinity();
  for (int iv = iv0; iv <= iv1; ++iv) {
    const float* row = image.ptr<float>(iv);
    const float* lat = coarse ? map.coarse_lateral_m.ptr<float>(iv) : map.lateral_m.ptr<float>(iv);
    const cv::Vec2i* px = coarse ? map.coarse_px.ptr<cv::Vec2i>(iv) : nullptr;
    for (int iu = iu0; iu <= iu1; ++iu) {
      const float d = row[iu];
      if (!(d >= fnear && d <= ffar && d < fbest)) continue;
      const int u = coarse ? px[iu][0] : iu, v = coarse ? px[iu][1] : iv;
      const double dx = map.xn[u] * lat[iu] - rect.center_m.x;
      const double dy = map.yn[v] * lat[iu] - rect.center_m.y;
      if (std::abs(dx * a.x + dy * a.y) > ha || std::abs(dx * n.x + dy * n.y) > hc) continue;
      fbest = d;
      best = d;
      if (best < stop_below_m) return best;
    }
  }
  return best;
}

GripperRects MakeGripperRects(const FootprintOptions& o, cv::Point2d center_m, cv::Point2d axis,
                              double opening_m) {
  GripperRects r;
  const double offset = 0.5 * opening_m + 0.5 * o.finger_thickness_m;
  for (int i = 0; i < 2; ++i) {
    LateralRect& f = r.finger[i];
    f.center_m = center_m + (i == 0 ? -offset : offset) * axis;
    f.axis = axis;
    f.half_along_m = 0.5 * o.finger_thickness_m;
    f.half_across_m = 0.5 * o.finger_width_m;
  }
  r.palm.center_m = center_m;
  r.palm.axis = axis;
  r.palm.half_along_m = 0.5 * o.palm_length_m;
  r.palm.half_across_m = 0.5 * o.palm_width_m;
  return r;
}

FootprintCheck CheckFootprint(const ObstacleMap& map, const FootprintOptions& options,
                              cv::Point2d center_m, cv::Point2d axis, double opening_m,
                              double tip_depth_m) {
  options.Validate();
  if (!(std::isfinite(center_m.x) && std::isfinite(center_m.y) && std::isfinite(axis.x) &&
        std::isfinite(axis.y) && std::abs(std::hypot(axis.x, axis.y) - 1.0) < 1e-6)) {
    std::ostringstream os;
    os << "CheckFootprint: centre (" << center_m.x << ", " << center_m.y << ") and axis ("
       << axis.x << ", " << axis.y << ") must be finite, the axis a unit vector";
    throw std::invalid_argument(os.str());
  }
  if (!(opening_m > 0.0 && opening_m <= options.stroke_m)) {
    std::ostringstream os;
    os << "CheckFootprint: opening_m must be in (0, footprint.stroke_m = " << options.stroke_m
       << "], got " << opening_m;
    throw std::invalid_argument(os.str());
  }
  if (!(std::isfinite(tip_depth_m) && tip_depth_m > 0.0)) {
    std::ostringstream os;
    os << "CheckFootprint: tip_depth_m must be finite and > 0, got " << tip_depth_m;
    throw std::invalid_argument(os.str());
  }
  const GripperRects rects = MakeGripperRects(options, center_m, axis, opening_m);
  FootprintCheck c;
  c.finger_floor_m = std::min(MinDepthUnder(map, rects.finger[0], 0.0, kInf, 0.0, false),
                              MinDepthUnder(map, rects.finger[1], 0.0, kInf, 0.0, false));
  c.palm_floor_m = MinDepthUnder(map, rects.palm, 0.0, kInf, 0.0, false);
  // 1 nm of slack: a reach computed from a floor sits exactly at the limit, up to rounding.
  constexpr double kSlack = 1e-9;
  c.fingers_clear = c.finger_floor_m + kSlack >= tip_depth_m + options.finger_clearance_m;
  c.palm_clear = c.palm_floor_m + kSlack >=
                 tip_depth_m - options.finger_length_m + options.palm_clearance_m;
  return c;
}

}  // namespace dbp
