#include "dbp/candidates.h"
#include "dbp/dbscan.h"
#include "dbp/filter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "fixture.h"
#include "../../lib/src/candidates_internal.h"  // white-box: the planner's top band
#include "../../lib/src/select.h"  // white-box: the median selection

namespace dbp {
namespace {

template <typename F>
std::string InvalidArgumentMessage(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::invalid_argument thrown";
  return "";
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// Seven kept pixels of a 10 x 8 image in raster order:
//   cluster 0: (1,1) 0.5, (2,1) 0.6, (1,2) 0.7, (3,2) 0.4
//   noise:     (5,5) 0.3
//   cluster 1: (7,5) 0.9, (8,6) 0.8
struct Small {
  PixelSet pixels;
  Clusters clusters;
  Small() {
    pixels.width = 10;
    pixels.height = 8;
    pixels.pixels = {{1, 1}, {2, 1}, {1, 2}, {3, 2}, {5, 5}, {7, 5}, {8, 6}};
    pixels.depth_m = {0.5f, 0.6f, 0.7f, 0.4f, 0.3f, 0.9f, 0.8f};
    clusters.labels = {0, 0, 0, 0, Clusters::kNoise, 1, 1};
    clusters.is_core = {1, 1, 1, 1, 0, 1, 1};
    clusters.num_clusters = 2;
    clusters.num_noise = 1;
  }
};

TEST(CandidateOptionsTest, DefaultsAreValidAndFromThePaper) {
  const CandidateOptions o;
  EXPECT_NO_THROW(o.Validate());
  EXPECT_EQ(o.num_angles, 20);
}

TEST(CandidateOptionsTest, NumAnglesOutOfRangeIsRejected) {
  for (int n : {0, -1, 3601}) {
    CandidateOptions o;
    o.num_angles = n;
    const std::string msg = InvalidArgumentMessage([&] { o.Validate(); });
    EXPECT_TRUE(Contains(msg, "candidates.num_angles must be in [1, 3600]")) << msg;
    EXPECT_TRUE(Contains(msg, "got " + std::to_string(n))) << msg;
  }
  CandidateOptions o;
  o.num_angles = 3600;
  EXPECT_NO_THROW(o.Validate());
  o.num_angles = 0;
  const std::string msg = InvalidArgumentMessage([&] { GenerateCandidates({}, o); });
  EXPECT_TRUE(Contains(msg, "candidates.num_angles")) << msg;
}

TEST(DescribeRegionsTest, HandComputedRegions) {
  const Small s;
  const std::vector<Region> r = DescribeRegions(s.pixels, s.clusters);
  ASSERT_EQ(r.size(), 2u);

  EXPECT_EQ(r[0].id, 0);
  EXPECT_EQ(r[0].num_pixels, 4);
  EXPECT_DOUBLE_EQ(r[0].centroid_px.x, 7.0 / 4);
  EXPECT_DOUBLE_EQ(r[0].centroid_px.y, 6.0 / 4);
  EXPECT_EQ(r[0].bbox, cv::Rect(1, 1, 3, 2));
  EXPECT_EQ(r[0].median_depth_m, static_cast<double>(0.5f));  // lower median of 0.4 0.5 0.6 0.7
  EXPECT_EQ(r[0].min_depth_m, static_cast<double>(0.4f));
  EXPECT_EQ(r[0].max_depth_m, static_cast<double>(0.7f));
  EXPECT_EQ(r[0].members, (std::vector<int>{0, 1, 2, 3}));

  EXPECT_EQ(r[1].id, 1);
  EXPECT_EQ(r[1].num_pixels, 2);
  EXPECT_DOUBLE_EQ(r[1].centroid_px.x, 7.5);
  EXPECT_DOUBLE_EQ(r[1].centroid_px.y, 5.5);
  EXPECT_EQ(r[1].bbox, cv::Rect(7, 5, 2, 2));
  EXPECT_EQ(r[1].median_depth_m, static_cast<double>(0.8f));
  EXPECT_EQ(r[1].min_depth_m, static_cast<double>(0.8f));
  EXPECT_EQ(r[1].max_depth_m, static_cast<double>(0.9f));
  EXPECT_EQ(r[1].members, (std::vector<int>{5, 6}));
}

TEST(DescribeRegionsTest, OddCountMedianIsTheMiddleValue) {
  PixelSet p;
  p.width = 5;
  p.height = 1;
  p.pixels = {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}};
  p.depth_m = {0.9f, 0.2f, 0.7f, 0.4f, 0.5f};
  Clusters c;
  c.labels = {0, 0, 0, 0, 0};
  c.is_core = {1, 1, 1, 1, 1};
  c.num_clusters = 1;
  const std::vector<Region> r = DescribeRegions(p, c);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].median_depth_m, static_cast<double>(0.5f));
  EXPECT_EQ(r[0].bbox, cv::Rect(0, 0, 5, 1));
}

