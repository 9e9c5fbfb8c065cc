// The gripper footprint check (footprint.h) and the DBP+ planner (dbp_plus.h) on synthetic depth
// images built here.
#include "dbp/footprint.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "dbp/config.h"
#include "dbp/dbp_plus.h"
#include "dbp/json.h"
#include "dbp/planner.h"
#include "fixture.h"
#include "../../lib/src/dbp_plus_internal.h"  // white-box: the walks' rounding
#include "../../lib/src/isa.h"  // white-box: choose the obstacle map's kernel

namespace dbp {
namespace {

using test::AddBoxTop;
using test::AddLyingCylinder;
using test::FlatDepth;
using test::TestIntrinsics;

constexpr int kW = 640, kH = 480;
constexpr double kFx = 615.0;
constexpr double kCx = (kW - 1) / 2.0, kCy = (kH - 1) / 2.0;

std::string Thrown(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

// Pixel column of lateral position x [m] at depth z [m].
double U(double x_m, double z_m) { return kCx + kFx * x_m / z_m; }
double V(double y_m, double z_m) { return kCy + kFx * y_m / z_m; }

// An axis-aligned box top given in metres (lateral centre, size along x and y) at depth z, its
// pixels set to `value` (default: z; 0 for a hole without readings).
void AddMetricBox(cv::Mat& depth, double x_m, double y_m, double sx_m, double sy_m, float z_m,
                  float value = -1.0f) {
  const int u0 = static_cast<int>(std::ceil(U(x_m - sx_m / 2, z_m)));
  const int u1 = static_cast<int>(std::floor(U(x_m + sx_m / 2, z_m))) + 1;
  const int v0 = static_cast<int>(std::ceil(V(y_m - sy_m / 2, z_m)));
  const int v1 = static_cast<int>(std::floor(V(y_m + sy_m / 2, z_m))) + 1;
  AddBoxTop(depth, u0, v0, u1, v1, value < 0.0f ? z_m : value);
}

ObstacleMap Map(const cv::Mat& depth, const FootprintOptions& o = FootprintOptions(),
                const Workspace& ws = Workspace()) {
  return MakeObstacleMap(depth, TestIntrinsics(kW, kH), ws, o);
}

TEST(FootprintOptions, DefaultsAreThe2F85OfTheRobotsFolder) {
  // robots/README.md: stroke 85 mm, pads 22 mm wide and 10 mm thick, fingers 60 mm below a
  // 115 x 70 mm palm.
  const FootprintOptions o;
  EXPECT_DOUBLE_EQ(o.stroke_m, 0.085);
  EXPECT_DOUBLE_EQ(o.finger_width_m, 0.022);
  EXPECT_DOUBLE_EQ(o.finger_thickness_m, 0.010);
  EXPECT_DOUBLE_EQ(o.finger_length_m, 0.060);
  EXPECT_DOUBLE_EQ(o.palm_length_m, 0.115);
  EXPECT_DOUBLE_EQ(o.palm_width_m, 0.070);
  EXPECT_NO_THROW(o.Validate());
}

TEST(FootprintOptions, ImpossibleGrippersAreRefusedByNameWithTheValue) {
  const auto message = [](const std::function<void(FootprintOptions&)>& set) {
    FootprintOptions o;
    set(o);
    return Thrown([&] { o.Validate(); });
  };
  std::string m = message([](FootprintOptions& o) { o.finger_width_m = -0.01; });
  EXPECT_NE(m.find("footprint.finger_width_m"), std::string::npos) << m;
  EXPECT_NE(m.find("-0.01"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.finger_thickness_m = 0.09; });
  EXPECT_NE(m.find("footprint.finger_thickness_m"), std::string::npos) << m;
  EXPECT_NE(m.find("0.09"), std::string::npos) << m;
  EXPECT_NE(m.find("stroke"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.palm_length_m = 0.1; });  // < 0.085 + 2 x 0.01
  EXPECT_NE(m.find("footprint.palm_length_m"), std::string::npos) << m;
  EXPECT_NE(m.find("0.1"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.palm_width_m = 0.02; });  // narrower than a pad
  EXPECT_NE(m.find("footprint.palm_width_m"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.stroke_m = 0.0; });
  EXPECT_NE(m.find("footprint.stroke_m"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.finger_clearance_m = std::nan(""); });
  EXPECT_NE(m.find("footprint.finger_clearance_m"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.rim_depth_m = -1.0; });
  EXPECT_NE(m.find("footprint.rim_depth_m"), std::string::npos) << m;
  m = message([](FootprintOptions& o) { o.finger_length_m = std::numeric_limits<double>::infinity(); });
  EXPECT_NE(m.find("footprint.finger_length_m"), std::string::npos) << m;
}

// Every size, fed NaN, a negative value or zero, is refused with its own name and the value; so
// are the three grippers that cannot be built (a finger as thick as the stroke, a palm shorter
// than the fully open fingers, a palm narrower than a pad) and bad clearances.
TEST(FootprintOptions, EveryBadFieldIsNamedWithItsValue) {
  struct Case {
    const char* field;
    double FootprintOptions::*member;
    double value;
    const char* shown;  // how the value appears in the message
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Case cases[] = {
      {"stroke_m", &FootprintOptions::stroke_m, nan, "nan"},
      {"stroke_m", &FootprintOptions::stroke_m, -0.085, "-0.085"},
      {"finger_width_m", &FootprintOptions::finger_width_m, nan, "nan"},
      {"finger_width_m", &FootprintOptions::finger_width_m, 0.0, "got 0"},
      {"finger_thickness_m", &FootprintOptions::finger_thickness_m, nan, "nan"},
      {"finger_thickness_m", &FootprintOptions::finger_thickness_m, -0.01, "-0.01"},
      {"finger_thickness_m", &FootprintOptions::finger_thickness_m, 0.085, "0.085"},  // = stroke
      {"finger_length_m", &FootprintOptions::finger_length_m, nan, "nan"},
      {"finger_length_m", &FootprintOptions::finger_length_m, -0.06, "-0.06"},
      {"palm_length_m", &FootprintOptions::palm_length_m, nan, "nan"},
      {"palm_length_m", &FootprintOptions::palm_length_m, -0.115, "-0.115"},
      // Narrower than the open fingers: 0.085 + 2 x 0.010 = 0.105 > 0.104.
      {"palm_length_m", &FootprintOptions::palm_length_m, 0.104, "0.104"},
      {"palm_width_m", &FootprintOptions::palm_width_m, nan, "nan"},
      {"palm_width_m", &FootprintOptions::palm_width_m, 0.021, "0.021"},  // < a 22 mm pad
      {"finger_clearance_m", &FootprintOptions::finger_clearance_m, -0.001, "-0.001"},
      {"palm_clearance_m", &FootprintOptions::palm_clearance_m, nan, "nan"},
      {"palm_clearance_m", &FootprintOptions::palm_clearance_m, 0.2, "0.2"},
      {"rim_depth_m", &FootprintOptions::rim_depth_m, nan, "nan"},
  };
  for (const Case& c : cases) {
    FootprintOptions o;
    o.*c.member = c.value;
    const std::string m = Thrown([&] { o.Validate(); });
    EXPECT_NE(m.find(std::string("footprint.") + c.field), std::string::npos) << m;
    EXPECT_NE(m.find(c.shown), std::string::npos) << c.field << " = " << c.value << ": " << m;
  }
  // Through the planner too, before any pixel is read.
  PlanInput in;
  in.depth_m = FlatDepth(kW, kH, 0.7f);
  in.intrinsics = TestIntrinsics(kW, kH);
  PlannerOptions o;
  o.method = Method::kDbpPlus;
  o.footprint.palm_length_m = 0.1;
  const std::string m = Thrown([&] { Plan(in, o); });
  EXPECT_NE(m.find("footprint.palm_length_m"), std::string::npos) << m;
  EXPECT_NE(m.find("0.1"), std::string::npos) << m;
}

TEST(ObstacleMap, OutsideTheWorkspaceAndOpenHolesAreObstaclesAtTheRim) {
  cv::Mat depth = FlatDepth(kW, kH, 0.8f);
  depth.at<float>(100, 100) = 0.0f;   // a hole that leaves the workspace (its edge is row 50)
  for (int v = 40; v <= 101; ++v) depth.at<float>(v, 100) = v % 2 ? 0.0f : std::nanf("");
  depth.at<float>(300, 0) = 0.0f;     // a hole at the image's border
  depth.at<float>(10, 10) = 0.9f;  // outside the workspace, deeper than the rim
  depth.at<float>(11, 10) = 0.4f;  // outside the workspace, above the rim
  Workspace ws;
  ws.roi = cv::Rect(50, 50, 540, 380);
  FootprintOptions o;
  o.rim_depth_m = 0.5;
  o.hole_reach_px = 0;  // every pixel of an open hole at the rim
  const ObstacleMap map = Map(depth, o, ws);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(100, 100), 0.5f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(101, 100), 0.5f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(300, 0), 0.5f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(10, 10), 0.5f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(11, 10), 0.4f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(200, 200), 0.8f);
  EXPECT_EQ(map.known.at<uint8_t>(200, 200), 1);
  EXPECT_EQ(map.known.at<uint8_t>(100, 100), 0);
  EXPECT_EQ(map.known.at<uint8_t>(10, 10), 0);
  EXPECT_EQ(map.inside.at<uint8_t>(10, 10), 0);
  EXPECT_EQ(map.inside.at<uint8_t>(100, 100), 1);
  // The wall outside stands where the camera saw it: its lateral depth is the reading.
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(10, 10), 0.9f);
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(100, 100), 0.5f);
  EXPECT_EQ(map.num_no_reading, 63);
}

// A chain of dropouts that joins a hole outside the workspace is still a dropout where readings
// lie beside it (within hole_reach_px); the part of an open hole farther from every reading
// stays at the rim.
TEST(ObstacleMap, OpenHolesNearReadingsTakeTheDeepestOfThem) {
  cv::Mat depth = FlatDepth(kW, kH, 0.8f);
  AddBoxTop(depth, 200, 100, 260, 160, 0.6f);  // a block on the floor, its left edge at u = 200
  // A dropout chain 2 px wide along the block's left edge, from outside the workspace (v < 50).
  for (int v = 40; v < 160; ++v) depth.at<float>(v, 199) = depth.at<float>(v, 200) = 0.0f;
  // A 20 x 20 px hole across the workspace's edge (v = 50): open, mostly far from readings.
  AddBoxTop(depth, 400, 40, 420, 60, 0.0f);
  Workspace ws;
  ws.roi = cv::Rect(50, 50, 540, 380);
  FootprintOptions o;
  o.rim_depth_m = 0.5;
  ASSERT_EQ(o.hole_reach_px, 2);
  const ObstacleMap map = Map(depth, o, ws);
  // The chain inside the workspace: the floor beside it (0.8 m), the block's side deepest.
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(120, 199), 0.8f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(120, 200), 0.8f);
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(120, 200), 0.8f);
  EXPECT_EQ(map.known.at<uint8_t>(120, 200), 0);
  // Outside the workspace it rises to the rim where the readings beside it stand, as they do.
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(45, 199), 0.5f);
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(45, 199), 0.8f);
  // The wide hole's pixels far from readings: at the rim on their ray.
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(45, 410), 0.5f);
  // The wide hole: its pixels within 2 px of a reading inside take it, the others the rim.
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(58, 419), 0.8f);  // 1 px from the reading at u = 420
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(55, 410), 0.5f);  // 5 px from every reading
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(58, 410), 0.8f);  // 2 px above row 60's readings
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(57, 410), 0.5f);  // 3 px
}

