#include "dbp/footprint.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "reuse.h"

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

namespace {

// The p-th quantile (p in [0, 1]) of `values`, reordering them; NaN when empty.
float Quantile(std::vector<float>& values, double p) {
  if (values.empty()) return std::numeric_limits<float>::quiet_NaN();
  const std::size_t k = std::min(values.size() - 1, static_cast<std::size_t>(p * values.size()));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// The quantiles of the rim estimate: of the empty container, its highest part (5 % leaves out
// flying pixels); of a frame with objects, the median, since objects outside the workspace (a
// box that reaches past the ROI) lie among the walls' readings.
constexpr double kRimQuantileBackground = 0.05;
constexpr double kRimQuantileFrame = 0.5;

// The rim depth when FootprintOptions::rim_depth_m is 0, read on every 4th pixel of every 4th
// row: of the empty container's frame when there is one (all of it is container, and its rim is
// its highest part), else of the readings outside the workspace (the walls), else of all readings
// (conservative: most surfaces lie deeper).
double EstimateRimDepth(const cv::Mat& depth_m, const cv::Mat& background_m,
                        const Workspace& workspace, bool whole_image) {
  std::vector<float> outside, all;
  const cv::Mat& source = background_m.empty() ? depth_m : background_m;
  for (int v = 0; v < source.rows; v += 4) {
    const float* row = source.ptr<float>(v);
    for (int u = 0; u < source.cols; u += 4) {
      if (!IsValidDepth(row[u])) continue;
      all.push_back(row[u]);
      if (background_m.empty() && !whole_image && !workspace.Contains(u, v)) {
        outside.push_back(row[u]);
      }
    }
  }
  std::vector<float>& sample = outside.empty() ? all : outside;
  if (sample.empty()) {
    // Denser search before giving up: a tiny frame may have readings between the samples.
    for (int v = 0; v < depth_m.rows; ++v) {
      const float* row = depth_m.ptr<float>(v);
      for (int u = 0; u < depth_m.cols; ++u) {
        if (IsValidDepth(row[u])) sample.push_back(row[u]);
      }
    }
  }
  if (sample.empty()) {
    throw std::invalid_argument(
        "footprint.rim_depth_m: cannot estimate the rim depth of a frame without a valid "
        "reading; set it");
  }
  return Quantile(sample, background_m.empty() ? kRimQuantileFrame : kRimQuantileBackground);
}

}  // namespace

ObstacleMap MakeObstacleMap(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                            const Workspace& workspace, const FootprintOptions& options,
                            const cv::Mat& background_m) {
  ValidateDepthImage(depth_m, "depth");
  intrinsics.Validate();
  options.Validate();
  const int width = depth_m.cols, height = depth_m.rows;
  workspace.Validate(width, height);
  if (!background_m.empty()) {
    ValidateDepthImage(background_m, "background");
    if (background_m.size() != depth_m.size()) {
      std::ostringstream os;
      os << "background: size " << background_m.cols << "x" << background_m.rows
         << " differs from the depth image's " << width << "x" << height;
      throw std::invalid_argument(os.str());
    }
  }
  const bool whole_image = !workspace.roi && workspace.mask.empty();

  ObstacleMap map;
  map.intrinsics = intrinsics;
  map.rim_depth_m = options.rim_depth_m;
  if (map.rim_depth_m == 0.0) {
    map.rim_depth_m = EstimateRimDepth(depth_m, background_m, workspace, whole_image);
  }
  const float rim = static_cast<float>(map.rim_depth_m);

  // Every image of the map and the scratch images are per-thread spares, reused once the caller
  // has dropped the previous map (lib/src/reuse.h): fresh ones would touch new pages each frame.
  using internal::ReusableMat;
  thread_local cv::Mat spare_inside, spare_valid, spare_depth, spare_known, spare_lateral,
      spare_coarse, spare_coarse_px, spare_coarse_lateral, spare_block_min, spare_block_box;
  thread_local cv::Mat labels, stats, centroids;
  map.inside = ReusableMat(spare_inside, height, width, CV_8UC1);
  cv::Mat valid = ReusableMat(spare_valid, height, width, CV_8UC1);
  int num_valid = 0;
  for (int v = 0; v < height; ++v) {
    const float* in = depth_m.ptr<float>(v);
    uint8_t* inside = map.inside.ptr<uint8_t>(v);
    uint8_t* ok = valid.ptr<uint8_t>(v);
    const bool row_inside = !workspace.roi || (v >= workspace.roi->y &&
                                               v < workspace.roi->y + workspace.roi->height);
    for (int u = 0; u < width; ++u) {
      inside[u] = whole_image || (row_inside && workspace.Contains(u, v));
      ok[u] = IsValidDepth(in[u]);
      num_valid += ok[u];
    }
  }

  // Where the image has no reading (docs/algorithm.md, "DBP+"): what is there depends on the
  // hole. First, a patch of readings that holes surround on every side and that is smaller than
  // a finger pad (finger_width_m x finger_thickness_m) is no surface the gripper could rely on:
  // on a real sensor such patches are flying or specular pixels. It becomes part of the hole.
  // The obstacle depth of each hole, by its label in `labels`.
  std::vector<float> hole_fill;
  if (num_valid < width * height) {
    const int n = cv::connectedComponentsWithStats(valid, labels, stats, centroids, 4, CV_32S);
    if (n > 2) {
      const double pad_m2 = options.finger_width_m * options.finger_thickness_m;
      const double per_px = 1.0 / (intrinsics.fx * intrinsics.fy);
      std::vector<double> area(n, 0.0);
      for (int v = 0; v < height; ++v) {
        const float* in = depth_m.ptr<float>(v);
        const int* l = labels.ptr<int>(v);
        for (int u = 0; u < width; ++u) area[l[u]] += static_cast<double>(in[u]) * in[u] * per_px;
      }
      std::vector<char> speckle(n, 0);
      bool any = false;
      for (int i = 1; i < n; ++i) {
        const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
        const bool at_border = x == 0 || y == 0 ||
                               x + stats.at<int>(i, cv::CC_STAT_WIDTH) == width ||
                               y + stats.at<int>(i, cv::CC_STAT_HEIGHT) == height;
        speckle[i] = !at_border && area[i] < pad_m2;
        any = any || speckle[i];
      }
      if (any) {
        for (int v = 0; v < height; ++v) {
          const int* l = labels.ptr<int>(v);
          uint8_t* ok = valid.ptr<uint8_t>(v);
          for (int u = 0; u < width; ++u) {
            if (speckle[l[u]]) ok[u] = 0;
          }
        }
      }
    }
    // Then each hole (8-connected pixels without a reading). One that reaches the image's border
    // or leaves the workspace may hide a wall or the outside of the container: an obstacle at the
    // rim. One enclosed by readings inside the workspace is a shadow beside a depth edge (the
    // surface the camera looks at there is the far side of the edge) or a dropout on one surface:
    // an obstacle at the deepest reading on its border.
    thread_local cv::Mat holes;
    cv::bitwise_xor(valid, cv::Scalar(1), holes);
    const int h = cv::connectedComponentsWithStats(holes, labels, stats, centroids, 8, CV_32S);
    std::vector<char> open(h, 0);
    std::vector<float> deepest(h, 0.0f);
    for (int i = 1; i < h; ++i) {
      const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
      open[i] = x == 0 || y == 0 || x + stats.at<int>(i, cv::CC_STAT_WIDTH) == width ||
                y + stats.at<int>(i, cv::CC_STAT_HEIGHT) == height;
    }
    for (int v = 0; v < height; ++v) {
      const int* l = labels.ptr<int>(v);
      const uint8_t* inside = map.inside.ptr<uint8_t>(v);
      const float* in = depth_m.ptr<float>(v);
      const uint8_t* ok = valid.ptr<uint8_t>(v);
      for (int u = 0; u < width; ++u) {
        const int i = l[u];
        if (i == 0) {
          continue;
        }
        if (!inside[u]) open[i] = 1;
        // The 4-neighbours with a reading border the hole.
        if (u > 0 && ok[u - 1]) deepest[i] = std::max(deepest[i], in[u - 1]);
        if (u + 1 < width && ok[u + 1]) deepest[i] = std::max(deepest[i], in[u + 1]);
        if (v > 0 && valid.ptr<uint8_t>(v - 1)[u]) {
          deepest[i] = std::max(deepest[i], depth_m.ptr<float>(v - 1)[u]);
        }
        if (v + 1 < height && valid.ptr<uint8_t>(v + 1)[u]) {
          deepest[i] = std::max(deepest[i], depth_m.ptr<float>(v + 1)[u]);
        }
      }
    }
    hole_fill.resize(h);
    for (int i = 1; i < h; ++i) hole_fill[i] = open[i] || deepest[i] <= 0.0f ? rim : deepest[i];
  }

  map.depth_m = ReusableMat(spare_depth, height, width, CV_32FC1);
  map.known = ReusableMat(spare_known, height, width, CV_8UC1);
  const int cw = (width + ObstacleMap::kCell - 1) / ObstacleMap::kCell;
  const int ch = (height + ObstacleMap::kCell - 1) / ObstacleMap::kCell;
  map.lateral_m = ReusableMat(spare_lateral, height, width, CV_32FC1);
  map.coarse_m = ReusableMat(spare_coarse, ch, cw, CV_32FC1);
  map.coarse_m.setTo(std::numeric_limits<float>::infinity());
  map.coarse_px = ReusableMat(spare_coarse_px, ch, cw, CV_32SC2);
  map.coarse_lateral_m = ReusableMat(spare_coarse_lateral, ch, cw, CV_32FC1);
  float lat_hi = 0.0f;
  float lo = std::numeric_limits<float>::infinity(), hi = 0.0f;
  for (int v = 0; v < height; ++v) {
    const float* in = depth_m.ptr<float>(v);
    const uint8_t* ok = valid.ptr<uint8_t>(v);
    const int* hole = hole_fill.empty() ? nullptr : labels.ptr<int>(v);
    const uint8_t* inside = map.inside.ptr<uint8_t>(v);
    float* out = map.depth_m.ptr<float>(v);
    uint8_t* known = map.known.ptr<uint8_t>(v);
    float* lateral = map.lateral_m.ptr<float>(v);
    float* coarse = map.coarse_m.ptr<float>(v / ObstacleMap::kCell);
    cv::Vec2i* coarse_px = map.coarse_px.ptr<cv::Vec2i>(v / ObstacleMap::kCell);
    float* coarse_lat = map.coarse_lateral_m.ptr<float>(v / ObstacleMap::kCell);
    for (int u = 0; u < width; ++u) {
      const float d = in[u];
      float o, l;
      uint8_t k = 0;
      if (!ok[u]) {
        // The obstacle stands where the pixel's ray crosses its depth.
        o = l = hole_fill[hole[u]];
        ++map.num_no_reading;
      } else if (inside[u]) {
        o = l = d;
        k = 1;
      } else {
        o = std::min(d, rim);
        l = d;
      }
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

  constexpr int kB = ObstacleMap::kBlock;
  const int bw = (width + kB - 1) / kB, bh = (height + kB - 1) / kB;
  map.block_min_m = ReusableMat(spare_block_min, bh, bw, CV_32FC1);
  map.block_min_m.setTo(std::numeric_limits<float>::infinity());
  map.block_box_m = ReusableMat(spare_block_box, bh, bw, CV_64FC4);
  map.block_box_m.setTo(cv::Scalar(kInf, -kInf, kInf, -kInf));
  for (int v = 0; v < height; ++v) {
    const float* o = map.depth_m.ptr<float>(v);
    const float* l = map.lateral_m.ptr<float>(v);
    float* bmin = map.block_min_m.ptr<float>(v / kB);
    cv::Vec4d* box = map.block_box_m.ptr<cv::Vec4d>(v / kB);
    const double yn = map.yn[v];
    for (int u = 0; u < width; ++u) {
      const int b = u / kB;
      bmin[b] = std::min(bmin[b], o[u]);
      // The same products as MinDepthUnder's per-pixel test.
      const double x = map.xn[u] * l[u], y = yn * l[u];
      cv::Vec4d& bb = box[b];
      bb[0] = std::min(bb[0], x);
      bb[1] = std::max(bb[1], x);
      bb[2] = std::min(bb[2], y);
      bb[3] = std::max(bb[3], y);
    }
  }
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
  // Scans cells (pixels) [a0, a1] x [b0, b1]; true when a point below stop_below_m was found.
  const auto scan = [&](int a0, int a1, int b0, int b1) {
    for (int iv = b0; iv <= b1; ++iv) {
      const float* row = image.ptr<float>(iv);
      const float* lat =
          coarse ? map.coarse_lateral_m.ptr<float>(iv) : map.lateral_m.ptr<float>(iv);
      const cv::Vec2i* px = coarse ? map.coarse_px.ptr<cv::Vec2i>(iv) : nullptr;
      for (int iu = a0; iu <= a1; ++iu) {
        const float d = row[iu];
        if (!(d >= fnear && d <= ffar && d < fbest)) continue;
        const int u = coarse ? px[iu][0] : iu, v = coarse ? px[iu][1] : iv;
        const double dx = map.xn[u] * lat[iu] - rect.center_m.x;
        const double dy = map.yn[v] * lat[iu] - rect.center_m.y;
        if (std::abs(dx * a.x + dy * a.y) > ha || std::abs(dx * n.x + dy * n.y) > hc) continue;
        fbest = d;
        best = d;
        if (best < stop_below_m) return true;
      }
    }
    return false;
  };
  if (coarse || map.block_min_m.empty()) {
    scan(iu0, iu1, iv0, iv1);
    return best;
  }
  // Full resolution, a block of kBlock x kBlock pixels at a time: a block whose closest pixel is
  // out of the range or no closer than the best so far, or whose points' lateral box lies outside
  // the rectangle, is skipped; one whose box lies inside it and whose pixels are all in range
  // gives its minimum at once. Only blocks across the rectangle's edges are read pixel by pixel.
  // The margin keeps both shortcuts on the safe side of the per-pixel test's rounding.
  constexpr double kMargin = 1e-9;
  constexpr int kB = ObstacleMap::kBlock;
  const double ext_x = std::abs(a.x) * ha + std::abs(n.x) * hc;
  const double ext_y = std::abs(a.y) * ha + std::abs(n.y) * hc;
  for (int by = iv0 / kB; by <= iv1 / kB; ++by) {
    const float* bmin = map.block_min_m.ptr<float>(by);
    const cv::Vec4d* box = map.block_box_m.ptr<cv::Vec4d>(by);
    for (int bx = iu0 / kB; bx <= iu1 / kB; ++bx) {
      const float m = bmin[bx];
      if (!(m <= ffar && m < fbest)) continue;
      const cv::Vec4d& bb = box[bx];
      if (bb[0] - rect.center_m.x > ext_x + kMargin || rect.center_m.x - bb[1] > ext_x + kMargin ||
          bb[2] - rect.center_m.y > ext_y + kMargin || rect.center_m.y - bb[3] > ext_y + kMargin) {
        continue;
      }
      // The box's corners in the rectangle's frame.
      double lo_a = kInf, hi_a = -kInf, lo_n = kInf, hi_n = -kInf;
      for (const double x : {bb[0], bb[1]}) {
        for (const double y : {bb[2], bb[3]}) {
          const double dx = x - rect.center_m.x, dy = y - rect.center_m.y;
          const double sa = dx * a.x + dy * a.y, sn = dx * n.x + dy * n.y;
          lo_a = std::min(lo_a, sa);
          hi_a = std::max(hi_a, sa);
          lo_n = std::min(lo_n, sn);
          hi_n = std::max(hi_n, sn);
        }
      }
      if (lo_a > ha + kMargin || hi_a < -ha - kMargin || lo_n > hc + kMargin ||
          hi_n < -hc - kMargin) {
        continue;
      }
      if (m >= fnear && lo_a >= -ha + kMargin && hi_a <= ha - kMargin && lo_n >= -hc + kMargin &&
          hi_n <= hc - kMargin) {
        fbest = m;
        best = m;
        if (best < stop_below_m) return best;
        continue;
      }
      if (scan(std::max(iu0, bx * kB), std::min(iu1, bx * kB + kB - 1), std::max(iv0, by * kB),
               std::min(iv1, by * kB + kB - 1))) {
        return best;
      }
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
