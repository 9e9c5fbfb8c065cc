// Stage 3 of DBP (paper Sec. 2.1, "grasp candidate generation"): per object region (cluster), a
// position (the centroid), n grasp angles and a gripper width.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "dbp/dbscan.h"
#include "dbp/filter.h"

namespace dbp {

/// Summary of one cluster of kept pixels.
struct Region {
  int id = 0;                      ///< cluster id (Clusters::labels)
  int num_pixels = 0;              ///< core + border pixels
  cv::Point2d centroid_px;         ///< mean (u, v) of the pixels
  cv::Rect bbox;                   ///< axis-aligned bounding rectangle (inclusive of all pixels)
  double median_depth_m = 0.0;     ///< median depth of the pixels (lower median for even counts)
  double min_depth_m = 0.0;        ///< h_min of paper eq. 6: closest pixel [m]
  double max_depth_m = 0.0;        ///< h_max of paper eq. 6: farthest kept pixel [m]
  std::vector<int> members;        ///< indices into PixelSet::pixels, in raster order
};

/// Regions in cluster-id order (regions[i].id == i). Noise points belong to no region.
/// Throws std::invalid_argument ("candidates: ...") if clusters.labels and pixels.depth_m do not
/// have one entry per pixel, a label is not -1 or in [0, num_clusters), a pixel lies outside the
/// pixels.width x pixels.height image, a clustered pixel has an invalid depth, or a cluster id has
/// no pixels.
std::vector<Region> DescribeRegions(const PixelSet& pixels, const Clusters& clusters);

/// Label image of the source image's size, CV_32SC1: -1 = not kept or noise, else cluster id.
/// Throws std::invalid_argument for the same mismatches as DescribeRegions (except depth and
/// empty clusters, which do not matter here). Like ComputeDdi, it may reuse the buffer of an
/// earlier, fully released result (ddi.h).
cv::Mat LabelImage(const PixelSet& pixels, const Clusters& clusters);

/// Optional refinement of the clusters before they become regions. Not in the paper.
struct RegionOptions {
  /// If > 0, each cluster becomes the top of the object it lies on, top_band_m deep [m]: 0 (off)
  /// or in (0, 1]. The cluster grows (4-connected) over every candidate pixel of the image (valid,
  /// in the workspace, off the background) at most top_band_m deeper than its closest pixel
  /// (h_min); the grown pixels are clustered again, each new cluster is cut to its own top band,
  /// and what is left is clustered a last time. Why: the paper keeps the nearest p % of the whole
  /// image and clusters them in (u, v) alone, so a cluster can be the sliver of an object that
  /// just reaches above the cut (the modifier then fits the opening to the sliver and the fingers
  /// land on the object), or hold a tall object's top with its side wall and the lower neighbours
  /// it touches (its centroid falls beside the top, its h_max belongs to something else). A band
  /// of about the fingers' length keeps what a top-down grasp can use. Default 0 (off: the paper).
  double top_band_m = 0.0;

  /// Throws std::invalid_argument naming the field ("regions.top_band_m") and its value.
  void Validate() const;
};

/// The clustered pixels of `pixels` that lie at most `band_m` deeper than the closest pixel of
/// their cluster, in input order (noise points are dropped); width, height and num_valid are
/// copied, threshold_m is the deepest pixel kept. Throws std::invalid_argument if clusters.labels
/// does not have one entry per pixel or a label is out of range, or band_m is not finite and > 0.
PixelSet KeepClusterTops(const PixelSet& pixels, const Clusters& clusters, double band_m);

/// Grows every cluster of `pixels` over `candidates` (the pixels that may join, e.g. FilterDepth
/// with keep_fraction 1): a 4-connected flood fill from the cluster's pixels through candidate
/// pixels at most `band_m` deeper than the cluster's closest pixel. Returns the union of the
/// clusters' pixels and what they grew over, each pixel once, in raster order, with its depth
/// from `candidates` (or `pixels` for a clustered pixel that is not a candidate); width, height
/// and num_valid from `candidates`, threshold_m the deepest pixel returned. Throws
/// std::invalid_argument for the mismatches KeepClusterTops refuses, pixel sets of different
/// image sizes, or a pixel outside its image.
PixelSet GrowClusterTops(const PixelSet& pixels, const Clusters& clusters,
                         const PixelSet& candidates, double band_m);

struct CandidateOptions {
  /// n: number of grasp angles per region, k * 180 / n degrees for k = 0..n-1. Range 1..3600.
  /// Default 20: paper Sec. 3.
  int num_angles = 20;

  /// Throws std::invalid_argument naming the field and its value.
  void Validate() const;
};

/// One grasp candidate. The angle is the direction of the closing axis in the image plane, in
/// degrees from the +u axis towards +v (clockwise as the image is displayed), in [0, 180).
struct Candidate {
  int region_index = 0;     ///< index into the regions vector
  int cluster_id = 0;
  int angle_index = 0;      ///< k
  cv::Point2d center_px;    ///< region centroid
  double angle_deg = 0.0;   ///< k * 180 / n
  double width_px = 0.0;    ///< min(bbox width, bbox height) of the region
};

/// n candidates per region, region-major, angle index minor. Throws std::invalid_argument for
/// bad options ("candidates.num_angles") or a region with an empty bbox.
std::vector<Candidate> GenerateCandidates(const std::vector<Region>& regions,
                                          const CandidateOptions& options);

}  // namespace dbp