// A hole that readings enclose inside the workspace is a shadow beside a depth edge or a dropout
// on one surface: the surface there is the deepest reading on its border.
TEST(ObstacleMap, EnclosedHolesTakeTheDeepestReadingOnTheirBorder) {
  cv::Mat depth = FlatDepth(kW, kH, 0.8f);
  AddBoxTop(depth, 200, 200, 260, 260, 0.6f);   // a block on the floor
  AddBoxTop(depth, 260, 210, 266, 250, 0.0f);   // its shadow on the floor beside it
  AddBoxTop(depth, 220, 220, 224, 224, 0.0f);   // a dropout on its top
  FootprintOptions o;
  o.rim_depth_m = 0.5;
  const ObstacleMap map = Map(depth, o);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(230, 262), 0.8f);
  EXPECT_FLOAT_EQ(map.lateral_m.at<float>(230, 262), 0.8f);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(221, 221), 0.6f);
  EXPECT_EQ(map.known.at<uint8_t>(230, 262), 0);
  EXPECT_EQ(map.known.at<uint8_t>(221, 221), 0);
}

// A patch of readings that holes surround and that is smaller than a finger pad (22 x 10 mm) is
// flying or specular pixels: it becomes part of the hole. A patch larger than a pad stays.
TEST(ObstacleMap, SpecklesSmallerThanAPadInsideAHoleAreNoSurface) {
  cv::Mat depth = FlatDepth(kW, kH, 0.8f);
  AddMetricBox(depth, 0.0, 0.0, 0.12, 0.12, 0.8f, 0.0f);       // a hole 120 mm wide
  AddMetricBox(depth, -0.012, 0.0, 0.012, 0.012, 0.4f);         // 144 mm^2 at 0.4 m
  AddMetricBox(depth, 0.015, 0.0, 0.02, 0.02, 0.4f);            // 400 mm^2 at 0.4 m
  FootprintOptions o;
  o.rim_depth_m = 0.5;
  const ObstacleMap map = Map(depth, o);
  const int v = static_cast<int>(std::lround(V(0.0, 0.4)));
  const int speck = static_cast<int>(std::lround(U(-0.012, 0.4)));
  const int patch = static_cast<int>(std::lround(U(0.015, 0.4)));
  EXPECT_EQ(map.known.at<uint8_t>(v, speck), 0);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(v, speck), 0.8f);  // the hole's border: the floor
  EXPECT_EQ(map.known.at<uint8_t>(v, patch), 1);
  EXPECT_FLOAT_EQ(map.depth_m.at<float>(v, patch), 0.4f);
  // The same speck touching the floor (no hole about it) is a surface.
  cv::Mat on_floor = FlatDepth(kW, kH, 0.8f);
  AddMetricBox(on_floor, -0.012, 0.0, 0.012, 0.012, 0.4f);
  EXPECT_EQ(Map(on_floor, o).known.at<uint8_t>(v, speck), 1);
}

TEST(ObstacleMap, EstimatesTheRimFromTheEmptyContainer) {
  // An empty bin: floor at 0.8 m, walls rising to a rim at 0.55 m around it.
  cv::Mat background = FlatDepth(kW, kH, 0.8f);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      const int edge = std::min({u, v, kW - 1 - u, kH - 1 - v});
      if (edge < 60) background.at<float>(v, u) = 0.55f + 0.25f * edge / 60.0f;
    }
  }
  cv::Mat depth = background.clone();
  AddBoxTop(depth, 300, 200, 340, 260, 0.7f);
  const ObstacleMap map =
      MakeObstacleMap(depth, TestIntrinsics(kW, kH), Workspace(), FootprintOptions(), background);
  // The 5 % of the background's readings closest to the camera: the walls' outer 7 px (15,360 of
  // the 307,200 pixels), 0.55 + 0.25 x 7 / 60 = 0.579 m; give it 10 px. The median would be
  // the floor.
  EXPECT_GE(map.rim_depth_m, 0.55);
  EXPECT_LE(map.rim_depth_m, 0.55 + 0.25 * 10 / 60.0);
  const std::string m = Thrown([&] {
    MakeObstacleMap(depth, TestIntrinsics(kW, kH), Workspace(), FootprintOptions(),
                    cv::Mat(10, 10, CV_32FC1, cv::Scalar(0.8f)));
  });
  EXPECT_NE(m.find("background"), std::string::npos) << m;
}

TEST(ObstacleMap, EstimatesTheRimFromTheReadingsOutsideTheWorkspace) {
  cv::Mat depth = FlatDepth(kW, kH, 0.8f);
  Workspace ws;
  ws.roi = cv::Rect(100, 100, 440, 280);
  depth.setTo(cv::Scalar(0.55f));
  depth(*ws.roi).setTo(cv::Scalar(0.8f));
  const ObstacleMap map = Map(depth, FootprintOptions(), ws);
  EXPECT_FLOAT_EQ(static_cast<float>(map.rim_depth_m), 0.55f);
  // A frame without any reading cannot be estimated.
  const std::string m = Thrown([] { Map(FlatDepth(kW, kH, 0.0f)); });
  EXPECT_NE(m.find("footprint.rim_depth_m"), std::string::npos) << m;
}

// The obstacle map as its definition reads (footprint.h), pixel by pixel, with OpenCV's
// per-pixel connected-component labelling: the reference for MakeObstacleMap's run-based
// labelling and its fused passes. `rim` is the rim depth (given, not estimated).
ObstacleMap ReferenceMap(const cv::Mat& depth, const Intrinsics& k, const Workspace& ws,
                         const FootprintOptions& o, float rim) {
  const int w = depth.cols, h = depth.rows;
  const bool whole = !ws.roi && ws.mask.empty();
  ObstacleMap map;
  map.intrinsics = k;
  map.rim_depth_m = rim;
  map.inside = cv::Mat(h, w, CV_8UC1);
  cv::Mat valid(h, w, CV_8UC1);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      map.inside.at<uint8_t>(v, u) = whole || ws.Contains(u, v);
      valid.at<uint8_t>(v, u) = IsValidDepth(depth.at<float>(v, u));
    }
  }
  cv::Mat labels, stats, centroids;
  const auto at_border = [&](int i) {
    const int x = stats.at<int>(i, cv::CC_STAT_LEFT), y = stats.at<int>(i, cv::CC_STAT_TOP);
    return x == 0 || y == 0 || x + stats.at<int>(i, cv::CC_STAT_WIDTH) == w ||
           y + stats.at<int>(i, cv::CC_STAT_HEIGHT) == h;
  };
  // Speckles: 4-connected patches of readings off the border, smaller than a pad, when there
  // are at least two patches.
  const int n = cv::connectedComponentsWithStats(valid, labels, stats, centroids, 4, CV_32S);
  if (cv::countNonZero(valid) < w * h && n > 2) {
    std::vector<double> area(n, 0.0);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const double d = depth.at<float>(v, u);
        area[labels.at<int>(v, u)] += d * d * (1.0 / (k.fx * k.fy));
      }
    }
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const int i = labels.at<int>(v, u);
        if (i > 0 && !at_border(i) && area[i] < o.finger_width_m * o.finger_thickness_m) {
          valid.at<uint8_t>(v, u) = 0;
        }
      }
    }
  }
  // Holes: 8-connected; open ones at the rim, enclosed ones at their deepest 4-neighbour.
  cv::Mat holes = 1 - valid;
  const int m = cv::connectedComponentsWithStats(holes, labels, stats, centroids, 8, CV_32S);
  std::vector<char> open(m, 0);
  std::vector<float> deepest(m, 0.0f);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const int i = labels.at<int>(v, u);
      if (i == 0) continue;
      open[i] = open[i] || at_border(i) || !map.inside.at<uint8_t>(v, u);
      const int nb[4][2] = {{u - 1, v}, {u + 1, v}, {u, v - 1}, {u, v + 1}};
      for (const auto& p : nb) {
        if (p[0] >= 0 && p[1] >= 0 && p[0] < w && p[1] < h && valid.at<uint8_t>(p[1], p[0])) {
          deepest[i] = std::max(deepest[i], depth.at<float>(p[1], p[0]));
        }
      }
    }
  }
  map.depth_m = cv::Mat(h, w, CV_32FC1);
  map.lateral_m = cv::Mat(h, w, CV_32FC1);
  map.known = cv::Mat(h, w, CV_8UC1);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float d = depth.at<float>(v, u);
      const int i = labels.at<int>(v, u);
      float fill = open[i] || deepest[i] <= 0.0f ? rim : deepest[i], fill_lateral = fill;
      const bool ok = valid.at<uint8_t>(v, u), in = map.inside.at<uint8_t>(v, u);
      // In an open hole: the deepest reading within hole_reach_px along both axes (inside the
      // workspace, of the readings inside it), when there is one, raised to the rim outside.
      if (!ok && open[i]) {
        float near = 0.0f;
        for (int y = v - o.hole_reach_px; y <= v + o.hole_reach_px; ++y) {
          for (int x = u - o.hole_reach_px; x <= u + o.hole_reach_px; ++x) {
            if (x >= 0 && y >= 0 && x < w && y < h && valid.at<uint8_t>(y, x) &&
                (map.inside.at<uint8_t>(y, x) || !in)) {
              near = std::max(near, depth.at<float>(y, x));
            }
          }
        }
        if (near > 0.0f) {
          fill = in ? near : std::min(near, rim);
          fill_lateral = near;
        }
      }
      map.depth_m.at<float>(v, u) = !ok ? fill : in ? d : std::min(d, rim);
      map.lateral_m.at<float>(v, u) = ok ? d : fill_lateral;
      map.known.at<uint8_t>(v, u) = ok && in;
      map.num_no_reading += !ok;
    }
  }
  for (int u = 0; u < w; ++u) map.xn.push_back((u - k.cx) / k.fx);
  for (int v = 0; v < h; ++v) map.yn.push_back((v - k.cy) / k.fy);
  // Cells: the first closest pixel in raster order; blocks: the closest depth and the lateral
  // box of the points.
  constexpr int kC = ObstacleMap::kCell, kB = ObstacleMap::kBlock;
  map.coarse_m = cv::Mat((h + kC - 1) / kC, (w + kC - 1) / kC, CV_32FC1,
                         cv::Scalar(std::numeric_limits<float>::infinity()));
  map.coarse_px = cv::Mat(map.coarse_m.size(), CV_32SC2, cv::Scalar(0, 0));
  map.coarse_lateral_m = cv::Mat(map.coarse_m.size(), CV_32FC1, cv::Scalar(0));
  map.coarse_known_m =
      cv::Mat(map.coarse_m.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  map.coarse_known_px = cv::Mat(map.coarse_m.size(), CV_32SC2, cv::Scalar(-1, -1));
  map.block_min_m = cv::Mat((h + kB - 1) / kB, (w + kB - 1) / kB, CV_32FC1,
                            cv::Scalar(std::numeric_limits<float>::infinity()));
  const double inf = std::numeric_limits<double>::infinity();
  map.block_box_m = cv::Mat(map.block_min_m.size(), CV_64FC4, cv::Scalar(inf, -inf, inf, -inf));
  map.min_depth_m = inf;
  map.max_raised_lateral_m = 0.0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float d = map.depth_m.at<float>(v, u), l = map.lateral_m.at<float>(v, u);
      if (d < map.coarse_m.at<float>(v / kC, u / kC)) {
        map.coarse_m.at<float>(v / kC, u / kC) = d;
        map.coarse_px.at<cv::Vec2i>(v / kC, u / kC) = cv::Vec2i(u, v);
        map.coarse_lateral_m.at<float>(v / kC, u / kC) = l;
      }
      if (map.known.at<uint8_t>(v, u) && d < map.coarse_known_m.at<float>(v / kC, u / kC)) {
        map.coarse_known_m.at<float>(v / kC, u / kC) = d;
        map.coarse_known_px.at<cv::Vec2i>(v / kC, u / kC) = cv::Vec2i(u, v);
      }
      float& b = map.block_min_m.at<float>(v / kB, u / kB);
      b = std::min(b, d);
      cv::Vec4d& box = map.block_box_m.at<cv::Vec4d>(v / kB, u / kB);
      const double x = map.xn[u] * l, y = map.yn[v] * l;
      box = cv::Vec4d(std::min(box[0], x), std::max(box[1], x), std::min(box[2], y),
                      std::max(box[3], y));
      map.min_depth_m = std::min(map.min_depth_m, static_cast<double>(d));
      map.max_depth_m = std::max(map.max_depth_m, static_cast<double>(d));
      map.max_lateral_m = std::max(map.max_lateral_m, static_cast<double>(l));
      if (l > d) map.max_raised_lateral_m = std::max(map.max_raised_lateral_m, double(l));
    }
  }
  return map;
}

