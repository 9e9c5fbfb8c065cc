#include "dbp/footprint.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "isa.h"
#include "reuse.h"
#include "select.h"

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
  if (hole_reach_px < 0 || hole_reach_px > 16) Bad("hole_reach_px", hole_reach_px, "in [0, 16] px");
}

namespace {

// The p-th quantile (p in [0, 1]) of `values` (valid depths), the element std::nth_element would
// select, by the radix selection of select.h; NaN when empty.
float Quantile(const std::vector<float>& values, double p) {
  if (values.empty()) return std::numeric_limits<float>::quiet_NaN();
  const std::size_t k = std::min(values.size() - 1, static_cast<std::size_t>(p * values.size()));
  thread_local std::vector<uint32_t> keys, hist;
  return internal::KthSmallestPositive(values.data(), values.size(), k, keys, hist);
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

// Runs of equal bytes in the rows of a 0/1 image, for labelling connected components run by run:
// the images have few holes (a real frame's shadows, a few per cent of dropouts), so there are
// far fewer runs than pixels.
struct Runs {
  std::vector<int> begin, end;  // run i covers columns [begin[i], end[i]) of its row
  std::vector<int> row_first;   // the runs of row v are [row_first[v], row_first[v + 1])
  int size() const { return static_cast<int>(begin.size()); }
};

// The first column in [u, n) whose byte differs from `value` (0 or 1), or n.
int SkipEqual(const uint8_t* row, int u, int n, uint8_t value) {
#if defined(__GNUC__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  const uint64_t pattern = 0x0101010101010101ull * value;
  for (; u + 8 <= n; u += 8) {
    uint64_t word;
    std::memcpy(&word, row + u, 8);
    if (const uint64_t diff = word ^ pattern) return u + (__builtin_ctzll(diff) >> 3);
  }
#endif
  while (u < n && row[u] == value) ++u;
  return u;
}

// The runs of `value` in every row of `image` (CV_8UC1 of 0 and 1).
void FindRuns(const cv::Mat& image, uint8_t value, Runs& runs) {
  runs.begin.clear();
  runs.end.clear();
  runs.row_first.assign(image.rows + 1, 0);
  const int n = image.cols;
  for (int v = 0; v < image.rows; ++v) {
    const uint8_t* row = image.ptr<uint8_t>(v);
    runs.row_first[v] = runs.size();
    for (int u = SkipEqual(row, 0, n, 1 - value); u < n;) {
      const int e = SkipEqual(row, u, n, value);
      runs.begin.push_back(u);
      runs.end.push_back(e);
      u = SkipEqual(row, e, n, 1 - value);
    }
  }
  runs.row_first[image.rows] = runs.size();
}

// The runs of the other value: in each row of `width` columns, the gaps before, between and after
// the runs of `runs` (FindRuns of one value), in order.
void GapsOfRuns(const Runs& runs, int width, Runs& gaps) {
  gaps.begin.clear();
  gaps.end.clear();
  const int rows = static_cast<int>(runs.row_first.size()) - 1;
  gaps.row_first.assign(rows + 1, 0);
  for (int v = 0; v < rows; ++v) {
    gaps.row_first[v] = gaps.size();
    int u = 0;
    for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
      if (runs.begin[i] > u) {
        gaps.begin.push_back(u);
        gaps.end.push_back(runs.begin[i]);
      }
      u = runs.end[i];
    }
    if (u < width) {
      gaps.begin.push_back(u);
      gaps.end.push_back(width);
    }
  }
  gaps.row_first[rows] = gaps.size();
}

int FindRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

// Labels the connected components of the runs: root[i] is the smallest run index of run i's
// component. Runs of consecutive rows join when they share a column (4-connectivity) or, with
// `diagonal`, also when they touch at a corner (8-connectivity).
void LabelRuns(const Runs& runs, bool diagonal, std::vector<int>& root) {
  root.resize(runs.size());
  for (int i = 0; i < runs.size(); ++i) root[i] = i;
  const int reach = diagonal ? 1 : 0;
  for (std::size_t v = 1; v + 1 < runs.row_first.size(); ++v) {
    int i = runs.row_first[v - 1], j = runs.row_first[v];
    const int i_end = runs.row_first[v], j_end = runs.row_first[v + 1];
    while (i < i_end && j < j_end) {
      if (runs.begin[i] < runs.end[j] + reach && runs.begin[j] < runs.end[i] + reach) {
        const int a = FindRoot(root, i), b = FindRoot(root, j);
        if (a < b) root[b] = a;
        if (b < a) root[a] = b;
      }
      // The run that ends first touches nothing further along the other row.
      if (runs.end[i] < runs.end[j]) {
        ++i;
      } else {
        ++j;
      }
    }
  }
  for (int i = 0; i < runs.size(); ++i) root[i] = root[root[i]];
}

// std::min and std::max without the references, which the loops below would not vectorise with.
DBP_ALWAYS_INLINE float Min(float a, float b) { return b < a ? b : a; }
DBP_ALWAYS_INLINE float Max(float a, float b) { return a < b ? b : a; }
DBP_ALWAYS_INLINE double Min(double a, double b) { return b < a ? b : a; }
DBP_ALWAYS_INLINE double Max(double a, double b) { return a < b ? b : a; }

// Per column of the image, over the rows of the current cell (c_*) and block (the others).
struct Columns {
  std::vector<float> c_min, c_lat, k_min, o_min, o_max, l_lo, l_hi, r_hi;
  std::vector<int> c_row, k_row;
  std::vector<double> y_lo, y_hi;
  std::vector<uint64_t> c_key, k_key;  // FirstClosestKeys of c_* and k_*
  void Resize(int width) {
    c_key.resize(width);
    k_key.resize(width);
    for (std::vector<float>* a : {&c_min, &c_lat, &k_min, &o_min, &o_max, &l_lo, &l_hi, &r_hi}) {
      a->resize(width);
    }
    c_row.resize(width);
    k_row.resize(width);
    y_lo.resize(width);
    y_hi.resize(width);
  }
};

// The row loops of MapRowsBody, as functions of their own: with their restrict-qualified
// arguments they vectorise, inside the body they did not.
DBP_ALWAYS_INLINE void RowImages(const float* __restrict in, const uint8_t* __restrict ok,
                                 const uint8_t* __restrict inside, int width, float rim,
                                 float* __restrict out, float* __restrict lateral,
                                 uint8_t* __restrict known) {
  for (int u = 0; u < width; ++u) {
    const float d = in[u];
    out[u] = inside[u] ? d : Min(d, rim);
    lateral[u] = d;
    known[u] = ok[u] & inside[u];
  }
}

DBP_ALWAYS_INLINE void RowCells(const float* __restrict out, const float* __restrict lateral,
                                int width, int v, float* __restrict c_min,
                                float* __restrict c_lat, int* __restrict c_row) {
  for (int u = 0; u < width; ++u) {
    const bool closer = out[u] < c_min[u];
    c_min[u] = closer ? out[u] : c_min[u];
    c_lat[u] = closer ? lateral[u] : c_lat[u];
    c_row[u] = closer ? v : c_row[u];
  }
}

// RowCells over the known pixels only.
DBP_ALWAYS_INLINE void RowKnownCells(const float* __restrict out, const uint8_t* __restrict known,
                                     int width, int v, float* __restrict k_min,
                                     int* __restrict k_row) {
  for (int u = 0; u < width; ++u) {
    const float d = known[u] ? out[u] : std::numeric_limits<float>::infinity();
    const bool closer = d < k_min[u];
    k_min[u] = closer ? d : k_min[u];
    k_row[u] = closer ? v : k_row[u];
  }
}

// The first closest pixel in raster order of each cell: the closest column value, then the first
// row, then the first column among equals. As one integer per column (the value's bits, which
// order positive floats and +inf as the floats do, then the row, then the column's place in its
// cell), so that the smallest key of a cell is its first closest pixel and no branch depends on
// the data (the old comparison's branches were the rows' hottest instructions in the profile).
// The values are obstacle depths, positive or +inf. The keys of a whole row of cells are formed
// in one loop, which vectorises.
DBP_ALWAYS_INLINE void FirstClosestKeys(const float* __restrict c_min, const int* __restrict c_row,
                                        int width, uint64_t* __restrict key) {
  for (int u = 0; u < width; ++u) {
    uint32_t bits;
    std::memcpy(&bits, &c_min[u], sizeof bits);
    key[u] = (static_cast<uint64_t>(bits) << 32) |
             (static_cast<uint64_t>(static_cast<uint32_t>(c_row[u])) << 8) |
             static_cast<uint64_t>(u % ObstacleMap::kCell);
  }
}

// The first closest column of the cell whose columns are [u0, u1), from FirstClosestKeys' keys.
DBP_ALWAYS_INLINE int FirstClosestOfKeys(const uint64_t* key, int u0, int u1) {
  uint64_t best = std::numeric_limits<uint64_t>::max();
  for (int u = u0; u < u1; ++u) best = key[u] < best ? key[u] : best;
  return u0 + static_cast<int>(best & 0xFF);
}

DBP_ALWAYS_INLINE void RowBlocks(const float* __restrict out, const float* __restrict lateral,
                                 int width, double yn, float* __restrict o_min,
                                 float* __restrict o_max, float* __restrict l_lo,
                                 float* __restrict l_hi, float* __restrict r_hi,
                                 double* __restrict y_lo, double* __restrict y_hi) {
  for (int u = 0; u < width; ++u) {
    o_min[u] = Min(o_min[u], out[u]);
    o_max[u] = Max(o_max[u], out[u]);
    l_lo[u] = Min(l_lo[u], lateral[u]);
    l_hi[u] = Max(l_hi[u], lateral[u]);
    r_hi[u] = Max(r_hi[u], lateral[u] > out[u] ? lateral[u] : 0.0f);
    const double y = yn * lateral[u];
    y_lo[u] = Min(y_lo[u], y);
    y_hi[u] = Max(y_hi[u], y);
  }
}

// The map's images, coarse cells and blocks from the readings (`valid` after the speckles), the
// holes' runs and their fill, one row at a time. Per row only elementwise loops run (they
// vectorise); each cell and block is settled from its columns once its last row is done.
//
// - Cells: the closest pixel, the first in raster order among equals: per column the closest
//   value and the first row that has it, then per cell the closest column value, the first row
//   and then the first column among equals.
// - Blocks: per column the extremes of the obstacle depth and of the lateral depth, and of the
//   products yn[v] * lateral; the products xn[u] * lateral are formed from each column's extreme
//   lateral depths at the end, since a correctly rounded product is monotonic in each factor
//   (the same doubles as per pixel).
// Compiled for each instruction set (isa.h): only comparisons, selects and plain products, no
// product is added to anything, so no width and no fused multiply-add can round differently.
DBP_ALWAYS_INLINE void MapRowsBody(const cv::Mat& depth_m, const cv::Mat& valid, const Runs& holes,
                                   const std::vector<int>& run_start,
                                   const std::vector<float>& hole_fill, float rim, ObstacleMap& map,
                                   Columns& col) {
  constexpr int kC = ObstacleMap::kCell;
  constexpr int kB = ObstacleMap::kBlock;
  constexpr float kFloatInf = std::numeric_limits<float>::infinity();
  const int width = depth_m.cols, height = depth_m.rows;
  const int cw = map.coarse_m.cols, bw = map.block_min_m.cols;
  float* __restrict k_min = col.k_min.data();
  int* __restrict k_row = col.k_row.data();
  float* __restrict c_min = col.c_min.data();
  float* __restrict c_lat = col.c_lat.data();
  int* __restrict c_row = col.c_row.data();
  float* __restrict o_min = col.o_min.data();
  float* __restrict o_max = col.o_max.data();
  float* __restrict l_lo = col.l_lo.data();
  float* __restrict l_hi = col.l_hi.data();
  float* __restrict r_hi = col.r_hi.data();
  double* __restrict y_lo = col.y_lo.data();
  double* __restrict y_hi = col.y_hi.data();
  uint64_t* __restrict c_key = col.c_key.data();
  uint64_t* __restrict k_key = col.k_key.data();
  float lo = kFloatInf, hi = 0.0f, lat_hi = 0.0f, raised_hi = 0.0f;
  for (int v = 0; v < height; ++v) {
    const float* __restrict in = depth_m.ptr<float>(v);
    const uint8_t* __restrict ok = valid.ptr<uint8_t>(v);
    const uint8_t* __restrict inside = map.inside.ptr<uint8_t>(v);
    float* __restrict out = map.depth_m.ptr<float>(v);
    float* __restrict lateral = map.lateral_m.ptr<float>(v);
    uint8_t* __restrict known = map.known.ptr<uint8_t>(v);
    RowImages(in, ok, inside, width, rim, out, lateral, known);
    if (!hole_fill.empty()) {
      // A pixel without a reading: its obstacle depth and the depth at which it stands laterally.
      for (int i = holes.row_first[v]; i < holes.row_first[v + 1]; ++i) {
        const float* f = hole_fill.data() + 2 * run_start[i];
        for (int u = holes.begin[i]; u < holes.end[i]; ++u, f += 2) {
          out[u] = f[0];
          lateral[u] = f[1];
        }
        map.num_no_reading += holes.end[i] - holes.begin[i];
      }
    }
    // A cell's or block's first row starts its columns afresh.
    if (v % kC == 0) {
      std::fill(c_min, c_min + width, kFloatInf);
      std::fill(k_min, k_min + width, kFloatInf);
      std::fill(k_row, k_row + width, v);
    }
    RowCells(out, lateral, width, v, c_min, c_lat, c_row);
    RowKnownCells(out, known, width, v, k_min, k_row);
    if (v % kB == 0) {
      std::fill(o_min, o_min + width, kFloatInf);
      std::fill(o_max, o_max + width, 0.0f);
      std::fill(l_lo, l_lo + width, kFloatInf);
      std::fill(l_hi, l_hi + width, 0.0f);
      std::fill(r_hi, r_hi + width, 0.0f);
      std::fill(y_lo, y_lo + width, kInf);
      std::fill(y_hi, y_hi + width, -kInf);
    }
    RowBlocks(out, lateral, width, map.yn[v], o_min, o_max, l_lo, l_hi, r_hi, y_lo, y_hi);
    if (v % kC == kC - 1 || v == height - 1) {
      float* coarse = map.coarse_m.ptr<float>(v / kC);
      cv::Vec2i* coarse_px = map.coarse_px.ptr<cv::Vec2i>(v / kC);
      float* coarse_lat = map.coarse_lateral_m.ptr<float>(v / kC);
      float* coarse_known = map.coarse_known_m.ptr<float>(v / kC);
      cv::Vec2i* coarse_known_px = map.coarse_known_px.ptr<cv::Vec2i>(v / kC);
      FirstClosestKeys(c_min, c_row, width, c_key);
      FirstClosestKeys(k_min, k_row, width, k_key);
      for (int c = 0; c < cw; ++c) {
        const int u0 = c * kC, u1 = std::min(width, (c + 1) * kC);
        const int best = FirstClosestOfKeys(c_key, u0, u1);
        coarse[c] = c_min[best];
        coarse_px[c] = cv::Vec2i(best, c_row[best]);
        coarse_lat[c] = c_lat[best];
        const int k = FirstClosestOfKeys(k_key, u0, u1);
        const bool any = k_min[k] < kFloatInf;
        coarse_known[c] = k_min[k];
        coarse_known_px[c] = any ? cv::Vec2i(k, k_row[k]) : cv::Vec2i(-1, -1);
      }
    }
    if (v % kB == kB - 1 || v == height - 1) {
      float* bmin = map.block_min_m.ptr<float>(v / kB);
      cv::Vec4d* box = map.block_box_m.ptr<cv::Vec4d>(v / kB);
      for (int b = 0; b < bw; ++b) {
        float m = kFloatInf;
        double x0 = kInf, x1 = -kInf, y0 = kInf, y1 = -kInf;
        for (int u = b * kB; u < std::min(width, (b + 1) * kB); ++u) {
          m = Min(m, o_min[u]);
          hi = Max(hi, o_max[u]);
          lat_hi = Max(lat_hi, l_hi[u]);
          raised_hi = Max(raised_hi, r_hi[u]);
          const double xn = map.xn[u];
          x0 = Min(x0, xn * (xn >= 0.0 ? l_lo[u] : l_hi[u]));
          x1 = Max(x1, xn * (xn >= 0.0 ? l_hi[u] : l_lo[u]));
          y0 = Min(y0, y_lo[u]);
          y1 = Max(y1, y_hi[u]);
        }
        bmin[b] = m;
        box[b] = cv::Vec4d(x0, x1, y0, y1);
        lo = Min(lo, m);
      }
    }
  }
  map.min_depth_m = lo;
  map.max_depth_m = hi;
  map.max_lateral_m = lat_hi;
  map.max_raised_lateral_m = raised_hi;
}

void MapRows(const cv::Mat& depth_m, const cv::Mat& valid, const Runs& holes,
             const std::vector<int>& run_start, const std::vector<float>& hole_fill, float rim,
             ObstacleMap& map, Columns& col) {
  MapRowsBody(depth_m, valid, holes, run_start, hole_fill, rim, map, col);
}

#if DBP_HAVE_X86_KERNELS
__attribute__((target("avx2"))) void MapRowsAvx2(const cv::Mat& depth_m, const cv::Mat& valid,
                                                 const Runs& holes,
                                                 const std::vector<int>& run_start,
                                                 const std::vector<float>& hole_fill, float rim,
                                                 ObstacleMap& map, Columns& col) {
  MapRowsBody(depth_m, valid, holes, run_start, hole_fill, rim, map, col);
}

__attribute__((target("avx512f"))) void MapRowsAvx512(const cv::Mat& depth_m, const cv::Mat& valid,
                                                      const Runs& holes,
                                                      const std::vector<int>& run_start,
                                                      const std::vector<float>& hole_fill,
                                                      float rim, ObstacleMap& map, Columns& col) {
  MapRowsBody(depth_m, valid, holes, run_start, hole_fill, rim, map, col);
}
#endif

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
      spare_coarse, spare_coarse_px, spare_coarse_lateral, spare_coarse_known,
      spare_coarse_known_px, spare_block_min, spare_block_box;
  thread_local Runs runs;
  thread_local std::vector<int> root;
  map.inside = ReusableMat(spare_inside, height, width, CV_8UC1);
  cv::Mat valid = ReusableMat(spare_valid, height, width, CV_8UC1);
  int num_valid = 0;
  for (int v = 0; v < height; ++v) {
    const float* in = depth_m.ptr<float>(v);
    uint8_t* inside = map.inside.ptr<uint8_t>(v);
    uint8_t* ok = valid.ptr<uint8_t>(v);
    if (whole_image) {
      std::memset(inside, 1, width);
    } else {
      std::memset(inside, 0, width);
      if (!workspace.roi || (v >= workspace.roi->y && v < workspace.roi->y + workspace.roi->height)) {
        const int u0 = workspace.roi ? workspace.roi->x : 0;
        const int u1 = workspace.roi ? workspace.roi->x + workspace.roi->width : width;
        const uint8_t* mask = workspace.mask.empty() ? nullptr : workspace.mask.ptr<uint8_t>(v);
        for (int u = u0; u < u1; ++u) inside[u] = mask == nullptr || mask[u] != 0;
      }
    }
    // Bitwise & (not &&), so that the loop vectorises.
    int count = 0;
    for (int u = 0; u < width; ++u) {
      const uint8_t good = (in[u] > 0.0f) & (in[u] < std::numeric_limits<float>::infinity());
      ok[u] = good;
      count += good;
    }
    num_valid += count;
  }

