#include "dbp/candidates.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "candidates_internal.h"
#include "isa.h"
#include "reuse.h"
#include "select.h"

namespace dbp {
namespace {

// Nonzero when a label is neither -1 nor in [0, num_clusters) or a pixel lies outside the
// width x height image. An integer (not bool) reduction, so that the loops vectorise; compiled
// for several instruction sets (integer comparisons only, the same answer in each).
DBP_ALWAYS_INLINE unsigned AnyOutOfRangeBody(const int* labels, const cv::Point* points, size_t n,
                                             unsigned num_clusters, unsigned width,
                                             unsigned height) {
  unsigned bad = 0;
  for (size_t i = 0; i < n; ++i) {
    // -1 maps to 0 and [0, num_clusters) to [1, num_clusters]; other labels lie above.
    bad |= static_cast<unsigned>(static_cast<unsigned>(labels[i]) + 1u > num_clusters);
  }
  for (size_t i = 0; i < n; ++i) {
    bad |= static_cast<unsigned>(static_cast<unsigned>(points[i].x) >= width) |
           static_cast<unsigned>(static_cast<unsigned>(points[i].y) >= height);
  }
  return bad;
}

unsigned AnyOutOfRange(const int* labels, const cv::Point* points, size_t n, unsigned num_clusters,
                       unsigned width, unsigned height) {
  return AnyOutOfRangeBody(labels, points, n, num_clusters, width, height);
}

#if DBP_HAVE_X86_KERNELS
__attribute__((target("avx2"))) unsigned AnyOutOfRangeAvx2(const int* labels,
                                                           const cv::Point* points, size_t n,
                                                           unsigned num_clusters, unsigned width,
                                                           unsigned height) {
  return AnyOutOfRangeBody(labels, points, n, num_clusters, width, height);
}

__attribute__((target("avx512f"))) unsigned AnyOutOfRangeAvx512(const int* labels,
                                                                const cv::Point* points,
                                                                size_t n, unsigned num_clusters,
                                                                unsigned width, unsigned height) {
  return AnyOutOfRangeBody(labels, points, n, num_clusters, width, height);
}
#endif

// Shared checks of a (PixelSet, Clusters) pair: matching lengths, labels in range, pixels inside
// the image and valid depths.
void ValidatePair(const PixelSet& pixels, const Clusters& clusters) {
  const size_t n = pixels.pixels.size();
  if (pixels.depth_m.size() != n) {
    std::ostringstream os;
    os << "candidates: pixels.depth_m has " << pixels.depth_m.size()
       << " entries but pixels.pixels has " << n;
    throw std::invalid_argument(os.str());
  }
  if (clusters.labels.size() != n) {
    std::ostringstream os;
    os << "candidates: clusters.labels has " << clusters.labels.size()
       << " entries but pixels.pixels has " << n;
    throw std::invalid_argument(os.str());
  }
  if (clusters.num_clusters < 0) {
    std::ostringstream os;
    os << "candidates: clusters.num_clusters must be >= 0, got " << clusters.num_clusters;
    throw std::invalid_argument(os.str());
  }
  if (pixels.width < 0 || pixels.height < 0) {
    std::ostringstream os;
    os << "candidates: pixels image size must be non-negative, got " << pixels.width << " x "
       << pixels.height;
    throw std::invalid_argument(os.str());
  }
  // One branch-free pass decides whether anything is wrong; only then is the first culprit
  // looked for, in the order of the checks below.
  const unsigned num_clusters = static_cast<unsigned>(clusters.num_clusters);
  const unsigned width = static_cast<unsigned>(pixels.width);
  const unsigned height = static_cast<unsigned>(pixels.height);
  unsigned bad = 0;
  switch (internal::BestIsa()) {
#if DBP_HAVE_X86_KERNELS
    case internal::Isa::kAvx512:
      bad = AnyOutOfRangeAvx512(clusters.labels.data(), pixels.pixels.data(), n, num_clusters,
                                width, height);
      break;
    case internal::Isa::kAvx2:
      bad = AnyOutOfRangeAvx2(clusters.labels.data(), pixels.pixels.data(), n, num_clusters,
                              width, height);
      break;
#endif
    default:
      bad = AnyOutOfRange(clusters.labels.data(), pixels.pixels.data(), n, num_clusters, width,
                          height);
  }
  if (bad == 0) return;
  for (size_t i = 0; i < n; ++i) {
    const int l = clusters.labels[i];
    if (l != Clusters::kNoise && (l < 0 || l >= clusters.num_clusters)) {
      std::ostringstream os;
      os << "candidates: clusters.labels[" << i << "] must be -1 or in [0, "
         << clusters.num_clusters << "), got " << l;
      throw std::invalid_argument(os.str());
    }
    const cv::Point& p = pixels.pixels[i];
    if (p.x < 0 || p.y < 0 || p.x >= pixels.width || p.y >= pixels.height) {
      std::ostringstream os;
      os << "candidates: pixels.pixels[" << i << "] = (" << p.x << ", " << p.y
         << ") is outside the " << pixels.width << " x " << pixels.height << " image";
      throw std::invalid_argument(os.str());
    }
  }
}

bool RasterLess(const cv::Point& a, const cv::Point& b) {
  return a.y != b.y ? a.y < b.y : a.x < b.x;
}


// DescribeRegions after ValidatePair.
std::vector<Region> DescribeValidated(const PixelSet& pixels, const Clusters& clusters) {
  const int num_clusters = clusters.num_clusters;
  std::vector<Region> regions(num_clusters);
  for (int id = 0; id < num_clusters; ++id) regions[id].id = id;
  // Members bucketed by cluster in one flat array (noise in bucket 0, cluster l in l + 1), then
  // copied out. Labels come in long runs (rows of one cluster), so the counters of the current
  // run live in registers: incrementing a counter in memory for every point would make each
  // point wait for the store of the previous one.
  const size_t n = pixels.pixels.size();
  std::vector<int> start(static_cast<size_t>(num_clusters) + 2, 0);
  bool bad_depth = false;
  {
    int run_label = Clusters::kNoise, run = 0;
    for (size_t i = 0; i < n; ++i) {
      const int l = clusters.labels[i];
      if (l != run_label) {
        start[run_label + 2] += run;
        run_label = l;
        run = 0;
      }
      ++run;
      bad_depth |= (l != Clusters::kNoise) & !IsValidDepth(pixels.depth_m[i]);
    }
    start[run_label + 2] += run;
  }
  if (bad_depth) {
    for (size_t i = 0; i < n; ++i) {
      if (clusters.labels[i] != Clusters::kNoise && !IsValidDepth(pixels.depth_m[i])) {
        std::ostringstream os;
        os << "candidates: pixels.depth_m[" << i << "] = " << pixels.depth_m[i]
           << " is not a valid depth (must be finite and > 0)";
        throw std::invalid_argument(os.str());
      }
    }
  }
  for (size_t b = 2; b < start.size(); ++b) start[b] += start[b - 1];
  // Scratch arrays live on per thread: allocated afresh, they would touch new pages for every
  // frame once the allocator has handed freed memory back to the system.
  thread_local std::vector<int> flat;
  thread_local std::vector<float> depths;
  thread_local std::vector<uint32_t> keys, hist;
  flat.resize(n);
  {
    int run_label = Clusters::kNoise, next = start[0];
    for (size_t i = 0; i < n; ++i) {
      const int l = clusters.labels[i];
      if (l != run_label) {
        start[run_label + 1] = next;
        run_label = l;
        next = start[l + 1];
      }
      flat[next++] = static_cast<int>(i);
    }
    start[run_label + 1] = next;
  }
  // start[l + 1] is now the end of cluster l's bucket, start[l] its beginning.
  for (int id = 0; id < num_clusters; ++id) {
    regions[id].members.assign(flat.begin() + start[id], flat.begin() + start[id + 1]);
  }
  // Member lists are in index order; when the pixels are in raster order (as FilterDepth gives
  // them), so is every list.
  bool raster_order = true;
  for (size_t i = 1; i < n; ++i) {
    raster_order &= !RasterLess(pixels.pixels[i], pixels.pixels[i - 1]);
  }

  for (Region& r : regions) {
    if (r.members.empty()) {
      std::ostringstream os;
      os << "candidates: cluster " << r.id
         << " of clusters.num_clusters = " << clusters.num_clusters << " has no pixels";
      throw std::invalid_argument(os.str());
    }
    // FilterDepth already yields raster order; sort only when the caller's set does not.
    const auto member_less = [&](int a, int b) {
      return RasterLess(pixels.pixels[a], pixels.pixels[b]);
    };
    if (!raster_order && !std::is_sorted(r.members.begin(), r.members.end(), member_less)) {
      std::stable_sort(r.members.begin(), r.members.end(), member_less);
    }

    r.num_pixels = static_cast<int>(r.members.size());
    int u0 = pixels.width, v0 = pixels.height, u1 = -1, v1 = -1;
    depths.resize(r.members.size());
    float d_lo = pixels.depth_m[r.members[0]], d_hi = d_lo;
    // The coordinate sums are integers; summed in int64 they equal the sums in double (member
    // order) exactly whenever every partial sum stays below 2^53, which the bound guarantees.
    // Integer additions do not wait for each other like floating-point ones.
    const uint64_t n = r.members.size();
    const bool exact = n * static_cast<uint64_t>(std::max(pixels.width, pixels.height)) <
                       (uint64_t{1} << 53);
    int64_t isum_u = 0, isum_v = 0;
    double sum_u = 0.0, sum_v = 0.0;
    for (size_t m = 0; m < r.members.size(); ++m) {
      const int i = r.members[m];
      const cv::Point& p = pixels.pixels[i];
      if (exact) {
        isum_u += p.x;
        isum_v += p.y;
      } else {
        sum_u += p.x;
        sum_v += p.y;
      }
      u0 = std::min(u0, p.x);
      u1 = std::max(u1, p.x);
      v0 = std::min(v0, p.y);
      v1 = std::max(v1, p.y);
      const float d = pixels.depth_m[i];
      depths[m] = d;
      d_lo = std::min(d_lo, d);
      d_hi = std::max(d_hi, d);
    }
    if (exact) {
      sum_u = static_cast<double>(isum_u);
      sum_v = static_cast<double>(isum_v);
    }
    r.centroid_px = cv::Point2d(sum_u / r.num_pixels, sum_v / r.num_pixels);
    r.bbox = cv::Rect(u0, v0, u1 - u0 + 1, v1 - v0 + 1);
    r.min_depth_m = d_lo;
    r.max_depth_m = d_hi;
    // Lower median.
    r.median_depth_m =
        internal::KthSmallestPositive(depths.data(), depths.size(), (depths.size() - 1) / 2, keys,
                                      hist);
  }
  return regions;
}

// LabelImage after ValidatePair.
cv::Mat LabelValidated(const PixelSet& pixels, const Clusters& clusters) {
  thread_local cv::Mat spare;
  cv::Mat labels = internal::ReusableMat(spare, pixels.height, pixels.width, CV_32SC1);
  // -1 in every byte: the fill is a plain memset.
  if (!labels.empty()) std::memset(labels.data, 0xFF, labels.total() * labels.elemSize());
  for (size_t i = 0; i < pixels.pixels.size(); ++i) {
    const cv::Point& p = pixels.pixels[i];
    labels.at<int32_t>(p.y, p.x) = clusters.labels[i];
  }
  return labels;
}

}  // namespace

std::vector<Region> DescribeRegions(const PixelSet& pixels, const Clusters& clusters) {
  ValidatePair(pixels, clusters);
  return DescribeValidated(pixels, clusters);
}

cv::Mat LabelImage(const PixelSet& pixels, const Clusters& clusters) {
  ValidatePair(pixels, clusters);
  return LabelValidated(pixels, clusters);
}

namespace internal {

std::vector<Region> DescribeRegionsAndLabel(const PixelSet& pixels, const Clusters& clusters,
                                            cv::Mat& labels) {
  ValidatePair(pixels, clusters);
  std::vector<Region> regions = DescribeValidated(pixels, clusters);
  labels = LabelValidated(pixels, clusters);
  return regions;
}

}  // namespace internal

void RegionOptions::Validate() const {
  if (!(std::isfinite(top_band_m) && top_band_m >= 0.0 && top_band_m <= 1.0)) {
    std::ostringstream os;
    os << "regions.top_band_m must be 0 (off) or in (0, 1], got " << top_band_m;
    throw std::invalid_argument(os.str());
  }
}

namespace {

// Throws std::invalid_argument naming `who` unless band_m is finite and > 0.
void CheckBand(const char* who, double band_m) {
  if (!(std::isfinite(band_m) && band_m > 0.0)) {
    std::ostringstream os;
    os << who << ": band_m must be finite and > 0, got " << band_m;
    throw std::invalid_argument(os.str());
  }
}

}  // namespace

PixelSet KeepClusterTops(const PixelSet& pixels, const Clusters& clusters, double band_m) {
  CheckBand("KeepClusterTops", band_m);
  const std::size_t n = pixels.pixels.size();
  if (clusters.labels.size() != n || pixels.depth_m.size() != n) {
    std::ostringstream os;
    os << "KeepClusterTops: " << clusters.labels.size() << " labels and "
       << pixels.depth_m.size() << " depths for " << n << " pixels";
    throw std::invalid_argument(os.str());
  }
  std::vector<double> top(static_cast<std::size_t>(std::max(0, clusters.num_clusters)),
                          std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < n; ++i) {
    const int label = clusters.labels[i];
    if (label == Clusters::kNoise) continue;
    if (label < 0 || label >= clusters.num_clusters) {
      std::ostringstream os;
      os << "KeepClusterTops: label " << label << " of pixel " << i << " is not -1 or in [0, "
         << clusters.num_clusters << ")";
      throw std::invalid_argument(os.str());
    }
    top[label] = std::min(top[label], double(pixels.depth_m[i]));
  }
  PixelSet out;
  out.width = pixels.width;
  out.height = pixels.height;
  out.num_valid = pixels.num_valid;
  out.threshold_m = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const int label = clusters.labels[i];
    if (label == Clusters::kNoise) continue;
    const double d = pixels.depth_m[i];
    if (!(d <= top[label] + band_m)) continue;
    out.pixels.push_back(pixels.pixels[i]);
    out.depth_m.push_back(pixels.depth_m[i]);
    out.threshold_m = std::max(out.threshold_m, d);
  }
  return out;
}