// Whether two images have the same size, type and bytes.
bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int v = 0; v < a.rows; ++v) {
    if (std::memcmp(a.ptr(v), b.ptr(v), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

// Random frames with every kind of hole: scattered dropouts (single pixels and clumps), larger
// holes with speckles of readings inside (some smaller than a pad, some not, some touching the
// hole's edge), holes at the image's border, NaN, inf and negative readings, sizes that are no
// multiple of the cells or blocks, and workspaces given by a ROI, a mask or both.
TEST(ObstacleMap, PropertyEqualsThePixelByPixelDefinition) {
  std::mt19937_64 rng(test::TestSeed(17));
  const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  const auto integer = [&](int lo, int hi) { return lo + static_cast<int>(rng() % (hi - lo + 1)); };
  const float kBad[] = {0.0f, std::nanf(""), std::numeric_limits<float>::infinity(), -0.3f};
  const int iterations = test::TestIterations(150);
  for (int it = 0; it < iterations; ++it) {
    const int w = integer(1, 90), h = integer(1, 70);
    Intrinsics k;
    k.fx = uniform(20.0, 300.0);
    k.fy = k.fx * uniform(0.8, 1.25);
    k.cx = uniform(-10.0, w + 10.0);
    k.cy = uniform(-10.0, h + 10.0);
    cv::Mat depth(h, w, CV_32FC1);
    const double base = uniform(0.3, 1.2), slope = uniform(-0.01, 0.01);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        depth.at<float>(v, u) = static_cast<float>(base + slope * (u - v) + uniform(-0.02, 0.02));
      }
    }
    const double dropout = it % 4 == 0 ? 0.0 : uniform(0.0, 0.4);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        if (test::Uniform01(rng) < dropout) depth.at<float>(v, u) = kBad[rng() % 4];
      }
    }
    for (int r = integer(0, 4); r > 0; --r) {
      const int x0 = integer(-5, w), y0 = integer(-5, h);
      const cv::Rect hole =
          cv::Rect(x0, y0, integer(1, 30), integer(1, 30)) & cv::Rect(0, 0, w, h);
      depth(hole).setTo(cv::Scalar(kBad[rng() % 4]));
      for (int s = integer(0, 3); s > 0 && !hole.empty(); --s) {
        const cv::Rect speck = cv::Rect(integer(hole.x, hole.x + hole.width - 1),
                                        integer(hole.y, hole.y + hole.height - 1),
                                        integer(1, 6), integer(1, 6)) &
                               hole;
        depth(speck).setTo(cv::Scalar(uniform(0.2, 1.0)));
      }
    }
    Workspace ws;
    const int kind = it % 4;  // 0 whole image, 1 ROI, 2 mask, 3 both
    if (kind == 1 || kind == 3) {
      const int x = integer(0, w - 1), y = integer(0, h - 1);
      ws.roi = cv::Rect(x, y, integer(1, w - x), integer(1, h - y));
    }
    if (kind >= 2) {
      ws.mask = cv::Mat(h, w, CV_8UC1);
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) ws.mask.at<uint8_t>(v, u) = rng() % 8 ? 255 : 0;
      }
    }
    FootprintOptions o;
    o.rim_depth_m = uniform(0.2, 1.0);
    o.hole_reach_px = integer(0, 4);
    const ObstacleMap want = ReferenceMap(depth, k, ws, o, static_cast<float>(o.rim_depth_m));
    // In every instruction set the row kernel is compiled for; twice in the first, where the
    // second map reuses the first one's buffers once it is dropped.
    for (int pass = 0; pass < 4; ++pass) {
      const internal::Isa isa = pass < 2 ? internal::Isa::kBaseline
                                         : pass == 2 ? internal::Isa::kAvx2 : internal::Isa::kAvx512;
      if (!internal::IsaSupported(isa)) continue;
      internal::IsaOverride().store(static_cast<int>(isa));
      const ObstacleMap got = MakeObstacleMap(depth, k, ws, o);
      internal::IsaOverride().store(-1);
      SCOPED_TRACE("iteration " + std::to_string(it) + ", pass " + std::to_string(pass) + ", " +
                   std::to_string(w) + "x" + std::to_string(h));
      EXPECT_TRUE(SameBytes(got.inside, want.inside));
      EXPECT_TRUE(SameBytes(got.depth_m, want.depth_m));
      EXPECT_TRUE(SameBytes(got.known, want.known));
      EXPECT_TRUE(SameBytes(got.lateral_m, want.lateral_m));
      EXPECT_TRUE(SameBytes(got.coarse_m, want.coarse_m));
      EXPECT_TRUE(SameBytes(got.coarse_px, want.coarse_px));
      EXPECT_TRUE(SameBytes(got.coarse_lateral_m, want.coarse_lateral_m));
      EXPECT_TRUE(SameBytes(got.coarse_known_m, want.coarse_known_m));
      EXPECT_TRUE(SameBytes(got.coarse_known_px, want.coarse_known_px));
      EXPECT_TRUE(SameBytes(got.block_min_m, want.block_min_m));
      EXPECT_TRUE(SameBytes(got.block_box_m, want.block_box_m));
      EXPECT_EQ(got.min_depth_m, want.min_depth_m);
      EXPECT_EQ(got.max_depth_m, want.max_depth_m);
      EXPECT_EQ(got.max_lateral_m, want.max_lateral_m);
      EXPECT_EQ(got.max_raised_lateral_m, want.max_raised_lateral_m);
      EXPECT_EQ(got.num_no_reading, want.num_no_reading);
      EXPECT_EQ(got.xn, want.xn);
      EXPECT_EQ(got.yn, want.yn);
      if (::testing::Test::HasFailure()) return;
    }
  }
}

// The walks' inline rounding equals std::lround: on halves (either sign), their neighbours one
// ulp away, integers, random values and values too large for the fast path.
TEST(RoundHalfAway, EqualsLround) {
  std::mt19937_64 rng(test::TestSeed(5));
  std::vector<double> xs = {0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994,
                            -0.49999999999999994, 1e9 + 0.5, -1e9 - 0.5, 1.5e9, -1.5e9};
  for (int i = 0; i < 20000; ++i) {
    const double half = static_cast<double>(static_cast<int>(rng() % 4000) - 2000) + 0.5;
    xs.push_back(half);
    xs.push_back(std::nextafter(half, 1e300));
    xs.push_back(std::nextafter(half, -1e300));
    xs.push_back(std::floor(half));
    xs.push_back((test::Uniform01(rng) - 0.5) * 2000.0);
  }
  for (const double x : xs) {
    EXPECT_EQ(internal::RoundHalfAway(x), static_cast<int>(std::lround(x))) << x;
  }
}

// The closing lines' steps, rounded in every instruction set, equal RoundHalfAway of the walk's
// positions c + i s dir (s = +-0.5 px), also where a position lies within a few ulps of a half:
// there a fused multiply-add (one rounding instead of two) would give the other pixel.
TEST(RoundSteps, EqualsRoundHalfAwayOfEachStepInEveryInstructionSet) {
  std::mt19937_64 rng(test::TestSeed(9));
  constexpr int kCount = 37;  // not a multiple of any vector width
  int near_half = 0, compared = 0;
  for (const internal::Isa isa :
       {internal::Isa::kBaseline, internal::Isa::kAvx2, internal::Isa::kAvx512}) {
    if (!internal::IsaSupported(isa)) continue;
    const internal::RoundStepsFn round_steps = internal::RoundStepsFor(isa);
    for (int it = 0; it < 20000; ++it) {
      const double angle = test::Uniform01(rng) * M_PI;
      const double s = it % 2 == 0 ? 0.5 : -0.5;
      const cv::Point2d dir(std::cos(angle), std::sin(angle));
      const int first = 1 + static_cast<int>(rng() % 300);
      cv::Point2d c(test::Uniform01(rng) * 640.0, test::Uniform01(rng) * 480.0);
      if (it % 4 < 2) {
        // Put one step's position a rounding away from a half.
        const int j = static_cast<int>(rng() % kCount);
        const double half = std::floor(c.x + (first + j) * s * dir.x) + 0.5;
        c.x = half - (first + j) * s * dir.x;
      }
      int u[kCount], v[kCount];
      round_steps(c, cv::Point2d(s * dir.x, s * dir.y), first, kCount, u, v);
      for (int j = 0; j < kCount; ++j) {
        const int i = first + j;
        const double x = c.x + i * s * dir.x, y = c.y + i * s * dir.y;
        near_half += std::abs(std::abs(x - std::trunc(x)) - 0.5) < 1e-12;
        ++compared;
        ASSERT_EQ(u[j], internal::RoundHalfAway(x))
            << "isa " << static_cast<int>(isa) << ", x " << x;
        ASSERT_EQ(v[j], internal::RoundHalfAway(y))
            << "isa " << static_cast<int>(isa) << ", y " << y;
      }
    }
  }
  EXPECT_GT(near_half, 1000);
  RecordProperty("steps_compared", compared);
}

// FindSceneTops against its definition, cell by cell over every other cell: on random frames
// with holes and workspaces, from the map's cells of known pixels and from the image itself
// (a map without them).
TEST(FindSceneTops, PropertyEqualsTheCellByCellDefinition) {
  std::mt19937_64 rng(test::TestSeed(29));
  const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  const int iterations = test::TestIterations(40);
  int tops_found = 0;
  for (int it = 0; it < iterations; ++it) {
    const int w = 20 + static_cast<int>(rng() % 140), h = 20 + static_cast<int>(rng() % 100);
    cv::Mat depth(h, w, CV_32FC1);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const double bump = 0.05 * std::sin(u * 0.2 + it) * std::cos(v * 0.15);
        depth.at<float>(v, u) = test::Uniform01(rng) < 0.05
                                    ? 0.0f
                                    : static_cast<float>(0.7 + bump + uniform(-0.003, 0.003));
      }
    }
    Workspace ws;
    if (it % 2 == 1) ws.roi = cv::Rect(3, 2, w - 6, h - 5);
    Intrinsics k = TestIntrinsics(w, h);
    k.fx = uniform(100.0, 700.0);
    FootprintOptions o;
    o.rim_depth_m = 0.6;
    const double radius_m = uniform(0.005, 0.04);
    const int max_tops = 1 + static_cast<int>(rng() % 30);
    ObstacleMap map = MakeObstacleMap(depth, k, ws, o);
    // The definition: each cell's first closest known pixel; a cell is a top when no other
    // cell's pixel within fx * radius / depth of it is closer, or as close and earlier.
    constexpr int kC = ObstacleMap::kCell;
    const int cw = (w + kC - 1) / kC, ch = (h + kC - 1) / kC;
    std::vector<cv::Point> point(cw * ch, cv::Point(-1, -1));
    std::vector<float> closest(cw * ch, std::numeric_limits<float>::infinity());
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const int c = (v / kC) * cw + u / kC;
        if (map.known.at<uint8_t>(v, u) && map.depth_m.at<float>(v, u) < closest[c]) {
          closest[c] = map.depth_m.at<float>(v, u);
          point[c] = {u, v};
        }
      }
    }
    std::vector<int> want;
    for (int i = 0; i < cw * ch; ++i) {
      if (point[i].x < 0) continue;
      const double r = k.fx * radius_m / closest[i];
      bool top = true;
      for (int j = 0; j < cw * ch && top; ++j) {
        if (j == i || point[j].x < 0) continue;
        const double du = point[j].x - point[i].x, dv = point[j].y - point[i].y;
        const bool first = closest[j] < closest[i] || (closest[j] == closest[i] && j < i);
        top = !(du * du + dv * dv <= r * r && first);
      }
      if (top) want.push_back(i);
    }
    std::sort(want.begin(), want.end(), [&](int a, int b) {
      return closest[a] != closest[b] ? closest[a] < closest[b] : a < b;
    });
    if (static_cast<int>(want.size()) > max_tops) want.resize(max_tops);
    std::vector<cv::Point> want_px;
    for (const int i : want) want_px.push_back(point[i]);
    tops_found += !want_px.empty();
    SCOPED_TRACE("iteration " + std::to_string(it));
    EXPECT_EQ(FindSceneTops(map, radius_m, max_tops), want_px);
    map.coarse_known_m.release();
    map.coarse_known_px.release();
    EXPECT_EQ(FindSceneTops(map, radius_m, max_tops), want_px);
  }
  EXPECT_EQ(tops_found, iterations);
}