  // Where the image has no reading (docs/algorithm.md, "DBP+"): what is there depends on the
  // hole. First, a patch of readings that holes surround on every side and that is smaller than
  // a finger pad (finger_width_m x finger_thickness_m) is no surface the gripper could rely on:
  // on a real sensor such patches are flying or specular pixels. It becomes part of the hole.
  // The components are labelled run by run (Runs); the areas are summed pixel by pixel in raster
  // order, the order of the per-pixel labelling they replace.
  // The obstacle depth and the lateral depth of every pixel without a reading, run by run: run
  // i's pixels are the pairs from hole_fill[2 run_start[i]] on.
  thread_local std::vector<float> hole_fill;
  thread_local std::vector<int> run_start;
  hole_fill.clear();
  if (num_valid < width * height) {
    bool speckles = false;  // whether any patch of readings joined the holes
    FindRuns(valid, 1, runs);
    LabelRuns(runs, false, root);
    const int n = runs.size();
    std::vector<char> at_border(n, 0);
    int num_components = 0;
    for (int v = 0; v < height; ++v) {
      for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
        num_components += root[i] == i;
        if (v == 0 || v == height - 1 || runs.begin[i] == 0 || runs.end[i] == width) {
          at_border[root[i]] = 1;
        }
      }
    }
    if (num_components > 1) {
      const double pad_m2 = options.finger_width_m * options.finger_thickness_m;
      const double per_px = 1.0 / (intrinsics.fx * intrinsics.fy);
      std::vector<double> area(n, 0.0);
      bool any = false;
      for (int v = 0; v < height; ++v) {
        const float* in = depth_m.ptr<float>(v);
        for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
          const int r = root[i];
          if (at_border[r]) continue;
          any = true;
          for (int u = runs.begin[i]; u < runs.end[i]; ++u) {
            area[r] += static_cast<double>(in[u]) * in[u] * per_px;
          }
        }
      }
      if (any) {
        for (int v = 0; v < height; ++v) {
          uint8_t* ok = valid.ptr<uint8_t>(v);
          for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
            const int r = root[i];
            if (!at_border[r] && area[r] < pad_m2) {
              std::memset(ok + runs.begin[i], 0, runs.end[i] - runs.begin[i]);
              speckles = true;
            }
          }
        }
      }
    }
    // Then each hole (8-connected pixels without a reading). One that reaches the image's border
    // or leaves the workspace may hide a wall or the outside of the container: an obstacle at the
    // rim. One enclosed by readings inside the workspace is a shadow beside a depth edge (the
    // surface the camera looks at there is the far side of the edge) or a dropout on one surface:
    // an obstacle at the deepest reading on its border.
    // Without speckles the holes' runs are the gaps between the readings' runs.
    if (speckles) {
      FindRuns(valid, 0, runs);
    } else {
      thread_local Runs gaps;
      GapsOfRuns(runs, width, gaps);
      std::swap(runs, gaps);
    }
    LabelRuns(runs, true, root);
    const int h = runs.size();
    std::vector<char> open(h, 0);
    std::vector<float> deepest(h, 0.0f);
    for (int v = 0; v < height; ++v) {
      const uint8_t* inside = map.inside.ptr<uint8_t>(v);
      const float* in = depth_m.ptr<float>(v);
      const uint8_t* above = v > 0 ? valid.ptr<uint8_t>(v - 1) : nullptr;
      const uint8_t* below = v + 1 < height ? valid.ptr<uint8_t>(v + 1) : nullptr;
      const float* in_above = v > 0 ? depth_m.ptr<float>(v - 1) : nullptr;
      const float* in_below = v + 1 < height ? depth_m.ptr<float>(v + 1) : nullptr;
      for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
        const int r = root[i], b = runs.begin[i], e = runs.end[i];
        char& o = open[r];
        float& deep = deepest[r];
        if (v == 0 || v == height - 1 || b == 0 || e == width) o = 1;
        // The 4-neighbours with a reading border the hole: the run's two ends, and the pixels
        // above and below it.
        if (b > 0) deep = std::max(deep, in[b - 1]);
        if (e < width) deep = std::max(deep, in[e]);
        for (int u = b; u < e; ++u) {
          if (!inside[u]) o = 1;
          if (above != nullptr && above[u]) deep = std::max(deep, in_above[u]);
          if (below != nullptr && below[u]) deep = std::max(deep, in_below[u]);
        }
      }
    }
    std::vector<float> fill(h);
    for (int i = 0; i < h; ++i) {
      if (root[i] == i) fill[i] = open[i] || deepest[i] <= 0.0f ? rim : deepest[i];
    }
    // In an open hole, a pixel with readings within hole_reach_px (along both axes; inside the
    // workspace, readings inside it) is a dropout beside them, not a view of something unseen:
    // it stands where the deepest of them stands, as an enclosed hole does at the deepest reading
    // on its border, and outside the workspace it rises to the rim there, as a reading does. A
    // real sensor loses pixels along every depth step, and chains of them join the pile's holes
    // to the outside and run along the walls' edges, where an obstacle at the rim placed on the
    // pixel's ray stands over the bin's interior. What lies farther from every reading stays at
    // the rim on its ray.
    const int reach = options.hole_reach_px;
    run_start.resize(h);
    int total = 0;
    for (int i = 0; i < h; ++i) {
      run_start[i] = total;
      total += runs.end[i] - runs.begin[i];
    }
    hole_fill.resize(2 * static_cast<std::size_t>(total));
    for (int v = 0; v < height; ++v) {
      const uint8_t* inside = map.inside.ptr<uint8_t>(v);
      const int v0 = std::max(0, v - reach), v1 = std::min(height - 1, v + reach);
      for (int i = runs.row_first[v]; i < runs.row_first[v + 1]; ++i) {
        const int r = root[i], b = runs.begin[i], e = runs.end[i];
        float* out = hole_fill.data() + 2 * static_cast<std::size_t>(run_start[i]);
        for (int u = b; u < e; ++u, out += 2) {
          out[0] = out[1] = fill[r];
          if (!open[r] || reach == 0) continue;
          const bool in = inside[u] != 0;
          const int u0 = std::max(0, u - reach), u1 = std::min(width - 1, u + reach);
          float deep = 0.0f;
          for (int y = v0; y <= v1; ++y) {
            const float* d = depth_m.ptr<float>(y);
            const uint8_t* ok = valid.ptr<uint8_t>(y);
            const uint8_t* ws = map.inside.ptr<uint8_t>(y);
            for (int x = u0; x <= u1; ++x) {
              if (ok[x] && (ws[x] || !in)) deep = std::max(deep, d[x]);
            }
          }
          if (deep > 0.0f) {
            out[0] = in ? deep : std::min(deep, rim);
            out[1] = deep;
          }
        }
      }
    }
  }

  map.depth_m = ReusableMat(spare_depth, height, width, CV_32FC1);
  map.known = ReusableMat(spare_known, height, width, CV_8UC1);
  map.lateral_m = ReusableMat(spare_lateral, height, width, CV_32FC1);
  constexpr int kC = ObstacleMap::kCell;
  constexpr int kB = ObstacleMap::kBlock;
  const int cw = (width + kC - 1) / kC, ch = (height + kC - 1) / kC;
  const int bw = (width + kB - 1) / kB, bh = (height + kB - 1) / kB;
  map.coarse_m = ReusableMat(spare_coarse, ch, cw, CV_32FC1);
  map.coarse_px = ReusableMat(spare_coarse_px, ch, cw, CV_32SC2);
  map.coarse_lateral_m = ReusableMat(spare_coarse_lateral, ch, cw, CV_32FC1);
  map.coarse_known_m = ReusableMat(spare_coarse_known, ch, cw, CV_32FC1);
  map.coarse_known_px = ReusableMat(spare_coarse_known_px, ch, cw, CV_32SC2);
  map.block_min_m = ReusableMat(spare_block_min, bh, bw, CV_32FC1);
  map.block_box_m = ReusableMat(spare_block_box, bh, bw, CV_64FC4);
  map.xn.resize(width);
  map.yn.resize(height);
  for (int u = 0; u < width; ++u) map.xn[u] = (u - intrinsics.cx) / intrinsics.fx;
  for (int v = 0; v < height; ++v) map.yn[v] = (v - intrinsics.cy) / intrinsics.fy;
  thread_local Columns columns;
  columns.Resize(width);
  switch (internal::BestIsa()) {
#if DBP_HAVE_X86_KERNELS
    case internal::Isa::kAvx512:
      MapRowsAvx512(depth_m, valid, runs, run_start, hole_fill, rim, map, columns);
      break;
    case internal::Isa::kAvx2:
      MapRowsAvx2(depth_m, valid, runs, run_start, hole_fill, rim, map, columns);
      break;
#endif
    default:
      MapRows(depth_m, valid, runs, run_start, hole_fill, rim, map, columns);
  }
  return map;
}