TEST(DescribeRegionsTest, MembersAreInRasterOrderEvenForUnsortedInput) {
  PixelSet p;
  p.width = 4;
  p.height = 4;
  p.pixels = {{2, 3}, {0, 1}, {3, 1}, {1, 0}};
  p.depth_m = {0.5f, 0.5f, 0.5f, 0.5f};
  Clusters c;
  c.labels = {0, 0, 0, 0};
  c.is_core = {1, 1, 1, 1};
  c.num_clusters = 1;
  const std::vector<Region> r = DescribeRegions(p, c);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].members, (std::vector<int>{3, 1, 2, 0}));
}

TEST(DescribeRegionsTest, NoClustersGiveNoRegions) {
  Small s;
  s.clusters.labels.assign(7, Clusters::kNoise);
  s.clusters.num_clusters = 0;
  EXPECT_TRUE(DescribeRegions(s.pixels, s.clusters).empty());
}

TEST(DescribeRegionsTest, MismatchedInputsAreRejected) {
  {
    Small s;
    s.clusters.labels.pop_back();
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "clusters.labels has 6 entries")) << msg;
  }
  {
    Small s;
    s.pixels.depth_m.push_back(0.5f);
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "pixels.depth_m has 8 entries")) << msg;
  }
  {
    Small s;
    s.clusters.labels[2] = 5;
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "clusters.labels[2]")) << msg;
    EXPECT_TRUE(Contains(msg, "got 5")) << msg;
  }
  {
    Small s;
    s.clusters.num_clusters = 3;  // cluster 2 has no pixels
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "cluster 2")) << msg;
  }
  {
    Small s;
    s.pixels.depth_m[1] = std::numeric_limits<float>::quiet_NaN();
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "pixels.depth_m[1] = nan")) << msg;
  }
  {
    Small s;
    s.pixels.pixels[6] = cv::Point(10, 6);
    const std::string msg = InvalidArgumentMessage([&] { DescribeRegions(s.pixels, s.clusters); });
    EXPECT_TRUE(Contains(msg, "pixels.pixels[6] = (10, 6)")) << msg;
  }
}

TEST(LabelImageTest, HandComputedLabels) {
  const Small s;
  const cv::Mat l = LabelImage(s.pixels, s.clusters);
  ASSERT_EQ(l.type(), CV_32SC1);
  ASSERT_EQ(l.size(), cv::Size(10, 8));
  int labelled = 0;
  for (int v = 0; v < 8; ++v) {
    for (int u = 0; u < 10; ++u) labelled += l.at<int32_t>(v, u) >= 0 ? 1 : 0;
  }
  EXPECT_EQ(labelled, 6);
  EXPECT_EQ(l.at<int32_t>(1, 1), 0);
  EXPECT_EQ(l.at<int32_t>(1, 2), 0);
  EXPECT_EQ(l.at<int32_t>(2, 1), 0);
  EXPECT_EQ(l.at<int32_t>(2, 3), 0);
  EXPECT_EQ(l.at<int32_t>(5, 5), -1);  // noise
  EXPECT_EQ(l.at<int32_t>(5, 7), 1);
  EXPECT_EQ(l.at<int32_t>(6, 8), 1);
  EXPECT_EQ(l.at<int32_t>(0, 0), -1);  // not kept
}

TEST(LabelImageTest, MismatchIsRejected) {
  Small s;
  s.clusters.labels.push_back(0);
  const std::string msg = InvalidArgumentMessage([&] { LabelImage(s.pixels, s.clusters); });
  EXPECT_TRUE(Contains(msg, "clusters.labels has 8 entries")) << msg;
}