TEST(MinDepthUnder, UsesThePerspectiveOfTheIntrinsics) {
  // A 20 mm block top at 0.5 m, 150 mm right of the optical axis, over a floor at 0.7 m.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.15, 0.0, 0.02, 0.02, 0.5f);
  const ObstacleMap map = Map(depth);
  LateralRect over;
  over.center_m = {0.15, 0.0};
  over.half_along_m = over.half_across_m = 0.005;
  for (const bool coarse : {false, true}) {
    EXPECT_NEAR(MinDepthUnder(map, over, 0.0, 10.0, 0.0, coarse), 0.5, 1e-6) << coarse;
  }
  // Where a fixed pixels-per-metre at the floor's depth would put the block (its pixels seen at
  // 0.7 m): nothing is seen there, the block hides that part of the floor.
  LateralRect wrong = over;
  wrong.center_m = {0.15 * 0.7 / 0.5, 0.0};
  EXPECT_TRUE(std::isinf(MinDepthUnder(map, wrong, 0.0, 10.0, 0.0, false)));
  LateralRect floor = over;
  floor.center_m = {-0.15, 0.0};
  EXPECT_NEAR(MinDepthUnder(map, floor, 0.0, 10.0, 0.0, false), 0.7, 1e-6);
  // The depth range excludes the block.
  EXPECT_NEAR(MinDepthUnder(map, over, 0.6, 10.0, 0.0, false), 0.7, 1e-6);
  EXPECT_TRUE(std::isinf(MinDepthUnder(map, over, 0.8, 10.0, 0.0, false)));
}

// With a stop, MinDepthUnder may return the first point below it that it finds (the surface
// under the rectangle's centre first, then the blocks): on random piles with holes, for random
// rectangles, depth ranges and stops, it finds one exactly when the minimum of the per-pixel
// definition lies below the stop, returns a depth some pixel under the rectangle has, and
// otherwise returns that minimum; without a stop, that minimum. The same in every instruction
// set. Both sides of the stop and the early answers are counted.
TEST(MinDepthUnder, PropertyWithAStopAgreesWithThePerPixelMinimum) {
  std::mt19937_64 rng(test::TestSeed(31));
  const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  const int iterations = test::TestIterations(12);
  int below = 0, above = 0, not_the_minimum = 0;
  for (int it = 0; it < iterations; ++it) {
    cv::Mat depth = FlatDepth(kW, kH, 0.75f);
    for (int i = 0; i < 10; ++i) {
      cv::Mat box = FlatDepth(kW, kH, 10.0f);
      test::AddRotatedBoxTop(box, uniform(100, 540), uniform(80, 400), uniform(20, 110),
                             uniform(15, 80), uniform(0, 180),
                             static_cast<float>(uniform(0.52, 0.73)));
      cv::min(depth, box, depth);
    }
    for (int i = 0; i < 3000; ++i) {
      depth.at<float>(static_cast<int>(rng() % kH), static_cast<int>(rng() % kW)) = 0.0f;
    }
    const ObstacleMap map = Map(depth);
    // Every pixel's obstacle depth and lateral point, for the per-pixel definition.
    for (int r = 0; r < 150; ++r) {
      LateralRect rect;
      const double angle = uniform(0.0, M_PI);
      rect.axis = {std::cos(angle), std::sin(angle)};
      rect.center_m = {uniform(-0.2, 0.2), uniform(-0.15, 0.15)};
      rect.half_along_m = uniform(0.002, 0.06);
      rect.half_across_m = uniform(0.002, 0.04);
      const double near = r % 3 == 0 ? uniform(0.5, 0.7) : 0.0;
      const double far = r % 4 == 0 ? uniform(0.6, 0.8) : 10.0;
      const double stop = uniform(0.5, 0.8);
      const cv::Point2d n(-rect.axis.y, rect.axis.x);
      double want = std::numeric_limits<double>::infinity();
      std::set<float> under;  // the depths of the pixels under the rectangle, in range
      for (int v = 0; v < kH; ++v) {
        for (int u = 0; u < kW; ++u) {
          const float d = map.depth_m.at<float>(v, u), l = map.lateral_m.at<float>(v, u);
          if (!(d >= static_cast<float>(std::max(near, map.min_depth_m)) &&
                d <= static_cast<float>(std::min(far, map.max_depth_m)))) {
            continue;
          }
          const double dx = map.xn[u] * l - rect.center_m.x, dy = map.yn[v] * l - rect.center_m.y;
          if (std::abs(dx * rect.axis.x + dy * rect.axis.y) > rect.half_along_m ||
              std::abs(dx * n.x + dy * n.y) > rect.half_across_m) {
            continue;
          }
          under.insert(d);
          want = std::min(want, static_cast<double>(d));
        }
      }
      // In every instruction set the edge blocks' row test is compiled for, the same answers.
      double first_got = 0.0;
      for (const internal::Isa isa :
           {internal::Isa::kBaseline, internal::Isa::kAvx2, internal::Isa::kAvx512}) {
        if (!internal::IsaSupported(isa)) continue;
        internal::IsaOverride().store(static_cast<int>(isa));
        const double got = MinDepthUnder(map, rect, near, far, stop, false);
        const double full = MinDepthUnder(map, rect, near, far, 0.0, false);
        internal::IsaOverride().store(-1);
        SCOPED_TRACE("iteration " + std::to_string(it) + ", rectangle " + std::to_string(r) +
                     ", isa " + std::to_string(static_cast<int>(isa)));
        EXPECT_EQ(full, want);
        EXPECT_EQ(got < stop, want < stop) << "got " << got << ", minimum " << want;
        if (isa == internal::Isa::kBaseline) {
          first_got = got;
          if (want < stop) {
            ++below;
            not_the_minimum += got != want;
          } else {
            ++above;
          }
        }
        EXPECT_EQ(got, first_got);
        if (want < stop) {
          EXPECT_TRUE(under.count(static_cast<float>(got))) << got << " is no pixel's depth";
        } else {
          EXPECT_EQ(got, want);
        }
        if (::testing::Test::HasFailure()) return;
      }
    }
  }
  EXPECT_GT(below, iterations * 20);
  EXPECT_GT(above, iterations * 20);
  EXPECT_GT(not_the_minimum, 0) << "no call stopped early at a point above the minimum";
}

TEST(CheckFootprint, FingersAndPalmSeeTheirOwnObstacles) {
  // A 40 x 40 mm block (top 0.60 m) on a floor at 0.70 m, at the optical axis.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.0, 0.0, 0.04, 0.04, 0.6f);
  const FootprintOptions o;
  const cv::Point2d axis(1.0, 0.0);
  {
    const FootprintCheck c = CheckFootprint(Map(depth), o, {0.0, 0.0}, axis, 0.06, 0.63);
    EXPECT_TRUE(c.Clear());
    EXPECT_NEAR(c.finger_floor_m, 0.7, 1e-6);
    EXPECT_NEAR(c.palm_floor_m, 0.6, 1e-6);
    // Too deep: the tips would be within the clearance of the floor.
    EXPECT_FALSE(CheckFootprint(Map(depth), o, {0.0, 0.0}, axis, 0.06, 0.698).fingers_clear);
    // Too deep for the palm: its underside would be below the block's top.
    EXPECT_FALSE(CheckFootprint(Map(depth), o, {0.0, 0.0}, axis, 0.06, 0.67).palm_clear);
  }
  {
    // A neighbour 10 mm lower under the +x finger (the finger's centre lies at 35 mm).
    cv::Mat d = depth.clone();
    AddMetricBox(d, 0.045, 0.0, 0.02, 0.03, 0.61f);
    const FootprintCheck c = CheckFootprint(Map(d), o, {0.0, 0.0}, axis, 0.06, 0.63);
    EXPECT_FALSE(c.fingers_clear);
    EXPECT_NEAR(c.finger_floor_m, 0.61, 1e-6);
    // Closing along y instead, the fingers miss it (it lies 10-25 mm from the block's centre line
    // along x, and the pads are 22 mm wide about that line: it is under a pad's half of 11 mm
    // only from x = 35 mm on).
    const FootprintCheck turned = CheckFootprint(Map(d), o, {0.0, 0.0}, {0.0, 1.0}, 0.06, 0.63);
    EXPECT_TRUE(turned.fingers_clear);
  }
  {
    // A tall neighbour beside the closing line, under the palm but under no finger.
    cv::Mat d = depth.clone();
    AddMetricBox(d, 0.0, 0.03, 0.02, 0.01, 0.52f);
    const FootprintCheck c = CheckFootprint(Map(d), o, {0.0, 0.0}, axis, 0.06, 0.63);
    EXPECT_TRUE(c.fingers_clear);
    EXPECT_FALSE(c.palm_clear);
    EXPECT_NEAR(c.palm_floor_m, 0.52, 1e-6);
  }
  {
    // Pixels with no reading under a finger: an obstacle at the rim when the hole leaves the
    // workspace (where no reading lies within footprint.hole_reach_px), at the floor when the
    // floor encloses it.
    cv::Mat d = depth.clone();
    // (The obstacle stands where the pixels' rays cross the rim depth.)
    AddMetricBox(d, -0.035, 0.0, 0.004, 0.004, 0.5f, 0.0f);
    FootprintOptions rim = o;
    rim.rim_depth_m = 0.5;
    EXPECT_TRUE(CheckFootprint(Map(d, rim), rim, {0.0, 0.0}, axis, 0.06, 0.63).fingers_clear);
    Workspace ws;  // the hole's last column is the workspace's first
    ws.roi = cv::Rect(static_cast<int>(std::floor(U(-0.035 + 0.002, 0.5))), 0,
                      kW - static_cast<int>(std::floor(U(-0.035 + 0.002, 0.5))), kH);
    // A 4 mm hole (5 x 4 px, every pixel within 2 px of a reading) is a dropout beside the
    // floor's readings with the default reach, an obstacle at the rim without it.
    EXPECT_TRUE(CheckFootprint(Map(d, rim, ws), rim, {0.0, 0.0}, axis, 0.06, 0.63).fingers_clear);
    FootprintOptions no_reach = rim;
    no_reach.hole_reach_px = 0;
    EXPECT_FALSE(
        CheckFootprint(Map(d, no_reach, ws), no_reach, {0.0, 0.0}, axis, 0.06, 0.63).fingers_clear);
    // A 16 mm hole (20 x 20 px) across the workspace's edge: its middle lies farther than 2 px
    // from every reading and stays at the rim.
    cv::Mat wide = depth.clone();
    AddMetricBox(wide, -0.035, 0.0, 0.016, 0.016, 0.5f, 0.0f);
    Workspace wide_ws;
    wide_ws.roi = cv::Rect(static_cast<int>(std::floor(U(-0.035, 0.5))), 0,
                           kW - static_cast<int>(std::floor(U(-0.035, 0.5))), kH);
    EXPECT_FALSE(
        CheckFootprint(Map(wide, rim, wide_ws), rim, {0.0, 0.0}, axis, 0.06, 0.63).fingers_clear);
    EXPECT_TRUE(CheckFootprint(Map(depth, rim), rim, {0.0, 0.0}, axis, 0.06, 0.63).Clear());
  }
}