namespace {

// The per-pixel test of MinDepthUnder's scan: a depth in [near, far] and closer than the best so
// far, a lateral point inside the rectangle (centre c, axis a, normal n, half sizes ha, hc).
struct PixelTest {
  double cx, cy, ax, ay, nx, ny, ha, hc;
  float near, far;
};

// Which rows of an edge block hold a pixel that may pass the test with `best` the best so far:
// rows [v0, v0 + rows) of columns [u0, u0 + width), width <= kBlock, with u0 + kBlock within the
// image (so that every row is read kBlock wide, the extra columns masked off). A row whose flag
// is 0 holds none (the best only falls along a scan, which passes fewer); one whose flag is 1 is
// read pixel by pixel. The same products and sums as the scan (the file is compiled without
// contraction), so every instruction set flags the same rows. Compiled for each (isa.h).
DBP_ALWAYS_INLINE void CandidateRowsBody(const ObstacleMap& map, const PixelTest& t, float best,
                                         int u0, int width, int v0, int rows,
                                         uint8_t* __restrict flags) {
  constexpr int kB = ObstacleMap::kBlock;
  const double* __restrict xn = map.xn.data() + u0;
  for (int r = 0; r < rows; ++r) {
    const float* __restrict d = map.depth_m.ptr<float>(v0 + r) + u0;
    const float* __restrict lat = map.lateral_m.ptr<float>(v0 + r) + u0;
    const double yn = map.yn[v0 + r];
    int any = 0;
    for (int j = 0; j < kB; ++j) {
      const double l = lat[j];
      const double dx = xn[j] * l - t.cx, dy = yn * l - t.cy;
      const double along = dx * t.ax + dy * t.ay, across = dx * t.nx + dy * t.ny;
      any |= (j < width) & (d[j] >= t.near) & (d[j] <= t.far) & (d[j] < best) &
             !(std::abs(along) > t.ha) & !(std::abs(across) > t.hc);
    }
    flags[r] = static_cast<uint8_t>(any);
  }
}

void CandidateRows(const ObstacleMap& map, const PixelTest& t, float best, int u0, int width,
                   int v0, int rows, uint8_t* flags) {
  CandidateRowsBody(map, t, best, u0, width, v0, rows, flags);
}

#if DBP_HAVE_X86_KERNELS
__attribute__((target("avx2"))) void CandidateRowsAvx2(const ObstacleMap& map, const PixelTest& t,
                                                       float best, int u0, int width, int v0,
                                                       int rows, uint8_t* flags) {
  CandidateRowsBody(map, t, best, u0, width, v0, rows, flags);
}

__attribute__((target("avx512f"))) void CandidateRowsAvx512(const ObstacleMap& map,
                                                            const PixelTest& t, float best, int u0,
                                                            int width, int v0, int rows,
                                                            uint8_t* flags) {
  CandidateRowsBody(map, t, best, u0, width, v0, rows, flags);
}
#endif

using CandidateRowsFn = void (*)(const ObstacleMap&, const PixelTest&, float, int, int, int, int,
                                 uint8_t*);
CandidateRowsFn CandidateRowsFor(internal::Isa isa) {
  switch (isa) {
#if DBP_HAVE_X86_KERNELS
    case internal::Isa::kAvx512:
      return CandidateRowsAvx512;
    case internal::Isa::kAvx2:
      return CandidateRowsAvx2;
#endif
    default:
      return CandidateRows;
  }
}

}  // namespace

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
  // A pixel's point lies laterally at its lateral depth, which is its obstacle depth, or more
  // for the raised pixels (a wall outside the workspace seen deeper than the rim).
  const double lateral_far =
      std::min(map.max_lateral_m, std::max(far_m, map.max_raised_lateral_m));
  for (const double d : {near_m, lateral_far}) {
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
  // Whether the point of pixel (u, v) at lateral depth l lies inside the rectangle.
  const auto inside = [&](int u, int v, double l) {
    const double dx = map.xn[u] * l - rect.center_m.x;
    const double dy = map.yn[v] * l - rect.center_m.y;
    return !(std::abs(dx * a.x + dy * a.y) > ha || std::abs(dx * n.x + dy * n.y) > hc);
  };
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
        if (!inside(u, v, lat[iu])) continue;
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
  // With a stop, first the surface under the rectangle's centre: the pixel that sees the centre
  // at the stop depth, then the one that sees it at the lateral depth read there, three times at
  // most. A point of it below the stop (the per-pixel test of `scan`) is returned at once, as the
  // scan would return the first it finds; on a finger over an object this settles the call
  // without reading a block.
  if (stop_below_m > near_m) {
    double probe = std::min(stop_below_m, far_m);
    int last_u = -1, last_v = -1;
    for (int i = 0; i < 3; ++i) {
      // Any pixel will do (the test below is exact), so the nearest one is found by truncation.
      const double pu = k.cx + k.fx * rect.center_m.x / probe + 0.5;
      const double pv = k.cy + k.fy * rect.center_m.y / probe + 0.5;
      if (!(pu >= 0.0 && pv >= 0.0 && pu < image.cols && pv < image.rows)) break;
      const int u = static_cast<int>(pu), v = static_cast<int>(pv);
      if (u == last_u && v == last_v) break;
      last_u = u;
      last_v = v;
      const float d = map.depth_m.ptr<float>(v)[u];
      const float l = map.lateral_m.ptr<float>(v)[u];
      if (d >= fnear && d <= ffar && d < stop_below_m && inside(u, v, l)) return d;
      if (!(l > 0.0f)) break;
      probe = l;
    }
  }
  // Full resolution, a block of kBlock x kBlock pixels at a time: a block whose closest pixel is
  // out of the range or no closer than the best so far, or whose points' lateral box lies outside
  // the rectangle, is skipped; one whose box lies inside it and whose pixels are all in range
  // gives its minimum at once. Only blocks across the rectangle's edges are read pixel by pixel,
  // after the others. The margin keeps both shortcuts on the safe side of the per-pixel test's
  // rounding.
  struct EdgeBlock {
    float min_m;
    int by, bx;
  };
  thread_local std::vector<EdgeBlock> edges;
  edges.clear();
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
      edges.push_back({m, by, bx});
    }
  }
  // The blocks across the edges, closest first (then in raster order): once the best so far is
  // no farther than a block's closest pixel, that block and every later one are skipped. Most
  // calls read one or two of them, so each next one is selected rather than all sorted.
  const auto first = [](const EdgeBlock& x, const EdgeBlock& y) {
    return x.min_m != y.min_m ? x.min_m < y.min_m : x.by != y.by ? x.by < y.by : x.bx < y.bx;
  };
  // Each edge block's rows are first tested kBlock pixels at a time (CandidateRows); only the
  // rows that may hold a passing pixel are scanned.
  const CandidateRowsFn candidate_rows = CandidateRowsFor(internal::BestIsa());
  const PixelTest test{rect.center_m.x, rect.center_m.y, a.x, a.y, n.x, n.y, ha, hc, fnear, ffar};
  for (auto next = edges.begin(); next != edges.end(); ++next) {
    std::iter_swap(next, std::min_element(next, edges.end(), first));
    const EdgeBlock& e = *next;
    if (!(e.min_m < fbest)) break;
    const int a0 = std::max(iu0, e.bx * kB), a1 = std::min(iu1, e.bx * kB + kB - 1);
    const int b0 = std::max(iv0, e.by * kB), b1 = std::min(iv1, e.by * kB + kB - 1);
    if (a0 + kB > image.cols) {
      if (scan(a0, a1, b0, b1)) return best;
      continue;
    }
    uint8_t flags[kB];
    candidate_rows(map, test, fbest, a0, a1 - a0 + 1, b0, b1 - b0 + 1, flags);
    for (int iv = b0; iv <= b1; ++iv) {
      if (flags[iv - b0] && scan(a0, a1, iv, iv)) return best;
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