TEST(LabelImageTest, RecycledImageIsFullyReset) {
  // LabelImage reuses the buffer of a released earlier result; whatever the caller wrote there
  // must not leak into the next image, and a held result must not change.
  const Small s;
  const uchar* first_buffer = nullptr;
  {
    cv::Mat l = LabelImage(s.pixels, s.clusters);
    first_buffer = l.data;
    l.setTo(cv::Scalar(7));
  }
  const cv::Mat l = LabelImage(s.pixels, s.clusters);
  EXPECT_EQ(l.data, first_buffer);
  const cv::Mat held = LabelImage(s.pixels, s.clusters);
  EXPECT_NE(held.data, l.data);
  for (const cv::Mat& image : {l, held}) {
    int labelled = 0;
    for (int v = 0; v < 8; ++v) {
      for (int u = 0; u < 10; ++u) labelled += image.at<int32_t>(v, u) >= 0 ? 1 : 0;
    }
    EXPECT_EQ(labelled, 6);
    EXPECT_EQ(image.at<int32_t>(0, 0), -1);
    EXPECT_EQ(image.at<int32_t>(5, 5), -1);
    EXPECT_EQ(image.at<int32_t>(6, 8), 1);
  }
}

TEST(GenerateCandidatesTest, AnglesAndWidthsPerRegion) {
  const Small s;
  const std::vector<Region> regions = DescribeRegions(s.pixels, s.clusters);
  CandidateOptions o;
  o.num_angles = 4;
  const std::vector<Candidate> c = GenerateCandidates(regions, o);
  ASSERT_EQ(c.size(), 8u);
  const double angles[4] = {0.0, 45.0, 90.0, 135.0};
  for (int i = 0; i < 8; ++i) {
    const int r = i / 4, k = i % 4;
    EXPECT_EQ(c[i].region_index, r);
    EXPECT_EQ(c[i].cluster_id, r);
    EXPECT_EQ(c[i].angle_index, k);
    EXPECT_DOUBLE_EQ(c[i].angle_deg, angles[k]);
    EXPECT_EQ(c[i].center_px, regions[r].centroid_px);
  }
  EXPECT_EQ(c[0].width_px, 2.0);  // bbox 3 x 2
  EXPECT_EQ(c[4].width_px, 2.0);  // bbox 2 x 2
}

TEST(GenerateCandidatesTest, DefaultTwentyAnglesAreNineDegreesApart) {
  Region r;
  r.id = 7;
  r.centroid_px = cv::Point2d(30.5, 12.25);
  r.bbox = cv::Rect(20, 5, 25, 11);
  const std::vector<Candidate> c = GenerateCandidates({r}, CandidateOptions());
  ASSERT_EQ(c.size(), 20u);
  for (int k = 0; k < 20; ++k) {
    EXPECT_DOUBLE_EQ(c[k].angle_deg, 9.0 * k);
    EXPECT_EQ(c[k].cluster_id, 7);
    EXPECT_EQ(c[k].region_index, 0);
    EXPECT_EQ(c[k].width_px, 11.0);
  }
  EXPECT_LT(c.back().angle_deg, 180.0);
}

TEST(GenerateCandidatesTest, OneAndThreeAngles) {
  Region r;
  r.bbox = cv::Rect(0, 0, 4, 9);
  CandidateOptions o;
  o.num_angles = 1;
  const std::vector<Candidate> one = GenerateCandidates({r}, o);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].angle_deg, 0.0);
  EXPECT_EQ(one[0].width_px, 4.0);
  o.num_angles = 3;
  const std::vector<Candidate> three = GenerateCandidates({r}, o);
  ASSERT_EQ(three.size(), 3u);
  EXPECT_DOUBLE_EQ(three[1].angle_deg, 60.0);
  EXPECT_DOUBLE_EQ(three[2].angle_deg, 120.0);
}

TEST(GenerateCandidatesTest, EmptyBoundingBoxIsRejected) {
  Region r;
  r.bbox = cv::Rect(3, 3, 0, 4);
  const std::string msg = InvalidArgumentMessage([&] {
    GenerateCandidates({Region(), r}, CandidateOptions());
  });
  EXPECT_TRUE(Contains(msg, "regions[0].bbox")) << msg;  // the default Region has an empty bbox
}

