// Shared helpers for the tests: paths and tiny synthetic scenes built inline.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "dbp/types.h"

namespace dbp::test {

inline std::filesystem::path SourceDir() { return DBP_SOURCE_DIR; }
inline std::filesystem::path FixturesDir() { return SourceDir() / "fixtures"; }
/// Real-sensor frames shipped beside the repository (may be absent).
inline std::filesystem::path RealdataDir() { return SourceDir() / ".." / "shared" / "realdata"; }

/// A fresh, empty directory under the build tree for one test's files.
inline std::filesystem::path TempDir(const std::string& name) {
  std::filesystem::path dir = std::filesystem::path(DBP_BINARY_DIR) / "test-tmp" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// The running test's own scratch folder, build/test-tmp/<prefix>_<test name>: emptied the first
/// time the test asks for it, kept on later calls, so that tests of one program can share helpers
/// and still run in parallel (ctest runs each test case as its own process).
inline std::filesystem::path TestTempDir(const std::string& prefix) {
  static std::set<std::string> made;
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = prefix + "_" + (info ? info->name() : "none");
  for (char& c : name) {
    if (c == '/') c = '_';  // parametrised tests
  }
  const std::filesystem::path dir = std::filesystem::path(DBP_BINARY_DIR) / "test-tmp" / name;
  if (made.insert(name).second) {
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
  }
  return dir;
}

/// RealSense-D435-like intrinsics for a width x height image.
inline Intrinsics TestIntrinsics(int width = 640, int height = 480) {
  Intrinsics k;
  k.fx = 615.0;
  k.fy = 615.0;
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  k.width = width;
  k.height = height;
  return k;
}

/// Flat floor at `floor_m` from the camera.
inline cv::Mat FlatDepth(int width, int height, float floor_m) {
  return cv::Mat(height, width, CV_32FC1, cv::Scalar(floor_m));
}

/// Writes an axis-aligned box top (pixels [u0, u1) x [v0, v1)) at depth `top_m`.
inline void AddBoxTop(cv::Mat& depth_m, int u0, int v0, int u1, int v1, float top_m) {
  depth_m(cv::Rect(u0, v0, u1 - u0, v1 - v0)).setTo(cv::Scalar(top_m));
}

/// Writes a box top rotated by `angle_deg` (from +u towards +v) with sides `length_px` (along the
/// angle) x `width_px`, centred at (cu, cv), at depth `top_m`.
inline void AddRotatedBoxTop(cv::Mat& depth_m, double cu, double cv_, double length_px,
                             double width_px, double angle_deg, float top_m) {
  const double a = angle_deg * CV_PI / 180.0;
  const double ca = std::cos(a), sa = std::sin(a);
  for (int v = 0; v < depth_m.rows; ++v) {
    for (int u = 0; u < depth_m.cols; ++u) {
      const double du = u - cu, dv = v - cv_;
      const double along = du * ca + dv * sa, across = -du * sa + dv * ca;
      if (std::abs(along) <= length_px / 2 && std::abs(across) <= width_px / 2) {
        depth_m.at<float>(v, u) = top_m;
      }
    }
  }
}

/// A cylinder of radius r [m] lying with its axis along u at camera depth of its axis `axis_m`,
/// spanning pixels [u0, u1), centred on row `v_center`, seen by a camera with focal length fx.
inline void AddLyingCylinder(cv::Mat& depth_m, int u0, int u1, double v_center, double axis_m,
                             double radius_m, double fx) {
  for (int v = 0; v < depth_m.rows; ++v) {
    const double y_m = (v - v_center) * axis_m / fx;  // lateral offset at the axis depth
    if (std::abs(y_m) >= radius_m) continue;
    const float z = static_cast<float>(axis_m - std::sqrt(radius_m * radius_m - y_m * y_m));
    for (int u = u0; u < u1; ++u) {
      if (z < depth_m.at<float>(v, u)) depth_m.at<float>(v, u) = z;
    }
  }
}

/// Uniform double in [0, 1) from 53 high bits: the same on every standard library.
inline double Uniform01(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }

/// Seed for property sweeps: DBP_TEST_SEED if set, else `fallback`.
inline uint64_t TestSeed(uint64_t fallback) {
  const char* s = std::getenv("DBP_TEST_SEED");
  return s ? std::stoull(s) : fallback;
}
/// Iteration count for property sweeps: DBP_TEST_ITERATIONS if set, else `fallback`.
inline int TestIterations(int fallback) {
  const char* s = std::getenv("DBP_TEST_ITERATIONS");
  return s ? std::stoi(s) : fallback;
}

}  // namespace dbp::test