TEST(CheckFootprint, RefusesBadArguments) {
  const ObstacleMap map = Map(FlatDepth(kW, kH, 0.7f));
  const FootprintOptions o;
  EXPECT_NE(Thrown([&] { CheckFootprint(map, o, {0, 0}, {1, 0}, 0.2, 0.6); }).find("opening_m"),
            std::string::npos);
  EXPECT_NE(Thrown([&] { CheckFootprint(map, o, {0, 0}, {1, 0}, 0.05, std::nan("")); })
                .find("tip_depth_m"),
            std::string::npos);
  EXPECT_NE(Thrown([&] { CheckFootprint(map, o, {0, 0}, {2, 0}, 0.05, 0.6); }).find("axis"),
            std::string::npos);
}

TEST(FindTops, TwoTouchingCylindersGiveTwoTops) {
  // Two 40 mm cylinders lying side by side along u, axes at 0.62 m: one cluster, two ridges.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  const double r = 0.02, axis_m = 0.62;
  const double v1 = kCy - kFx * r / axis_m, v2 = kCy + kFx * r / axis_m;
  AddLyingCylinder(depth, 200, 440, v1, axis_m, r, kFx);
  AddLyingCylinder(depth, 200, 440, v2, axis_m, r, kFx);
  // Every pixel of the two cylinders is one cluster.
  PixelSet pixels;
  pixels.width = kW;
  pixels.height = kH;
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      if (depth.at<float>(v, u) < 0.69f) {
        pixels.pixels.emplace_back(u, v);
        pixels.depth_m.push_back(depth.at<float>(v, u));
      }
    }
  }
  Clusters clusters;
  clusters.labels.assign(pixels.pixels.size(), 0);
  clusters.is_core.assign(pixels.pixels.size(), 1);
  clusters.num_clusters = 1;
  const std::vector<Region> regions = DescribeRegions(pixels, clusters);
  ASSERT_EQ(regions.size(), 1u);
  const std::vector<cv::Point> tops = FindTops(pixels, regions[0], kFx * 0.02 / 0.6, 16);
  bool on_first = false, on_second = false;
  for (const cv::Point& p : tops) {
    on_first = on_first || std::abs(p.y - v1) <= 2.0;
    on_second = on_second || std::abs(p.y - v2) <= 2.0;
    EXPECT_TRUE(std::abs(p.y - v1) <= 2.0 || std::abs(p.y - v2) <= 2.0) << p;
  }
  EXPECT_TRUE(on_first && on_second);
  EXPECT_THROW(FindTops(pixels, regions[0], 0.0, 4), std::invalid_argument);
}

// FindTops against its definition, cell by cell over every other cell: the cells are 4 px
// squares from the region's top-left member, each holding its closest member (the first in the
// members' order among equals); a cell is a top when no other cell's member within the radius is
// closer, or as close and earlier in the members' order. Random regions of noisy, bumpy depths
// with ties (depths rounded to 1 mm), members in raster order.
TEST(FindTops, PropertyEqualsTheCellByCellDefinition) {
  std::mt19937_64 rng(test::TestSeed(37));
  const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  const int iterations = test::TestIterations(60);
  int tops_found = 0, ties = 0;
  for (int it = 0; it < iterations; ++it) {
    PixelSet pixels;
    pixels.width = kW;
    pixels.height = kH;
    const int u_lo = static_cast<int>(rng() % 200), v_lo = static_cast<int>(rng() % 200);
    const int w = 10 + static_cast<int>(rng() % 150), h = 10 + static_cast<int>(rng() % 120);
    for (int v = v_lo; v < v_lo + h; ++v) {
      for (int u = u_lo; u < u_lo + w; ++u) {
        if (test::Uniform01(rng) < 0.3) continue;  // not a member
        const double bump = 0.03 * std::sin(u * 0.13 + it) * std::cos(v * 0.11);
        pixels.pixels.emplace_back(u, v);
        pixels.depth_m.push_back(static_cast<float>(
            std::round((0.65 + bump + uniform(-0.002, 0.002)) * 1000.0) / 1000.0));
      }
    }
    Region region;
    for (int i = 0; i < static_cast<int>(pixels.pixels.size()); ++i) {
      if (rng() % 4 != 0) region.members.push_back(i);
    }
    if (region.members.empty()) continue;
    const double radius_px = uniform(2.0, 40.0);
    const int max_tops = 1 + static_cast<int>(rng() % 20);
    int x0 = kW, y0 = kH;
    for (const int i : region.members) {
      x0 = std::min(x0, pixels.pixels[i].x);
      y0 = std::min(y0, pixels.pixels[i].y);
    }
    std::map<std::pair<int, int>, int> cell;  // (cx, cy) -> its closest member
    for (const int i : region.members) {
      const cv::Point p = pixels.pixels[i];
      const std::pair<int, int> key((p.x - x0) / 4, (p.y - y0) / 4);
      const auto found = cell.find(key);
      if (found == cell.end()) {
        cell[key] = i;
      } else {
        ties += pixels.depth_m[i] == pixels.depth_m[found->second];
        if (pixels.depth_m[i] < pixels.depth_m[found->second]) found->second = i;
      }
    }
    std::vector<int> want;
    for (const auto& [key, i] : cell) {
      bool top = true;
      for (const auto& [other, j] : cell) {
        if (other == key) continue;
        const double du = pixels.pixels[j].x - pixels.pixels[i].x;
        const double dv = pixels.pixels[j].y - pixels.pixels[i].y;
        const bool first = pixels.depth_m[j] < pixels.depth_m[i] ||
                           (pixels.depth_m[j] == pixels.depth_m[i] && j < i);
        if (du * du + dv * dv <= radius_px * radius_px && first) top = false;
      }
      if (top) want.push_back(i);
    }
    std::sort(want.begin(), want.end(), [&](int a, int b) {
      return pixels.depth_m[a] != pixels.depth_m[b] ? pixels.depth_m[a] < pixels.depth_m[b] : a < b;
    });
    if (static_cast<int>(want.size()) > max_tops) want.resize(max_tops);
    std::vector<cv::Point> want_px;
    for (const int i : want) want_px.push_back(pixels.pixels[i]);
    tops_found += !want_px.empty();
    SCOPED_TRACE("iteration " + std::to_string(it));
    EXPECT_EQ(FindTops(pixels, region, radius_px, max_tops), want_px);
  }
  EXPECT_GT(tops_found, iterations / 2);
  EXPECT_GT(ties, iterations) << "the depths tie too rarely to test the order among equals";
}

PlanInput Input(const cv::Mat& depth) {
  PlanInput in;
  in.depth_m = depth;
  in.intrinsics = TestIntrinsics(kW, kH);
  return in;
}

PlannerOptions PlusOptions() {
  PlannerOptions o;
  o.method = Method::kDbpPlus;
  o.filter.keep_fraction = 0.05;
  return o;
}

TEST(DbpPlus, GraspsALoneBlockAcrossItsNarrowSideAtTheRightDepth) {
  // A 30 x 70 mm block, top at 0.60 m, on a floor at 0.70 m, off the optical axis.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.05, -0.03, 0.03, 0.07, 0.6f);
  const PlannerOptions o = PlusOptions();
  const PlanResult r = Plan(Input(depth), o);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const Grasp& g = r.grasps.front();
  // On the block: centred across the closing axis, somewhere along the 70 mm side.
  EXPECT_NEAR(g.p_CG.x(), 0.05, 0.004);
  EXPECT_NEAR(g.p_CG.y(), -0.03, 0.035);
  // Closing across the 30 mm side (along x): 30 mm + 10 mm margin.
  EXPECT_LT(std::min(g.angle_deg, 180.0 - g.angle_deg), 20.0) << g.angle_deg;
  EXPECT_NEAR(g.width_m, 0.04, 0.004);
  // The tips go below the top by at least the minimum grip and stay clear of the floor.
  EXPECT_GE(g.reach_depth_m, 0.6 + o.plus.min_grip_m - 1e-9);
  EXPECT_LE(g.reach_depth_m, 0.7 - o.footprint.finger_clearance_m + 1e-9);
  // p_CG and the pixel centre agree.
  EXPECT_NEAR(BackProject(TestIntrinsics(kW, kH), g.center_px, g.reach_depth_m).x(), g.p_CG.x(), 1e-9);
  const FootprintCheck c =
      CheckFootprint(Map(depth), o.footprint, {g.p_CG.x(), g.p_CG.y()},
                     {g.R_CG(0, 0), g.R_CG(1, 0)}, g.width_m, g.reach_depth_m);
  EXPECT_TRUE(c.Clear());
  EXPECT_EQ(ToString(Method::kDbpPlus), std::string("dbp+"));
  EXPECT_EQ(ParseMethod("dbp+"), Method::kDbpPlus);
}

// The reference of the property test, by brute force over every pixel and written from the
// gripper's description, not from footprint.cpp: the closest surface point (the pixel's reading,
// back-projected with the intrinsics) under each finger's and under the palm's lateral rectangle
// of a grasp. Every pixel of the frames below has a reading and the workspace is the whole image,
// so the surface is exactly what the camera sees.
struct Floors {
  double finger_m = std::numeric_limits<double>::infinity();
  double palm_m = std::numeric_limits<double>::infinity();
};
Floors BruteForceFloors(const cv::Mat& depth, const Intrinsics& k, const FootprintOptions& o,
                        const Grasp& g) {
  const double cx = g.p_CG.x(), cy = g.p_CG.y();
  const double ax = std::cos(g.angle_deg * M_PI / 180.0), ay = std::sin(g.angle_deg * M_PI / 180.0);
  const double finger_at = 0.5 * g.width_m + 0.5 * o.finger_thickness_m;  // centre, along
  Floors f;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double d = depth.at<float>(v, u);
      const double x = (u - k.cx) / k.fx * d - cx, y = (v - k.cy) / k.fy * d - cy;
      const double along = x * ax + y * ay, across = -x * ay + y * ax;
      if (std::abs(across) <= 0.5 * o.finger_width_m &&
          std::abs(std::abs(along) - finger_at) <= 0.5 * o.finger_thickness_m) {
        f.finger_m = std::min(f.finger_m, d);
      }
      if (std::abs(across) <= 0.5 * o.palm_width_m && std::abs(along) <= 0.5 * o.palm_length_m) {
        f.palm_m = std::min(f.palm_m, d);
      }
    }
  }
  return f;
}

// A random pile: 3-12 boxes (rotated, 20-110 x 15-80 mm at 0.6 m) and lying cylinders (radius
// 15-35 mm), tops between 0.52 and 0.73 m, on a floor at 0.75 m; tall neighbours beside low
// objects are common, so descents that hit something are too.
cv::Mat RandomPile(std::mt19937_64& rng) {
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * test::Uniform01(rng); };
  cv::Mat depth = FlatDepth(kW, kH, 0.75f);
  const int objects = 3 + static_cast<int>(rng() % 10);
  for (int i = 0; i < objects; ++i) {
    const double cu = uniform(140, 500), cv_ = uniform(100, 380);
    if (rng() % 3 == 0) {
      const double r = uniform(0.015, 0.035), axis = uniform(0.52, 0.73) + r;
      const int half = static_cast<int>(uniform(25, 90));
      cv::Mat cyl = FlatDepth(kW, kH, 10.0f);
      AddLyingCylinder(cyl, std::max(0, static_cast<int>(cu) - half),
                       std::min(kW, static_cast<int>(cu) + half), cv_, axis, r, kFx);
      cv::min(depth, cyl, depth);
    } else {
      cv::Mat box = FlatDepth(kW, kH, 10.0f);
      test::AddRotatedBoxTop(box, cu, cv_, uniform(20, 110), uniform(15, 80), uniform(0, 180),
                             static_cast<float>(uniform(0.52, 0.73)));
      cv::min(depth, box, depth);
    }
  }
  return depth;
}