namespace {

// GrowClusterTops after the checks of its sizes and band: `fill(depth)` writes the depth of
// every candidate pixel into the row-major array `depth` (NaN elsewhere, already set) and
// returns the number of valid pixels the output reports.
template <class Fill>
PixelSet GrowTops(const PixelSet& pixels, const Clusters& clusters, Fill fill, double band_m) {
  const std::size_t n = pixels.pixels.size();
  const int w = pixels.width, h = pixels.height;
  auto check = [&](const cv::Point& p) {
    if (p.x < 0 || p.y < 0 || p.x >= w || p.y >= h) {
      std::ostringstream os;
      os << "GrowClusterTops: pixel (" << p.x << ", " << p.y << ") is outside the " << w << "x"
         << h << " image";
      throw std::invalid_argument(os.str());
    }
  };
  // Depth of each candidate pixel (NaN = may not join), the output's depth (NaN = not in it)
  // and the fill marks, row-major. They live on per thread: allocated afresh, three full-size
  // arrays would touch new pages for every frame (most of this function's time).
  const std::size_t area = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  thread_local std::vector<float> depth_spare, out_depth_spare;
  thread_local std::vector<int> stamp_spare;
  thread_local std::vector<int> queue;
  // Plain pointers into the spares: through the thread-local vectors themselves every access
  // reloaded their data pointer.
  depth_spare.assign(area, kNan);
  float* const depth = depth_spare.data();
  const int num_valid = fill(depth, check);
  std::vector<double> top(static_cast<std::size_t>(std::max(0, clusters.num_clusters)),
                          std::numeric_limits<double>::infinity());
  std::vector<std::vector<int>> seeds(top.size());
  for (std::size_t i = 0; i < n; ++i) {
    const int label = clusters.labels[i];
    if (label == Clusters::kNoise) continue;
    if (label < 0 || label >= clusters.num_clusters) {
      std::ostringstream os;
      os << "GrowClusterTops: label " << label << " of pixel " << i << " is not -1 or in [0, "
         << clusters.num_clusters << ")";
      throw std::invalid_argument(os.str());
    }
    check(pixels.pixels[i]);
    top[label] = std::min(top[label], double(pixels.depth_m[i]));
    seeds[label].push_back(pixels.pixels[i].y * w + pixels.pixels[i].x);
  }
  out_depth_spare.assign(area, kNan);
  float* const out_depth = out_depth_spare.data();
  for (std::size_t i = 0; i < n; ++i) {
    if (clusters.labels[i] == Clusters::kNoise) continue;
    const cv::Point& p = pixels.pixels[i];
    out_depth[static_cast<std::size_t>(p.y) * w + p.x] = pixels.depth_m[i];
  }
  // One flood fill per cluster; `stamp` marks the pixels this cluster's fill has visited.
  stamp_spare.assign(area, -1);
  int* const stamp = stamp_spare.data();
  for (std::size_t c = 0; c < seeds.size(); ++c) {
    const double limit = top[c] + band_m;
    queue.clear();
    for (int idx : seeds[c]) {
      if (stamp[idx] == int(c)) continue;
      stamp[idx] = int(c);
      queue.push_back(idx);
    }
    const auto visit = [&](int j) {
      if (stamp[j] == int(c)) return;
      const float d = depth[j];
      if (!(d <= limit)) return;  // not a candidate (NaN), or too deep
      stamp[j] = int(c);
      out_depth[j] = d;
      queue.push_back(j);
    };
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const int idx = queue[q];
      const int v = idx / w, u = idx - v * w;
      if (u > 0) visit(idx - 1);
      if (u + 1 < w) visit(idx + 1);
      if (v > 0) visit(idx - w);
      if (v + 1 < h) visit(idx + w);
    }
  }
  PixelSet out;
  out.width = w;
  out.height = h;
  out.num_valid = num_valid;
  std::size_t count = 0;
  for (std::size_t i = 0; i < area; ++i) count += !std::isnan(out_depth[i]);
  out.pixels.resize(count);
  out.depth_m.resize(count);
  cv::Point* const px = out.pixels.data();
  float* const pd = out.depth_m.data();
  std::size_t k = 0;
  for (int v = 0; v < h; ++v) {
    const float* row = out_depth + static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      if (std::isnan(row[u])) continue;
      px[k] = cv::Point(u, v);
      pd[k++] = row[u];
    }
  }
  // The largest depth converted once: the running maximum of the converted depths.
  float threshold = 0.0f;
  for (std::size_t i = 0; i < count; ++i) threshold = std::max(threshold, pd[i]);
  out.threshold_m = threshold;
  return out;
}

}  // namespace