// Stages 1-3 on a synthetic bin: two box tops above the floor become two regions whose boxes
// and candidate widths follow from the drawn rectangles.
TEST(CandidatesPipelineTest, TwoBoxTopsGiveTwoRegions) {
  cv::Mat depth = test::FlatDepth(120, 90, 0.8f);
  test::AddBoxTop(depth, 10, 20, 40, 35, 0.6f);   // 30 x 15 px at 0.6 m
  test::AddBoxTop(depth, 70, 50, 82, 80, 0.65f);  // 12 x 30 px at 0.65 m
  DepthFilterOptions f;
  f.keep_fraction = 1.0;  // the background of the empty bin removes the floor: N = 450 + 360
  const cv::Mat background = test::FlatDepth(120, 90, 0.8f);
  const PixelSet kept = FilterDepth(depth, Workspace(), f, background);
  ASSERT_EQ(kept.pixels.size(), 810u);
  const Clusters clusters = Cluster(kept.pixels, kept.width, kept.height, DbscanOptions());
  ASSERT_EQ(clusters.num_clusters, 2);
  EXPECT_EQ(clusters.num_noise, 0);
  const std::vector<Region> regions = DescribeRegions(kept, clusters);
  ASSERT_EQ(regions.size(), 2u);
  EXPECT_EQ(regions[0].bbox, cv::Rect(10, 20, 30, 15));
  EXPECT_EQ(regions[0].num_pixels, 450);
  EXPECT_DOUBLE_EQ(regions[0].centroid_px.x, 24.5);
  EXPECT_DOUBLE_EQ(regions[0].centroid_px.y, 27.0);
  EXPECT_EQ(regions[0].median_depth_m, static_cast<double>(0.6f));
  EXPECT_EQ(regions[1].bbox, cv::Rect(70, 50, 12, 30));
  EXPECT_EQ(regions[1].num_pixels, 360);
  EXPECT_DOUBLE_EQ(regions[1].centroid_px.x, 75.5);
  EXPECT_DOUBLE_EQ(regions[1].centroid_px.y, 64.5);
  const std::vector<Candidate> c = GenerateCandidates(regions, CandidateOptions());
  ASSERT_EQ(c.size(), 40u);
  EXPECT_EQ(c[0].width_px, 15.0);
  EXPECT_EQ(c[20].width_px, 12.0);
  const cv::Mat labels = LabelImage(kept, clusters);
  EXPECT_EQ(labels.at<int32_t>(27, 24), 0);
  EXPECT_EQ(labels.at<int32_t>(64, 75), 1);
  EXPECT_EQ(labels.at<int32_t>(5, 5), -1);
}

TEST(KeepClusterTopsTest, KeepsEachClustersBandAndDropsNoise) {
  const Small s;
  // Cluster 0's top is 0.4 m: a 0.15 m band keeps 0.5 and 0.4, drops 0.6 and 0.7. Cluster 1's
  // top is 0.8 m: both of its pixels are within 0.15 m. The noise point goes.
  const PixelSet top = KeepClusterTops(s.pixels, s.clusters, 0.15);
  EXPECT_EQ(top.pixels, (std::vector<cv::Point>{{1, 1}, {3, 2}, {7, 5}, {8, 6}}));
  EXPECT_EQ(top.depth_m, (std::vector<float>{0.5f, 0.4f, 0.9f, 0.8f}));
  EXPECT_EQ(top.width, 10);
  EXPECT_EQ(top.height, 8);
  EXPECT_FLOAT_EQ(static_cast<float>(top.threshold_m), 0.9f);
}

TEST(KeepClusterTopsTest, RejectsBadInput) {
  Small s;
  EXPECT_TRUE(Contains(InvalidArgumentMessage([&] { KeepClusterTops(s.pixels, s.clusters, 0.0); }),
                       "band_m"));
  EXPECT_THROW(KeepClusterTops(s.pixels, s.clusters, std::nan("")), std::invalid_argument);
  s.clusters.labels[2] = 5;
  EXPECT_TRUE(Contains(
      InvalidArgumentMessage([&] { KeepClusterTops(s.pixels, s.clusters, 0.1); }), "label 5"));
  s.clusters.labels.pop_back();
  EXPECT_THROW(KeepClusterTops(s.pixels, s.clusters, 0.1), std::invalid_argument);
}