// The property of the issue: a grasp whose finger or palm footprint overlaps a surface above its
// finger tips (by the clearances) is never ranked first; here no grasp DBP+ returns does. Each
// is checked against the brute-force reference above. DBP's first grasps on the same scenes are
// checked too, to show that the scenes do hold such collisions (else the property is vacuous).
// DBP_TEST_SEED and DBP_TEST_ITERATIONS change the sweep.
TEST(DbpPlus, PropertyNoGraspOverlapsASurfaceAboveItsTips) {
  const uint64_t seed = test::TestSeed(20240610);
  const int iterations = test::TestIterations(150);
  const Intrinsics k = TestIntrinsics(kW, kH);
  int plus_planned = 0, plus_grasps = 0, dbp_colliding = 0;
  for (int i = 0; i < iterations; ++i) {
    std::mt19937_64 rng(seed + static_cast<uint64_t>(i));
    const cv::Mat depth = RandomPile(rng);
    SCOPED_TRACE("seed " + std::to_string(seed + i));
    for (const Method m : {Method::kDbpPlus, Method::kDbp}) {
      PlannerOptions o = PlusOptions();
      o.method = m;
      o.filter.keep_fraction = i % 2 == 0 ? 0.05 : 0.2;
      const PlanResult r = Plan(Input(depth), o);
      if (r.status != PlanStatus::kOk) continue;
      if (m == Method::kDbp) {
        const Floors f = BruteForceFloors(depth, k, o.footprint, r.grasps.front());
        const double tips = r.grasps.front().reach_depth_m;
        dbp_colliding += f.finger_m < tips + o.footprint.finger_clearance_m ||
                         f.palm_m < tips - o.footprint.finger_length_m + o.footprint.palm_clearance_m;
        continue;
      }
      ++plus_planned;
      for (std::size_t rank = 0; rank < r.grasps.size(); ++rank) {
        const Grasp& g = r.grasps[rank];
        ++plus_grasps;
        const Floors f = BruteForceFloors(depth, k, o.footprint, g);
        // 1 um: the reach is computed from a floor and sits at the limit, up to float rounding.
        constexpr double kTol = 1e-6;
        EXPECT_GE(f.finger_m + kTol, g.reach_depth_m + o.footprint.finger_clearance_m)
            << "rank " << rank << ": a finger meets a surface at " << f.finger_m << " m, tips at "
            << g.reach_depth_m << " m";
        EXPECT_GE(f.palm_m + kTol,
                  g.reach_depth_m - o.footprint.finger_length_m + o.footprint.palm_clearance_m)
            << "rank " << rank << ": the palm meets a surface at " << f.palm_m
            << " m, its underside at " << g.reach_depth_m - o.footprint.finger_length_m << " m";
      }
    }
  }
  EXPECT_GE(plus_planned, iterations * 3 / 4);
  EXPECT_GT(dbp_colliding, iterations / 10)
      << "the scenes hold few collisions for DBP: the property is nearly vacuous";
  RecordProperty("dbp_plus_grasps_checked", plus_grasps);
}

TEST(DbpPlus, FailureMemorySkipsToTheNextGraspAndSaysWhenAllAreAvoided) {
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, -0.08, 0.0, 0.03, 0.06, 0.6f);
  AddMetricBox(depth, 0.08, 0.02, 0.04, 0.05, 0.62f);
  const PlannerOptions o = PlusOptions();
  PlanInput in = Input(depth);
  const PlanResult first = Plan(in, o);
  ASSERT_EQ(first.status, PlanStatus::kOk) << first.message;
  in.avoid.push_back({first.grasps.front().p_CG, 0.02});
  const PlanResult second = Plan(in, o);
  ASSERT_EQ(second.status, PlanStatus::kOk) << second.message;
  for (const Grasp& g : second.grasps) EXPECT_FALSE(InAvoidPlace(in.avoid, g.p_CG));
  EXPECT_GT((second.grasps.front().p_CG - first.grasps.front().p_CG).head<2>().norm(), 0.02);
  in.avoid = {{Eigen::Vector3d(0, 0, 0.6), 1.0}};
  const PlanResult none = Plan(in, o);
  EXPECT_EQ(none.status, PlanStatus::kNoGrasp);
  EXPECT_TRUE(none.grasps.empty());
  EXPECT_NE(none.message.find("places to avoid"), std::string::npos) << none.message;
}

TEST(DbpPlus, NoGraspSaysWhatBlockedTheCandidates) {
  // A 120 mm block, wider than the stroke every way, and a 30 mm block walled in by four tall
  // neighbours that leave no room for a finger: each of them 100 mm long, wider than the stroke,
  // and the two 30 mm wide ones between the others, whose fingers would land on them.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, -0.1, 0.0, 0.12, 0.12, 0.6f);
  const PlanResult wide = Plan(Input(depth), PlusOptions());
  EXPECT_EQ(wide.status, PlanStatus::kNoGrasp);
  EXPECT_NE(wide.message.find("wider than the opening"), std::string::npos) << wide.message;
  cv::Mat walled = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(walled, 0.0, 0.0, 0.03, 0.03, 0.65f);
  AddMetricBox(walled, 0.0, -0.065, 0.23, 0.1, 0.5f);
  AddMetricBox(walled, 0.0, 0.065, 0.23, 0.1, 0.5f);
  AddMetricBox(walled, -0.065, 0.0, 0.1, 0.03, 0.5f);
  AddMetricBox(walled, 0.065, 0.0, 0.1, 0.03, 0.5f);
  PlannerOptions o = PlusOptions();
  o.filter.keep_fraction = 0.5;
  const PlanResult r = Plan(Input(walled), o);
  ASSERT_EQ(r.status, PlanStatus::kNoGrasp) << r.grasps.front().p_CG.transpose();
  EXPECT_NE(r.message.find("under the palm"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("under a finger"), std::string::npos) << r.message;
}

// The counts of a no_grasp message, by the words that follow each number.
int CountBefore(const std::string& message, const std::string& words) {
  const std::size_t at = message.find(words);
  if (at == std::string::npos || at < 2) return -1;
  std::size_t start = at - 1;  // the space before the words
  while (start > 0 && std::isdigit(static_cast<unsigned char>(message[start - 1]))) --start;
  return std::stoi(message.substr(start, at - 1 - start));
}

TEST(DbpPlus, NoGraspCountsEveryCandidateOnceByWhatBlockedIt) {
  // A ring (a 100 mm square frame 20 mm wide, top 0.60 m, floor 0.70 m) and a workspace mask that
  // is the ring itself: the cluster's centroid lies in the ring's middle, outside the workspace;
  // the ring's own candidates are 20 mm wide and the fingers land outside the workspace, which
  // is an obstacle at the rim (0.60 m, the ring's top): nothing clears.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.0, 0.0, 0.1, 0.1, 0.6f);
  AddMetricBox(depth, 0.0, 0.0, 0.06, 0.06, 0.7f);
  PlanInput in = Input(depth);
  in.workspace.mask = cv::Mat(kH, kW, CV_8UC1);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) in.workspace.mask.at<uint8_t>(v, u) = depth.at<float>(v, u) < 0.65f;
  }
  PlannerOptions o = PlusOptions();
  o.filter.keep_fraction = 1.0;
  o.footprint.rim_depth_m = 0.6;
  const PlanResult r = Plan(in, o);
  ASSERT_EQ(r.status, PlanStatus::kNoGrasp) << r.grasps.front().p_CG.transpose();
  EXPECT_TRUE(r.grasps.empty());
  const std::string& m = r.message;
  const int total = CountBefore(m, "candidates, ");
  const int finger = CountBefore(m, "were blocked under a finger");
  const int palm = CountBefore(m, "under the palm");
  const int outside = CountBefore(m, "had their centre outside the workspace");
  const int wide = CountBefore(m, "were wider than the opening");
  const int none = CountBefore(m, "had no object");
  const int avoided = CountBefore(m, "lay in one of the");
  ASSERT_TRUE(total > 0 && finger >= 0 && palm >= 0 && outside >= 0 && wide >= 0 && none >= 0 &&
              avoided >= 0)
      << m;
  EXPECT_EQ(finger + palm + outside + wide + none + avoided, total) << m;
  // The centroid with its n angles and 3 offsets at least.
  EXPECT_GE(outside, o.candidates.num_angles) << m;
  EXPECT_GT(finger, 0) << m;
  EXPECT_EQ(avoided, 0) << m;
}

TEST(DbpPlus, NoGraspCountsACandidateBlockedUnderThePalmAndAFingerAsThePalms) {
  // A 30 mm block in a 40 mm square hole of a plate 200 mm higher that fills the image (no
  // grasp on it fits the stroke): the fingers and the palm of every grasp on the block land on
  // the plate. The message counts such a candidate once, under the palm, whichever footprint is
  // read first.
  cv::Mat depth = FlatDepth(kW, kH, 0.45f);
  AddMetricBox(depth, 0.0, 0.0, 0.04, 0.04, 0.7f);
  AddMetricBox(depth, 0.0, 0.0, 0.03, 0.03, 0.65f);
  PlannerOptions o = PlusOptions();
  o.filter.keep_fraction = 1.0;
  const PlanResult r = Plan(Input(depth), o);
  ASSERT_EQ(r.status, PlanStatus::kNoGrasp) << r.grasps.front().p_CG.transpose();
  const int finger = CountBefore(r.message, "were blocked under a finger");
  const int palm = CountBefore(r.message, "under the palm");
  EXPECT_GT(palm, 0) << r.message;
  EXPECT_EQ(finger, 0) << r.message;
}

TEST(DbpPlus, BadOptionsAreRefusedByName) {
  const PlanInput in = Input(FlatDepth(kW, kH, 0.7f));
  PlannerOptions o = PlusOptions();
  o.footprint.finger_thickness_m = 0.2;
  std::string m = Thrown([&] { Plan(in, o); });
  EXPECT_NE(m.find("footprint.finger_thickness_m"), std::string::npos) << m;
  o = PlusOptions();
  o.footprint.hole_reach_px = 17;
  m = Thrown([&] { Plan(in, o); });
  EXPECT_NE(m.find("footprint.hole_reach_px"), std::string::npos) << m;
  EXPECT_NE(m.find("17"), std::string::npos) << m;
  o = PlusOptions();
  o.plus.top_radius_m = -1.0;
  m = Thrown([&] { Plan(in, o); });
  EXPECT_NE(m.find("dbp_plus.top_radius_m"), std::string::npos) << m;
  EXPECT_NE(m.find("-1"), std::string::npos) << m;
  o = PlusOptions();
  o.plus.max_clusters = 0;
  EXPECT_NE(Thrown([&] { Plan(in, o); }).find("dbp_plus.max_clusters"), std::string::npos);
  o = PlusOptions();
  o.plus.grip_weight = std::nan("");
  EXPECT_NE(Thrown([&] { Plan(in, o); }).find("dbp_plus.grip_weight"), std::string::npos);
  for (const double slant : {-1.0, 91.0, std::nan("")}) {
    o = PlusOptions();
    o.plus.max_edge_slant_deg = slant;
    m = Thrown([&] { Plan(in, o); });
    EXPECT_NE(m.find("dbp_plus.max_edge_slant_deg"), std::string::npos) << m;
  }
  for (const double off : {-0.1, 1.5, std::nan("")}) {
    o = PlusOptions();
    o.plus.max_off_centre = off;
    m = Thrown([&] { Plan(in, o); });
    EXPECT_NE(m.find("dbp_plus.max_off_centre"), std::string::npos) << m;
  }
}

TEST(DbpPlus, AllInvalidAndEmptyFramesGetNoGraspOrAClearError) {
  PlanInput in = Input(FlatDepth(kW, kH, 0.0f));
  const PlanResult r = Plan(in, PlusOptions());
  EXPECT_EQ(r.status, PlanStatus::kNoGrasp);
  EXPECT_FALSE(r.message.empty());
  in.depth_m = cv::Mat();
  EXPECT_THROW(Plan(in, PlusOptions()), std::invalid_argument);
}

