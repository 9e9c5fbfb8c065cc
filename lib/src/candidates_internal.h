// Internal: DescribeRegions and LabelImage of one (PixelSet, Clusters) pair with the pair
// checked once, as the planner needs both.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "dbp/candidates.h"
#include "dbp/filter.h"

namespace dbp::internal {

/// DescribeRegions(pixels, clusters), and LabelImage(pixels, clusters) into `labels`: the same
/// results and the same exceptions, in the same order.
std::vector<Region> DescribeRegionsAndLabel(const PixelSet& pixels, const Clusters& clusters,
                                            cv::Mat& labels);

/// GrowClusterTops(pixels, clusters, candidates, band_m) with `candidates` = FilterDepth(depth_m,
/// workspace, {keep_fraction 1, background_tolerance_m = tolerance_m}, background_m), which
/// keeps every candidate pixel: the same result, without building that pixel set. The depth
/// image, workspace and background must be valid for FilterDepth (the planner has checked
/// them).
PixelSet GrowClusterTopsOfImage(const PixelSet& pixels, const Clusters& clusters,
                                const cv::Mat& depth_m, const Workspace& workspace,
                                const cv::Mat& background_m, double tolerance_m, double band_m);

}  // namespace dbp::internal