PixelSet GrowClusterTops(const PixelSet& pixels, const Clusters& clusters,
                         const PixelSet& candidates, double band_m) {
  CheckBand("GrowClusterTops", band_m);
  const std::size_t n = pixels.pixels.size();
  if (clusters.labels.size() != n || pixels.depth_m.size() != n ||
      candidates.depth_m.size() != candidates.pixels.size()) {
    throw std::invalid_argument("GrowClusterTops: labels, depths and pixels do not match");
  }
  if (pixels.width != candidates.width || pixels.height != candidates.height ||
      pixels.width <= 0 || pixels.height <= 0) {
    std::ostringstream os;
    os << "GrowClusterTops: pixels of a " << pixels.width << "x" << pixels.height
       << " image, candidates of a " << candidates.width << "x" << candidates.height << " image";
    throw std::invalid_argument(os.str());
  }
  return GrowTops(
      pixels, clusters,
      [&](float* depth, const auto& check) {
        for (std::size_t i = 0; i < candidates.pixels.size(); ++i) {
          const cv::Point& p = candidates.pixels[i];
          check(p);
          depth[static_cast<std::size_t>(p.y) * pixels.width + p.x] = candidates.depth_m[i];
        }
        return candidates.num_valid;
      },
      band_m);
}

namespace internal {

PixelSet GrowClusterTopsOfImage(const PixelSet& pixels, const Clusters& clusters,
                                const cv::Mat& depth_m, const Workspace& workspace,
                                const cv::Mat& background_m, double tolerance_m, double band_m) {
  CheckBand("GrowClusterTops", band_m);
  const std::size_t n = pixels.pixels.size();
  if (clusters.labels.size() != n || pixels.depth_m.size() != n) {
    throw std::invalid_argument("GrowClusterTops: labels, depths and pixels do not match");
  }
  if (pixels.width != depth_m.cols || pixels.height != depth_m.rows || pixels.width <= 0 ||
      pixels.height <= 0) {
    std::ostringstream os;
    os << "GrowClusterTops: pixels of a " << pixels.width << "x" << pixels.height
       << " image, depth of a " << depth_m.cols << "x" << depth_m.rows << " image";
    throw std::invalid_argument(os.str());
  }
  // FilterDepth's candidates (filter.h), every one of which it keeps at keep_fraction 1.
  const cv::Rect roi = workspace.roi.value_or(cv::Rect(0, 0, depth_m.cols, depth_m.rows));
  return GrowTops(
      pixels, clusters,
      [&](float* depth, const auto&) {
        int count = 0;
        for (int v = roi.y; v < roi.y + roi.height; ++v) {
          const float* d = depth_m.ptr<float>(v);
          const uint8_t* m = workspace.mask.empty() ? nullptr : workspace.mask.ptr<uint8_t>(v);
          const float* b = background_m.empty() ? nullptr : background_m.ptr<float>(v);
          float* out = depth + static_cast<std::size_t>(v) * depth_m.cols;
          if (m == nullptr && b == nullptr) {  // the common case, without a branch per pixel
            for (int u = roi.x; u < roi.x + roi.width; ++u) {
              const bool candidate =
                  (d[u] > 0.0f) & (d[u] < std::numeric_limits<float>::infinity());
              out[u] = candidate ? d[u] : out[u];
              count += candidate;
            }
            continue;
          }
          for (int u = roi.x; u < roi.x + roi.width; ++u) {
            const bool candidate =
                IsValidDepth(d[u]) & (m == nullptr || m[u] != 0) &
                (b == nullptr || !IsValidDepth(b[u]) ||
                 static_cast<double>(d[u]) < static_cast<double>(b[u]) - tolerance_m);
            out[u] = candidate ? d[u] : out[u];
            count += candidate;
          }
        }
        return count;
      },
      band_m);
}

}  // namespace internal