// A DBP+ plan's stage times are disjoint intervals inside the plan's: filter, DBSCAN, regions, the
// obstacle map, the DDI and the footprint stage (which holds the tops, walks, checks and cost) sum
// to at most the total. (The DDI's time once included the map's, which this catches.)
TEST(DbpPlus, StageTimesAreDisjointAndWithinTheTotal) {
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, -0.05, 0.0, 0.03, 0.06, 0.6f);
  AddMetricBox(depth, 0.06, 0.03, 0.04, 0.05, 0.6f);
  const PlanResult r = Plan(Input(depth), PlusOptions());
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  double sum = 0.0;
  for (const char* stage : {"filter", "dbscan", "regions", "map", "ddi", "footprint"}) {
    ASSERT_TRUE(r.timing_ms.count(stage)) << stage;
    EXPECT_GE(r.timing_ms.at(stage), 0.0) << stage;
    sum += r.timing_ms.at(stage);
  }
  for (const char* part : {"tops", "walk", "check", "cost"}) {
    ASSERT_TRUE(r.timing_ms.count(part)) << part;
    EXPECT_LE(r.timing_ms.at(part), r.timing_ms.at("footprint")) << part;
  }
  EXPECT_LE(sum, r.timing_ms.at("total"));
}

TEST(DbpPlus, IsDeterministic) {
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, -0.05, 0.0, 0.03, 0.06, 0.6f);
  AddMetricBox(depth, 0.06, 0.03, 0.04, 0.05, 0.6f);
  const PlanResult a = Plan(Input(depth), PlusOptions());
  const PlanResult b = Plan(Input(depth), PlusOptions());
  ASSERT_EQ(a.grasps.size(), b.grasps.size());
  for (std::size_t i = 0; i < a.grasps.size(); ++i) {
    EXPECT_EQ(a.grasps[i].p_CG, b.grasps[i].p_CG);
    EXPECT_EQ(a.grasps[i].angle_deg, b.grasps[i].angle_deg);
    EXPECT_EQ(a.grasps[i].score, b.grasps[i].score);
  }
}

// DBP+'s closing lines are rounded by a kernel compiled for each instruction set (isa.h): the
// plans of random piles (grasps, their scores and every evaluated candidate) are the same in
// every set this CPU runs.
TEST(DbpPlus, PlansAreTheSameInEveryInstructionSet) {
  const uint64_t seed = test::TestSeed(7);
  int compared = 0;
  for (int i = 0; i < test::TestIterations(20); ++i) {
    std::mt19937_64 rng(seed + static_cast<uint64_t>(i));
    const cv::Mat depth = RandomPile(rng);
    PlanResult want;
    for (const internal::Isa isa :
         {internal::Isa::kBaseline, internal::Isa::kAvx2, internal::Isa::kAvx512}) {
      if (!internal::IsaSupported(isa)) continue;
      internal::IsaOverride().store(static_cast<int>(isa));
      const PlanResult got = Plan(Input(depth), PlusOptions());
      internal::IsaOverride().store(-1);
      if (isa == internal::Isa::kBaseline) {
        want = got;
        continue;
      }
      ++compared;
      SCOPED_TRACE("seed " + std::to_string(seed + i) + ", isa " +
                   std::to_string(static_cast<int>(isa)));
      EXPECT_EQ(got.status, want.status);
      EXPECT_EQ(got.message, want.message);
      ASSERT_EQ(got.grasps.size(), want.grasps.size());
      for (std::size_t g = 0; g < got.grasps.size(); ++g) {
        EXPECT_EQ(got.grasps[g].p_CG, want.grasps[g].p_CG);
        EXPECT_EQ(got.grasps[g].angle_deg, want.grasps[g].angle_deg);
        EXPECT_EQ(got.grasps[g].width_m, want.grasps[g].width_m);
        EXPECT_EQ(got.grasps[g].score, want.grasps[g].score);
      }
      ASSERT_EQ(got.diagnostics.candidates.size(), want.diagnostics.candidates.size());
      for (std::size_t c = 0; c < got.diagnostics.candidates.size(); ++c) {
        EXPECT_EQ(got.diagnostics.candidates[c].candidate.center_px,
                  want.diagnostics.candidates[c].candidate.center_px);
        EXPECT_EQ(got.diagnostics.candidates[c].terms.e, want.diagnostics.candidates[c].terms.e);
      }
    }
  }
  if (!internal::IsaSupported(internal::Isa::kAvx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  EXPECT_GT(compared, 0);
}

// A parallelogram top at depth z: `height_px` tall (along v), its top and bottom sides `length_px`
// long along u, its two ends sheared by shear_deg from the vertical.
void AddParallelogram(cv::Mat& depth, double cu, double cv_, double length_px, double height_px,
                      double shear_deg, float z) {
  const double t = std::tan(shear_deg * M_PI / 180.0);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double x = u - cu, y = v - cv_;
      if (std::abs(y) <= height_px / 2 && std::abs(x - y * t) <= length_px / 2) {
        depth.at<float>(v, u) = z;
      }
    }
  }
}

// The slant of an edge is the angle between it and the pad's face, whatever the side: a box's
// side turned by theta from the pads, a parallelogram's sheared end; a disc's outline bends
// symmetrically and fits as 0. The expected angles are the geometry's, not the code's; the
// tolerance is the pixel grid's (an edge read to +-0.5 px over +-9 px of offsets).
TEST(EdgeSlant, IsTheAngleBetweenTheEdgeAndThePadFace) {
  const FootprintOptions fo;
  const double z = 0.6, px_per_m = kFx / z, drop = 0.03, max_px = 200.0;
  for (const double theta : {0.0, 10.0, 20.0, 35.0, 50.0}) {
    cv::Mat depth = FlatDepth(kW, kH, 0.7f);
    // 40 mm across the closing line (along u) once turned, 150 mm along it.
    test::AddRotatedBoxTop(depth, kCx, kCy, 150.0 * px_per_m / 1000.0, 40.0 * px_per_m / 1000.0,
                           90.0 + theta, static_cast<float>(z));
    const double slant = EdgeSlantDeg(Map(depth), {kCx, kCy}, {1.0, 0.0}, z, drop,
                                      fo.finger_width_m, px_per_m, max_px);
    EXPECT_NEAR(slant, theta, 3.5) << "box turned by " << theta;
  }
  for (const double shear : {15.0, 30.0, 45.0}) {
    cv::Mat depth = FlatDepth(kW, kH, 0.7f);
    AddParallelogram(depth, kCx, kCy, 60.0 * px_per_m / 1000.0, 40.0 * px_per_m / 1000.0, shear,
                     static_cast<float>(z));
    const double slant = EdgeSlantDeg(Map(depth), {kCx, kCy}, {1.0, 0.0}, z, drop,
                                      fo.finger_width_m, px_per_m, max_px);
    EXPECT_NEAR(slant, shear, 3.5) << "ends sheared by " << shear;
    // Closing across the parallelogram (along v), the pads face its top and bottom sides.
    EXPECT_LT(EdgeSlantDeg(Map(depth), {kCx, kCy}, {0.0, 1.0}, z, drop, fo.finger_width_m, px_per_m,
                           max_px),
              3.5);
  }
  cv::Mat disc = FlatDepth(kW, kH, 0.7f);
  const double r_px = 0.02 * px_per_m;
  cv::circle(disc, cv::Point(static_cast<int>(kCx), static_cast<int>(kCy)),
             static_cast<int>(std::lround(r_px)), cv::Scalar(z), cv::FILLED);
  for (const double a : {0.0, 30.0, 60.0, 90.0}) {
    const cv::Point2d dir(std::cos(a * M_PI / 180.0), std::sin(a * M_PI / 180.0));
    EXPECT_LT(
        EdgeSlantDeg(Map(disc), {kCx, kCy}, dir, z, drop, fo.finger_width_m, px_per_m, max_px), 3.5)
        << "disc, closing at " << a << " degrees";
  }
  const std::string m = Thrown([&] {
    EdgeSlantDeg(Map(disc), {kCx, kCy}, {1.0, 1.0}, z, drop, fo.finger_width_m, px_per_m, max_px);
  });
  EXPECT_NE(m.find("unit direction"), std::string::npos) << m;
  EXPECT_NE(Thrown([&] {
              EdgeSlantDeg(Map(disc), {kCx, kCy}, {1.0, 0.0}, z, std::nan(""), fo.finger_width_m,
                           px_per_m, max_px);
            }).find("drop nan"),
            std::string::npos);
}

// A frame where no clear candidate's edges face the pads: with best_effort (the default) DBP+
// still grasps, says so and scores the grasp 1 higher; without it the frame gets no_grasp that
// counts the oblique candidates. A box turned by 4 degrees is turned from every one of the 20
// closing directions (9 degrees apart): a limit of 0 rules out every candidate on it (the pixel
// grid blurs a slant by a few degrees, but none reads as exactly 0), the default 30 not the best.
TEST(DbpPlus, OnlyObliqueCandidatesGiveABestEffortGraspOrNoGraspThatSaysSo) {
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  test::AddRotatedBoxTop(depth, kCx, kCy, 0.07 * kFx / 0.6, 0.03 * kFx / 0.6, 4.0, 0.6f);
  PlannerOptions o = PlusOptions();
  const PlanResult normal = Plan(Input(depth), o);
  ASSERT_EQ(normal.status, PlanStatus::kOk) << normal.message;
  EXPECT_LT(normal.grasps.front().score, 1.0);
  EXPECT_EQ(normal.message, "");
  o.plus.max_edge_slant_deg = 0.0;
  const PlanResult effort = Plan(Input(depth), o);
  ASSERT_EQ(effort.status, PlanStatus::kOk) << effort.message;
  EXPECT_NE(effort.message.find("best effort"), std::string::npos) << effort.message;
  EXPECT_NEAR(effort.grasps.front().score, normal.grasps.front().score + 1.0, 1e-9);
  EXPECT_EQ(effort.grasps.front().angle_deg, normal.grasps.front().angle_deg);
  o.plus.best_effort = false;
  const PlanResult none = Plan(Input(depth), o);
  ASSERT_EQ(none.status, PlanStatus::kNoGrasp);
  EXPECT_NE(none.message.find("dbp_plus.max_edge_slant_deg = 0 degrees"), std::string::npos)
      << none.message;
  o.plus.max_edge_slant_deg = 90.0;  // off
  EXPECT_EQ(Plan(Input(depth), o).grasps.front().score, normal.grasps.front().score);
}

TEST(ObjectAcross, ReadsHowFarTheObjectReachesOnEachSideOfTheLine) {
  const double z = 0.6, px_per_m = kFx / z, drop = 0.03, max_px = 0.3 * px_per_m;
  // 40 mm along the closing line (u), 150 mm across it (v), its middle 30 mm below the centre
  // pixel's row: the line lies 30 mm off the middle, 45 mm from one end and 105 from the other.
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.0, 0.03, 0.04, 0.15, static_cast<float>(z));
  const ObstacleMap map = Map(depth);
  const cv::Point2d centre(kCx, kCy);
  const double tolerance = 1.5 / px_per_m;  // a pixel and a half
  AcrossExtent e = ObjectAcross(map, centre, {1.0, 0.0}, z, drop, max_px);
  EXPECT_TRUE(e.on_object);
  EXPECT_FALSE(e.lo_open || e.hi_open);
  // Across (-dir.y, dir.x) = +v: +y.
  EXPECT_NEAR(e.lo_m, -0.045, tolerance);
  EXPECT_NEAR(e.hi_m, 0.105, tolerance);
  // Closing along v, the line runs along the box and the object lies 20 mm on either side.
  e = ObjectAcross(map, centre, {0.0, 1.0}, z, drop, max_px);
  EXPECT_NEAR(e.lo_m, -0.02, tolerance);
  EXPECT_NEAR(e.hi_m, 0.02, tolerance);
  // A walk that runs out of pixels still on the object is open on that side.
  e = ObjectAcross(map, centre, {1.0, 0.0}, z, drop, 0.05 * px_per_m);
  EXPECT_FALSE(e.lo_open);
  EXPECT_TRUE(e.hi_open);
  EXPECT_NEAR(e.hi_m, 0.05, tolerance);
  // Off the object (on the floor, 100 mm below its top): nothing is read.
  e = ObjectAcross(map, {U(0.1, z), kCy}, {1.0, 0.0}, z, drop, max_px);
  EXPECT_FALSE(e.on_object);
  EXPECT_EQ(e.lo_m, 0.0);
  EXPECT_EQ(e.hi_m, 0.0);
  EXPECT_NE(Thrown([&] {
              ObjectAcross(map, centre, {1.0, 1.0}, z, drop, max_px);
            }).find("unit direction"),
            std::string::npos);
  EXPECT_NE(Thrown([&] {
              ObjectAcross(map, centre, {1.0, 0.0}, z, -1.0, max_px);
            }).find("drop -1"),
            std::string::npos);
  EXPECT_NE(Thrown([&] {
              ObjectAcross(map, {std::nan(""), kCy}, {1.0, 0.0}, z, drop, max_px);
            }).find("centre (nan"),
            std::string::npos);
}

