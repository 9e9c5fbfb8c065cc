// Smoke tests of the whole planner on real sensor frames shipped beside the repository.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include <gtest/gtest.h>

#include "dbp/io.h"
#include "dbp/planner.h"
#include "fixture.h"

namespace dbp {
namespace {

namespace fs = std::filesystem;

struct Frame {
  std::string name;         // test name
  std::string depth;        // relative to the realdata folder
  std::string intrinsics;
  double scale;             // metres per unit (PNG)
  cv::Rect roi;
  std::string background;   // optional, given to the planner
  // The floor the objects stand on, for "the grasp lies on an object": the empty-bin frame when
  // the folder has one (whether or not the planner gets it), else a plane fitted to the ROI.
  std::string floor_background;
};

std::ostream& operator<<(std::ostream& os, const Frame& f) { return os << f.name; }

const Frame kFrames[] = {
    // The picking bin's interior (the walls and rim stay outside).
    {"arc_bin", "arc-bin-suction/test-image.depth.png", "arc-bin-suction/test-camera-intrinsics.txt",
     1e-4, cv::Rect(150, 80, 350, 390), "", "arc-bin-suction/test-background.depth.png"},
    {"arc_bin_background", "arc-bin-suction/test-image.depth.png",
     "arc-bin-suction/test-camera-intrinsics.txt", 1e-4, cv::Rect(150, 80, 350, 390),
     "arc-bin-suction/test-background.depth.png", "arc-bin-suction/test-background.depth.png"},
    // One object on a table, seen from about 0.5-0.8 m: the middle of the table.
    {"cheezit", "rgbd-6dof-graspnet/cheezit_depth.npy", "rgbd-6dof-graspnet/camera-intrinsics.txt",
     1.0, cv::Rect(160, 100, 320, 300), "", ""},
    {"mustard", "rgbd-6dof-graspnet/mustard_depth.npy", "rgbd-6dof-graspnet/camera-intrinsics.txt",
     1.0, cv::Rect(160, 100, 320, 300), "", ""},
    {"blue_mug", "rgbd-6dof-graspnet/blue_mug_depth.npy", "rgbd-6dof-graspnet/camera-intrinsics.txt",
     1.0, cv::Rect(160, 100, 320, 300), "", ""},
};

class RealFrame : public ::testing::TestWithParam<Frame> {};

PlanInput LoadFrame(const fs::path& dir, const Frame& f) {
  PlanInput in;
  in.depth_m = LoadDepth((dir / f.depth).string(), f.scale);
  in.intrinsics = LoadIntrinsics((dir / f.intrinsics).string());
  in.workspace.roi = f.roi;
  if (!f.background.empty()) in.background_m = LoadDepth((dir / f.background).string(), f.scale);
  return in;
}

// Median of the valid readings of `depth` in the (2 r + 1)^2 window about (u, v); NaN if none.
double WindowMedian(const cv::Mat& depth, int u, int v, int r) {
  std::vector<float> values;
  for (int y = std::max(0, v - r); y <= std::min(depth.rows - 1, v + r); ++y) {
    for (int x = std::max(0, u - r); x <= std::min(depth.cols - 1, u + r); ++x) {
      const float d = depth.at<float>(y, x);
      if (std::isfinite(d) && d > 0.0f) values.push_back(d);
    }
  }
  if (values.empty()) return std::nan("");
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The table's plane n . p = c (|n| = 1, the camera on the side n . 0 - c < 0, i.e. c > 0) fitted
// to the ROI's readings: RANSAC over 3-point samples (seeded, so the test is deterministic, inliers
// within 5 mm), then least squares on the best sample's inliers. The table fills most of the ROI
// of each table frame.
Eigen::Vector4d FitFloorPlane(const cv::Mat& depth, const Intrinsics& k, const cv::Rect& roi) {
  std::vector<Eigen::Vector3d> points;
  for (int v = roi.y; v < roi.y + roi.height; v += 2) {
    for (int u = roi.x; u < roi.x + roi.width; u += 2) {
      const float d = depth.at<float>(v, u);
      if (std::isfinite(d) && d > 0.0f) points.push_back(BackProject(k, cv::Point2d(u, v), d));
    }
  }
  EXPECT_GT(points.size(), 1000u);
  std::mt19937_64 rng(7);
  constexpr double kInlier = 0.005;
  Eigen::Vector4d best(0, 0, 1, 0);
  std::size_t best_count = 0;
  for (int it = 0; it < 300; ++it) {
    const Eigen::Vector3d& a = points[rng() % points.size()];
    const Eigen::Vector3d& b = points[rng() % points.size()];
    const Eigen::Vector3d& c = points[rng() % points.size()];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    const double off = n.dot(a);
    std::size_t count = 0;
    for (const Eigen::Vector3d& p : points) count += std::abs(n.dot(p) - off) < kInlier;
    if (count > best_count) {
      best_count = count;
      best << n, off;
    }
  }
  // Least squares on the inliers: the normal is the smallest eigenvector of their covariance.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> in;
  for (const Eigen::Vector3d& p : points) {
    if (std::abs(best.head<3>().dot(p) - best[3]) < kInlier) in.push_back(p);
  }
  for (const Eigen::Vector3d& p : in) mean += p;
  mean /= static_cast<double>(in.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : in) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.dot(mean) < 0.0) n = -n;  // pointing away from the camera: c = n . p > 0 on the table
  Eigen::Vector4d plane;
  plane << n, n.dot(mean);
  EXPECT_GT(static_cast<double>(in.size()), 0.4 * static_cast<double>(points.size()))
      << "the ROI is not mostly one plane";
  return plane;
}

// "DBP+'s top grasp lies on an object": the ray through the grasp centre pixel meets a reading
// (median of the 5 x 5 px window about it) that stands at least kOnObjectM above the floor: the
// empty bin's reading at that pixel (median of its 5 x 5 window) or the table's plane. A grasp on
// the floor, on a bin wall (whose reading equals the empty bin's) or into a hole fails. 10 mm:
// above the SR300's and the table sensor's noise (a few mm at 0.5-0.8 m), below the thinnest
// objects of the bin (flat packs of about 15 mm).
constexpr double kOnObjectM = 0.010;

TEST_P(RealFrame, DbpPlusTopGraspLiesOnAnObject) {
  const fs::path dir = test::RealdataDir();
  if (!fs::is_directory(dir)) GTEST_SKIP() << "real-sensor frames not found at " << dir;
  const Frame& f = GetParam();
  const PlanInput in = LoadFrame(dir, f);
  PlannerOptions o;
  o.method = Method::kDbpPlus;
  const PlanResult r = Plan(in, o);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const Grasp& g = r.grasps.front();
  const int u = static_cast<int>(std::lround(g.center_px.x));
  const int v = static_cast<int>(std::lround(g.center_px.y));
  ASSERT_TRUE(f.roi.contains(cv::Point(u, v))) << g.center_px;
  const double d = WindowMedian(in.depth_m, u, v, 2);
  ASSERT_TRUE(std::isfinite(d)) << "no reading about the grasp centre " << g.center_px;
  double height_m = 0.0;
  if (!f.floor_background.empty()) {
    const cv::Mat floor = LoadDepth((dir / f.floor_background).string(), f.scale);
    const double b = WindowMedian(floor, u, v, 2);
    ASSERT_TRUE(std::isfinite(b)) << "the empty bin has no reading about " << g.center_px;
    height_m = b - d;
  } else {
    const Eigen::Vector4d plane = FitFloorPlane(in.depth_m, in.intrinsics, f.roi);
    height_m = plane[3] - plane.head<3>().dot(BackProject(in.intrinsics, g.center_px, d));
  }
  EXPECT_GE(height_m, kOnObjectM) << "the top grasp at " << g.center_px << " (reading " << d
                                  << " m) stands " << height_m << " m above the floor";
}

TEST_P(RealFrame, EveryMethodPlansAGraspInsideTheRoi) {
  const fs::path dir = test::RealdataDir();
  if (!fs::is_directory(dir)) GTEST_SKIP() << "real-sensor frames not found at " << dir;
  const Frame& f = GetParam();
  const PlanInput in = LoadFrame(dir, f);
  for (Method m : {Method::kDbp, Method::kPca, Method::kRandom}) {
    PlannerOptions o;
    o.method = m;
    const PlanResult r = Plan(in, o);
    ASSERT_EQ(r.status, PlanStatus::kOk) << ToString(m) << ": " << r.message;
    ASSERT_FALSE(r.grasps.empty());
    for (const Grasp& g : r.grasps) {
      EXPECT_TRUE(f.roi.contains(cv::Point(static_cast<int>(std::floor(g.center_px.x)),
                                           static_cast<int>(std::floor(g.center_px.y)))))
          << ToString(m) << " grasp at " << g.center_px;
      EXPECT_TRUE(g.p_CG.allFinite());
      EXPECT_GT(g.width_m, 0.0);
      EXPECT_LE(g.width_m, o.modifier.max_opening_m + 1e-12);
      EXPECT_GT(g.reach_depth_m, 0.1);
      EXPECT_LT(g.reach_depth_m, 3.0);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Realdata, RealFrame, ::testing::ValuesIn(kFrames),
                         [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace dbp