void CandidateOptions::Validate() const {
  if (num_angles < 1 || num_angles > 3600) {
    std::ostringstream os;
    os << "candidates.num_angles must be in [1, 3600], got " << num_angles;
    throw std::invalid_argument(os.str());
  }
}

std::vector<Candidate> GenerateCandidates(const std::vector<Region>& regions,
                                          const CandidateOptions& options) {
  options.Validate();
  std::vector<Candidate> candidates;
  candidates.reserve(regions.size() * options.num_angles);
  for (size_t r = 0; r < regions.size(); ++r) {
    const Region& region = regions[r];
    if (region.bbox.width <= 0 || region.bbox.height <= 0) {
      std::ostringstream os;
      os << "candidates: regions[" << r << "].bbox must be non-empty, got " << region.bbox.width
         << " x " << region.bbox.height;
      throw std::invalid_argument(os.str());
    }
    for (int k = 0; k < options.num_angles; ++k) {
      Candidate c;
      c.region_index = static_cast<int>(r);
      c.cluster_id = region.id;
      c.angle_index = k;
      c.center_px = region.centroid_px;
      c.angle_deg = k * 180.0 / options.num_angles;
      c.width_px = std::min(region.bbox.width, region.bbox.height);
      candidates.push_back(c);
    }
  }
  return candidates;
}

}  // namespace dbp