TEST(RegionOptionsTest, DefaultIsOffAndRangeIsChecked) {
  EXPECT_EQ(RegionOptions().top_band_m, 0.0);
  EXPECT_NO_THROW(RegionOptions().Validate());
  for (double bad : {-0.01, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    RegionOptions o;
    o.top_band_m = bad;
    EXPECT_TRUE(Contains(InvalidArgumentMessage([&] { o.Validate(); }), "regions.top_band_m"))
        << bad;
  }
}

// A can lying on the floor seen from above: a ridge 20 px long and 3 px wide at 0.60 m (all that
// a global cut at 0.61 m keeps), its shoulders 0.63 m out to 10 px either side of the ridge, and
// a lower box beside it at 0.70 m touching it. Growing the ridge by a 0.04 m band takes the
// shoulders (the can's whole width) and not the box.
TEST(GrowClusterTopsTest, GrowsASliverToItsObjectsTopAndStopsAtTheBand) {
  cv::Mat depth = test::FlatDepth(60, 40, 0.8f);
  test::AddBoxTop(depth, 10, 9, 30, 30, 0.63f);   // the can's shoulders: v in [9, 30)
  test::AddBoxTop(depth, 10, 18, 30, 21, 0.60f);  // the ridge: v in [18, 21)
  test::AddBoxTop(depth, 30, 9, 45, 30, 0.70f);   // the lower box, touching at u = 30
  const cv::Mat background = test::FlatDepth(60, 40, 0.8f);
  DepthFilterOptions all;
  all.keep_fraction = 1.0;
  const PixelSet candidates = FilterDepth(depth, Workspace(), all, background);
  DepthFilterOptions cut;
  cut.keep_fraction = 60.0 / candidates.pixels.size();  // the ridge only
  const PixelSet kept = FilterDepth(depth, Workspace(), cut, background);
  ASSERT_EQ(kept.pixels.size(), 60u);
  const Clusters ridge = Cluster(kept.pixels, kept.width, kept.height, DbscanOptions());
  ASSERT_EQ(ridge.num_clusters, 1);

  const PixelSet grown = GrowClusterTops(kept, ridge, candidates, 0.04);
  EXPECT_EQ(grown.pixels.size(), 20u * 21u);  // the can's whole top, 20 x 21 px
  for (std::size_t i = 0; i < grown.pixels.size(); ++i) {
    EXPECT_LT(grown.pixels[i].x, 30) << i;
    EXPECT_LE(grown.depth_m[i], 0.63f) << i;
  }
  EXPECT_TRUE(std::is_sorted(grown.pixels.begin(), grown.pixels.end(),
                             [](const cv::Point& a, const cv::Point& b) {
                               return a.y != b.y ? a.y < b.y : a.x < b.x;
                             }));
  // A band reaching 0.70 m takes the box too.
  EXPECT_EQ(GrowClusterTops(kept, ridge, candidates, 0.11).pixels.size(), 20u * 21u + 15u * 21u);
}

TEST(GrowClusterTopsTest, RejectsMismatchedImages) {
  const Small s;
  PixelSet other = s.pixels;
  other.width = 11;
  EXPECT_TRUE(Contains(
      InvalidArgumentMessage([&] { GrowClusterTops(s.pixels, s.clusters, other, 0.1); }),
      "11x8"));
  EXPECT_THROW(GrowClusterTops(s.pixels, s.clusters, s.pixels, -1.0), std::invalid_argument);
}

// The planner's top band grows over the candidates of the depth image itself
// (internal::GrowClusterTopsOfImage); it must equal GrowClusterTops over FilterDepth's pixel set
// at keep_fraction 1, on random piles with holes, NaN, inf and negative readings, ROIs, masks
// and backgrounds.
TEST(GrowClusterTopsTest, OfTheImageEqualsOverTheFilteredPixels) {
  std::mt19937_64 rng(test::TestSeed(23));
  const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  const auto integer = [&](int lo, int hi) { return lo + static_cast<int>(rng() % (hi - lo + 1)); };
  const float kBad[] = {0.0f, std::nanf(""), std::numeric_limits<float>::infinity(), -0.5f};
  const int iterations = test::TestIterations(60);
  int grown = 0;
  for (int it = 0; it < iterations; ++it) {
    const int w = integer(8, 120), h = integer(8, 90);
    cv::Mat depth(h, w, CV_32FC1, cv::Scalar(0.8));
    for (int b = integer(1, 12); b > 0; --b) {
      const cv::Rect box = cv::Rect(integer(0, w - 1), integer(0, h - 1), integer(2, 40),
                                    integer(2, 40)) & cv::Rect(0, 0, w, h);
      depth(box).setTo(cv::Scalar(uniform(0.5, 0.78)));
    }
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        float& d = depth.at<float>(v, u);
        d += static_cast<float>(uniform(-0.004, 0.004));
        if (test::Uniform01(rng) < 0.05) d = kBad[rng() % 4];
      }
    }
    Workspace ws;
    if (it % 3 != 0) {
      const int x = integer(0, w - 2), y = integer(0, h - 2);
      ws.roi = cv::Rect(x, y, integer(1, w - x), integer(1, h - y));
    }
    if (it % 2 == 1) {
      ws.mask = cv::Mat(h, w, CV_8UC1);
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) ws.mask.at<uint8_t>(v, u) = rng() % 6 ? 1 : 0;
      }
    }
    cv::Mat background;
    if (it % 4 >= 2) {
      background = cv::Mat(h, w, CV_32FC1);
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) {
          background.at<float>(v, u) =
              test::Uniform01(rng) < 0.1 ? kBad[rng() % 4] : static_cast<float>(uniform(0.6, 0.82));
        }
      }
    }
    DepthFilterOptions filter;
    filter.keep_fraction = uniform(0.05, 0.3);
    filter.background_tolerance_m = uniform(0.001, 0.05);
    PixelSet kept = FilterDepth(depth, ws, filter, background);
    if (kept.pixels.empty()) continue;
    DbscanOptions dbscan;
    dbscan.min_samples = 3;
    const Clusters clusters = Cluster(kept.pixels, w, h, dbscan);
    DepthFilterOptions all = filter;
    all.keep_fraction = 1.0;
    const double band = uniform(0.005, 0.2);
    const PixelSet want =
        GrowClusterTops(kept, clusters, FilterDepth(depth, ws, all, background), band);
    const PixelSet got = internal::GrowClusterTopsOfImage(kept, clusters, depth, ws, background,
                                                          filter.background_tolerance_m, band);
    SCOPED_TRACE("iteration " + std::to_string(it));
    EXPECT_EQ(got.pixels, want.pixels);
    EXPECT_EQ(got.depth_m, want.depth_m);
    EXPECT_EQ(got.num_valid, want.num_valid);
    EXPECT_EQ(got.threshold_m, want.threshold_m);
    EXPECT_EQ(got.width, want.width);
    EXPECT_EQ(got.height, want.height);
    grown += want.pixels.size() > kept.pixels.size();
  }
  EXPECT_GT(grown, iterations / 2);  // most piles grow: the comparison is not vacuous
}