// A 30 x 200 mm bar: its flat top's first cell (the top the candidates start from) lies at one
// end, and a grasp there would let the bar turn about the closing line. DBP+ closes across the
// bar near its middle.
TEST(DbpPlus, ClosesALongBarNearItsMiddle) {
  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.02, -0.01, 0.03, 0.2, 0.6f);
  const PlannerOptions o = PlusOptions();
  const PlanResult r = Plan(Input(depth), o);
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const Grasp& g = r.grasps.front();
  EXPECT_EQ(r.message, "");
  EXPECT_LT(g.score, 1.0);  // a firm grasp, not a best-effort one
  EXPECT_NEAR(g.p_CG.x(), 0.02, 0.004);
  // Within max_off_centre (half) of the half length (100 mm) of the middle.
  EXPECT_NEAR(g.p_CG.y(), -0.01, 0.05);
  EXPECT_LT(std::min(g.angle_deg, 180.0 - g.angle_deg), 20.0) << g.angle_deg;
}

// A can of 35 mm radius lying along u, its top at 0.60 m, between two wide blocks 33 mm below its
// top. The run across it with a 30 mm drop ends about 30 mm below the top (its outline): tips that
// reach it need the surface under the fingers deeper than 0.635 m, and the blocks stand at 0.633.
// Tips at 0.628 (the blocks less the clearance) would meet the can above its widest part.
TEST(DbpPlus, TipsReachTheOutlineOfALyingCanOrTheGraspIsABestEffortOne) {
  const double r = 0.035, axis = 0.635, top = axis - r;
  const auto scene = [&](bool blocks) {
    cv::Mat depth = FlatDepth(kW, kH, 0.7f);
    const int u0 = static_cast<int>(U(-0.05, top)), u1 = static_cast<int>(U(0.05, top));
    test::AddLyingCylinder(depth, u0, u1, kCy, axis, r, kFx);
    if (blocks) {
      AddMetricBox(depth, 0.0, -0.1, 0.12, 0.12, 0.633f);
      AddMetricBox(depth, 0.0, 0.1, 0.12, 0.12, 0.633f);
    }
    return Input(depth);
  };
  PlannerOptions o = PlusOptions();
  o.plus.max_clusters = 1;
  // Free around it: the tips go past the outline.
  const PlanResult free = Plan(scene(false), o);
  ASSERT_EQ(free.status, PlanStatus::kOk) << free.message;
  EXPECT_GT(free.grasps.front().reach_depth_m, top + 0.028);
  EXPECT_EQ(free.message, "");
  // Between the blocks no tips reach the outline: a best-effort grasp that says why.
  const PlanResult effort = Plan(scene(true), o);
  ASSERT_EQ(effort.status, PlanStatus::kOk) << effort.message;
  EXPECT_NE(effort.message.find("best effort"), std::string::npos) << effort.message;
  EXPECT_NE(effort.message.find("dbp_plus.grip_to_outline"), std::string::npos) << effort.message;
  EXPECT_GE(effort.grasps.front().score, 1.0);
  EXPECT_LE(effort.grasps.front().reach_depth_m, 0.633 - o.footprint.finger_clearance_m + 1e-6);
  // Without the rule it is an ordinary grasp at the same depth.
  o.plus.grip_to_outline = false;
  const PlanResult plain = Plan(scene(true), o);
  ASSERT_EQ(plain.status, PlanStatus::kOk) << plain.message;
  EXPECT_EQ(plain.message, "");
  EXPECT_LT(plain.grasps.front().score, 1.0);
  EXPECT_LE(plain.grasps.front().reach_depth_m, 0.633 - o.footprint.finger_clearance_m + 1e-6);
  // Without best effort, no_grasp that names the rule.
  o.plus.grip_to_outline = true;
  o.plus.best_effort = false;
  const PlanResult none = Plan(scene(true), o);
  ASSERT_EQ(none.status, PlanStatus::kNoGrasp);
  EXPECT_NE(none.message.find("dbp_plus.grip_to_outline"), std::string::npos) << none.message;
}

// A 40 x 60 mm box top turned 20 degrees to the only closing direction (u): on the closing line
// the run ends at its faces, but beside it, under the pads, the faces reach 3.2 mm farther on each
// side (8.8 mm, the edge check's outer lines, x tan 20 degrees). With widen_to_edges the pads open
// past every box point under the edge check's lines by the margin; without it only past the
// line's own ends, and the box reaches into the margin.
TEST(DbpPlus, PadsOpenPastTheObjectsEdgesOverTheirWidth) {
  const double top = 0.45, turn = 20.0 * M_PI / 180.0, hx = 0.02, hy = 0.03;
  cv::Mat depth = FlatDepth(kW, kH, 0.5f);
  const auto on_box = [&](double x, double y) {
    const double bx = std::cos(turn) * x + std::sin(turn) * y;
    const double by = -std::sin(turn) * x + std::cos(turn) * y;
    return std::abs(bx) <= hx && std::abs(by) <= hy;
  };
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      if (on_box((u - kCx) * top / kFx, (v - kCy) * top / kFx)) depth.at<float>(v, u) = top;
    }
  }
  PlannerOptions o = PlusOptions();
  o.candidates.num_angles = 1;
  o.plus.max_clusters = 1;
  // How far the box reaches along the grasp's closing line, from its centre, within the edge
  // check's outer lines (0.4 pad widths either side of it) [m].
  const auto reach_under_pads = [&](const Grasp& g) {
    const double c = std::cos(g.angle_deg * M_PI / 180.0), s = std::sin(g.angle_deg * M_PI / 180.0);
    double far = 0.0;
    for (double along = -0.06; along <= 0.06; along += 0.0002) {
      for (double lateral = -0.4 * o.footprint.finger_width_m;
           lateral <= 0.4 * o.footprint.finger_width_m + 1e-9; lateral += 0.0005) {
        const double x = g.p_CG.x() + along * c - lateral * s;
        const double y = g.p_CG.y() + along * s + lateral * c;
        if (on_box(x, y)) far = std::max(far, std::abs(along));
      }
    }
    return far;
  };
  const double margin = o.modifier.margin_m, px = top / kFx;
  const PlanResult wide = Plan(Input(depth), o);
  ASSERT_EQ(wide.status, PlanStatus::kOk) << wide.message;
  const Grasp& g = wide.grasps.front();
  EXPECT_EQ(wide.message, "");
  EXPECT_GE(g.width_m / 2.0 - margin / 2.0 + px, reach_under_pads(g)) << g.width_m;
  o.plus.widen_to_edges = false;
  const PlanResult narrow = Plan(Input(depth), o);
  ASSERT_EQ(narrow.status, PlanStatus::kOk) << narrow.message;
  const Grasp& n = narrow.grasps.front();
  EXPECT_LT(n.width_m / 2.0 - margin / 2.0 + px, reach_under_pads(n) - 0.002) << n.width_m;
  EXPECT_GT(g.width_m, n.width_m + 0.004);
}

TEST(DbpPlusConfig, OptionsRoundTripThroughYamlAndJsonNamesTheMethod) {
  PlannerOptions o;
  o.method = Method::kDbpPlus;
  o.footprint.stroke_m = 0.1;
  o.footprint.finger_thickness_m = 0.012;
  o.footprint.palm_length_m = 0.13;
  o.footprint.rim_depth_m = 0.59;
  o.footprint.palm_clearance_m = 0.004;
  o.plus.top_radius_m = 0.025;
  o.plus.max_tops = 7;
  o.plus.max_scene_tops = 9;
  o.plus.offset_m = 0.0;
  o.plus.min_grip_m = 0.02;
  o.plus.min_extent_m = 0.01;
  o.plus.grip_weight = 1.5;
  o.plus.cost_cap = 3.0;
  o.plus.max_edge_slant_deg = 45.0;
  o.plus.max_off_centre = 0.7;
  o.plus.grip_to_outline = false;
  o.plus.widen_to_edges = false;
  o.plus.best_effort = false;
  const PlannerOptions back = ParsePlannerConfig(ToYaml(o), "round-trip");
  EXPECT_EQ(back.method, Method::kDbpPlus);
  EXPECT_EQ(back.footprint.stroke_m, 0.1);
  EXPECT_EQ(back.footprint.finger_thickness_m, 0.012);
  EXPECT_EQ(back.footprint.palm_length_m, 0.13);
  EXPECT_EQ(back.footprint.rim_depth_m, 0.59);
  EXPECT_EQ(back.footprint.palm_clearance_m, 0.004);
  EXPECT_EQ(back.plus.top_radius_m, 0.025);
  EXPECT_EQ(back.plus.max_tops, 7);
  EXPECT_EQ(back.plus.max_scene_tops, 9);
  EXPECT_EQ(back.plus.offset_m, 0.0);
  EXPECT_EQ(back.plus.min_grip_m, 0.02);
  EXPECT_EQ(back.plus.min_extent_m, 0.01);
  EXPECT_EQ(back.plus.grip_weight, 1.5);
  EXPECT_EQ(back.plus.cost_cap, 3.0);
  EXPECT_EQ(back.plus.max_edge_slant_deg, 45.0);
  EXPECT_EQ(back.plus.max_off_centre, 0.7);
  EXPECT_FALSE(back.plus.grip_to_outline);
  EXPECT_FALSE(back.plus.widen_to_edges);
  EXPECT_FALSE(back.plus.best_effort);
  EXPECT_EQ(ParsePlannerConfig("method: dbp+\n", "t").method, Method::kDbpPlus);
  std::string m = Thrown([] { ParsePlannerConfig("footprint: {palm_width_m: abc}\n", "t.yaml"); });
  EXPECT_NE(m.find("footprint.palm_width_m"), std::string::npos) << m;
  m = Thrown([] { ParsePlannerConfig("footprint: {finger_thickness_m: 0.1}\n", "t.yaml"); });
  EXPECT_NE(m.find("footprint.finger_thickness_m"), std::string::npos) << m;
  m = Thrown([] { ParsePlannerConfig("dbp_plus: {max_topz: 3}\n", "t.yaml"); });
  EXPECT_NE(m.find("unknown key"), std::string::npos) << m;

  cv::Mat depth = FlatDepth(kW, kH, 0.7f);
  AddMetricBox(depth, 0.0, 0.0, 0.03, 0.06, 0.6f);
  const PlanResult r = Plan(Input(depth), PlusOptions());
  ASSERT_EQ(r.status, PlanStatus::kOk) << r.message;
  const nlohmann::json j = ToJson(r, Method::kDbpPlus);
  EXPECT_EQ(j["method"], "dbp+");
  const PlanResult read = PlanResultFromJson(j);
  ASSERT_EQ(read.grasps.size(), r.grasps.size());
  EXPECT_NEAR((read.grasps[0].p_CG - r.grasps[0].p_CG).norm(), 0.0, 1e-12);
  EXPECT_EQ(read.grasps[0].width_m, r.grasps[0].width_m);
}

}  // namespace
}  // namespace dbp