TEST(KthSmallestTest, MatchesNthElement) {
  // The radix selection behind the median depth (and the depth filter's threshold) against
  // std::nth_element, on sizes around its cut-over to sorting, ties, and narrow and wide ranges.
  std::mt19937_64 rng(test::TestSeed(909));
  std::vector<uint32_t> keys, hist;
  for (int it = 0; it < test::TestIterations(300); ++it) {
    const size_t n = 1 + static_cast<size_t>(test::Uniform01(rng) * (it % 3 == 0 ? 60 : 3000));
    std::vector<float> v(n);
    const int kind = it % 5;
    for (float& x : v) {
      const double u = test::Uniform01(rng);
      switch (kind) {
        case 0:  // a few distinct values, many ties
          x = 0.5f + 0.001f * static_cast<float>(static_cast<int>(u * 4));
          break;
        case 1:  // a narrow band of depths, as in one cluster
          x = static_cast<float>(0.6 + 0.05 * u);
          break;
        case 2:  // every positive float exponent
          x = static_cast<float>(std::exp((u - 0.5) * 170.0));
          break;
        case 3:  // neighbouring bit patterns
          x = std::nextafter(0.7f, 1.0f) + static_cast<float>(static_cast<int>(u * 9)) * 6e-8f;
          break;
        default:  // all equal
          x = 0.8f;
      }
    }
    const size_t k = static_cast<size_t>(test::Uniform01(rng) * n);
    std::vector<float> sorted = v;
    std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
    const std::vector<float> before = v;
    EXPECT_EQ(internal::KthSmallestPositive(v.data(), n, k, keys, hist), sorted[k])
        << "iteration " << it << ", n " << n << ", k " << k;
    EXPECT_EQ(v, before);
  }
}

}  // namespace
}  // namespace dbp
