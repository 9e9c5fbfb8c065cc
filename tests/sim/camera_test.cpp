// The depth camera: geometry, ids, workspace mask, the fast path against Bullet's rayTest, and the
// noise models.
#include "dbp/sim/camera.h"

#include <cmath>
#include <cstring>

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <gtest/gtest.h>

#include "dbp/sim/noise.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"
#include "fixture.h"

namespace dbp::sim {
namespace {

#define EXPECT_THROWS_NAMING(stmt, text)                                         \
  do {                                                                           \
    try {                                                                        \
      stmt;                                                                      \
      ADD_FAILURE() << "no exception from " #stmt;                               \
    } catch (const std::invalid_argument& e) {                                   \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what(); \
    }                                                                            \
  } while (0)

// A camera of a quarter of the D435's resolution (same field of view): Bullet's reference path
// costs about 6 us a ray.
CameraSpec SmallCamera(const Eigen::Isometry3d& X_WC) {
  CameraSpec spec;
  spec.intrinsics = test::TestIntrinsics(160, 120);
  spec.intrinsics.fx = spec.intrinsics.fy = 615.0 / 4;
  spec.X_WC = X_WC;
  return spec;
}

Eigen::Isometry3d At(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  return X;
}

// Where pixel (u, v)'s ray meets the plane z = h, as a z-depth: geometry, not the renderer.
double PlaneDepth(const CameraSpec& spec, double u, double v, double h) {
  const Intrinsics& k = spec.intrinsics;
  const Eigen::Vector3d d =
      spec.X_WC.linear() * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
  return (h - spec.X_WC.translation().z()) / d.z();
}

TEST(CameraTest, DefaultsAreAD435LookingDown) {
  const CameraSpec spec;
  EXPECT_NO_THROW(spec.Validate());
  EXPECT_EQ(spec.intrinsics.width, 640);
  EXPECT_EQ(spec.intrinsics.height, 480);
  EXPECT_DOUBLE_EQ(spec.intrinsics.fx, 615.0);
  EXPECT_DOUBLE_EQ(spec.intrinsics.fy, 615.0);
  // z_C = -z_W, x_C = +x_W, y_C = -y_W, 0.85 m above the floor's centre.
  const Eigen::Matrix3d R = spec.X_WC.linear();
  EXPECT_TRUE(R.col(2).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
  EXPECT_TRUE(R.col(0).isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  EXPECT_TRUE(R.col(1).isApprox(-Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE(spec.X_WC.translation().isApprox(Eigen::Vector3d(0, 0, 0.85)));
  const Eigen::Isometry3d yawed = LookDown(1.0, 0.1, 0.2, M_PI / 2);
  EXPECT_TRUE(yawed.linear().col(0).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(CameraTest, BadSpecsNameTheField) {
  CameraSpec spec;
  spec.intrinsics.fx = 0;
  EXPECT_THROWS_NAMING(spec.Validate(), "camera.intrinsics");
  EXPECT_THROWS_NAMING(spec.Validate(), "fx");
  spec = CameraSpec();
  spec.intrinsics.width = 0;
  EXPECT_THROWS_NAMING(spec.Validate(), "camera.intrinsics");
  EXPECT_THROWS_NAMING(spec.Validate(), "width 0");
  spec = CameraSpec();
  spec.max_range_m = -1;
  EXPECT_THROWS_NAMING(spec.Validate(), "camera.max_range_m = -1");
  spec = CameraSpec();
  spec.X_WC.linear() *= 2.0;
  EXPECT_THROWS_NAMING(spec.Validate(), "camera.X_WC");
  EXPECT_THROWS_NAMING(LookAt(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()), "coincide");
  EXPECT_THROWS_NAMING(LookAt(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()), "parallel");
}

TEST(CameraTest, EmptyBinFloorReadsTheCameraHeight) {
  Scene scene;
  World world(scene);
  const Frame f = world.Render();
  ASSERT_EQ(f.depth_m.type(), CV_32FC1);
  ASSERT_EQ(f.ids.type(), CV_16UC1);
  ASSERT_EQ(f.mask.type(), CV_8UC1);
  // Every pixel inside the workspace sees the floor, 0.85 m away along z_C.
  int inside = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      if (!f.mask.at<uint8_t>(v, u)) continue;
      ++inside;
      ASSERT_NEAR(f.depth_m.at<float>(v, u), 0.85, 2e-6) << u << "," << v;
      ASSERT_EQ(f.ids.at<uint16_t>(v, u), 0);
    }
  }
  EXPECT_GT(inside, 80000);
  // The rim (z = 0.25) is seen at 0.6 m, the ground outside the box at 0.86 m.
  double lo = 0, hi = 0;
  cv::minMaxLoc(f.depth_m, &lo, &hi);
  EXPECT_NEAR(lo, 0.60, 1e-5);
  EXPECT_NEAR(hi, 0.86, 1e-5);
}

TEST(CameraTest, TiltedCameraSeesTheFloorPlaneAtItsGeometricDepth) {
  Scene scene;
  scene.camera.X_WC = LookAt({0.05, -0.1, 1.2}, {0.0, 0.02, 0.0});
  World world(scene);
  const Frame f = world.Render();
  int checked = 0;
  for (int v = 0; v < 480; v += 7) {
    for (int u = 0; u < 640; u += 7) {
      if (!f.mask.at<uint8_t>(v, u)) continue;
      EXPECT_NEAR(f.depth_m.at<float>(v, u), PlaneDepth(scene.camera, u, v, 0.0), 1e-5);
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
}

TEST(CameraTest, MaskIsTheInteriorSeenPastTheWalls) {
  // Off centre and low: near walls hide part of the floor, far walls' inner faces are visible.
  Scene scene;
  scene.camera.X_WC = LookAt({0.12, 0.08, 0.6}, {0.0, 0.0, 0.0});
  scene.camera.mask_shrink_m = 0.0;
  World world(scene);
  const Frame f = world.Render();
  int inside = 0, wall = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const double z = f.depth_m.at<float>(v, u);
      if (z <= 0) continue;
      const Eigen::Vector3d p = PixelToWorld(scene.camera, u, v, z);
      if (f.mask.at<uint8_t>(v, u)) {
        ++inside;
        // Inside the mask only the floor is seen.
        ASSERT_NEAR(p.z(), 0.0, 1e-4) << u << "," << v;
        ASSERT_LE(std::abs(p.x()), 0.24 + 1e-5) << u << "," << v;
        ASSERT_LE(std::abs(p.y()), 0.195 + 1e-5) << u << "," << v;
      } else if (std::abs(p.x()) < 0.24 && std::abs(p.y()) < 0.195 && p.z() > 0.01) {
        ++wall;  // an inner wall face seen from above: outside the mask
      }
    }
  }
  EXPECT_GT(inside, 50000);
  EXPECT_GT(wall, 1000);
  // A shrink makes the mask strictly smaller.
  CameraSpec shrunk = scene.camera;
  shrunk.mask_shrink_m = 0.02;
  EXPECT_LT(cv::countNonZero(WorkspaceMask(shrunk, scene.container)), inside);
}

TEST(CameraTest, ObjectsCarryTheirIdsAndTopDepth) {
  Scene scene;
  scene.objects = {FindCatalogueType("cracker_box"), FindCatalogueType("tomato_soup_can")};
  World world(scene);
  world.PlaceObject(1, At(-0.1, 0.0, 0.105));  // standing: top at 0.21 m
  world.PlaceObject(2, At(0.12, 0.05, 0.0505));  // standing: top at 0.101 m
  const Frame f = world.Render();
  const Intrinsics& k = f.intrinsics;
  // Pixels over the two tops.
  const int u1 = static_cast<int>(std::lround(k.cx + k.fx * -0.1 / 0.64));
  const int v1 = static_cast<int>(std::lround(k.cy));
  EXPECT_EQ(f.ids.at<uint16_t>(v1, u1), 1);
  EXPECT_NEAR(f.depth_m.at<float>(v1, u1), 0.85 - 0.21, 1e-4);
  const int u2 = static_cast<int>(std::lround(k.cx + k.fx * 0.12 / 0.749));
  const int v2 = static_cast<int>(std::lround(k.cy - k.fy * 0.05 / 0.749));
  EXPECT_EQ(f.ids.at<uint16_t>(v2, u2), 2);
  EXPECT_NEAR(f.depth_m.at<float>(v2, u2), 0.85 - 0.101, 3e-4);  // a 0.25 mm tessellation
  // The box's top is 60 x 158 mm: about 58 x 152 px at 0.64 m (its +x side is seen too).
  auto top_px = [](const Frame& frame) {
    const cv::Mat top = (frame.ids == 1) & (cv::abs(frame.depth_m - 0.64f) < 1e-3f);
    return cv::countNonZero(top);
  };
  const int box_px = top_px(f);
  EXPECT_NEAR(box_px, 0.060 * 0.158 * (615 / 0.64) * (615 / 0.64), 400);

  // Moved objects follow; removed ones vanish.
  world.PlaceObject(1, At(0.1, -0.1, 0.105));
  world.RemoveObject(2);
  const Frame g = world.Render();
  EXPECT_EQ(g.ids.at<uint16_t>(v1, u1), 0);
  EXPECT_EQ(cv::countNonZero(g.ids == 2), 0);
  EXPECT_NEAR(top_px(g), box_px, 400);
}

TEST(CameraTest, RenderIntoReusesTheFrameBuffers) {
  Scene scene;
  World world(scene);
  Camera camera(scene.camera);
  Frame f;
  camera.RenderInto(world, &f);
  const void* depth = f.depth_m.data;
  const void* ids = f.ids.data;
  camera.RenderInto(world, &f);
  EXPECT_EQ(f.depth_m.data, depth);
  EXPECT_EQ(f.ids.data, ids);
  EXPECT_THROWS_NAMING(camera.RenderInto(world, nullptr), "frame is null");
}

struct AgreementCase {
  const char* name;
  Eigen::Isometry3d X_WC;
};
void PrintTo(const AgreementCase& c, std::ostream* os) { *os << c.name; }

// A render traces again only where something changed: what it returns must be, to the bit, what
// a camera without a last frame traces, after every kind of change.
bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

void ExpectAsTracedAfresh(const World& world, Camera& camera, const char* after) {
  const Frame kept = camera.Render(world);
  Camera fresh(camera.spec());
  const Frame full = fresh.Render(world);
  EXPECT_EQ(fresh.last_render().traced_tiles, fresh.last_render().tiles) << after;
  EXPECT_TRUE(SameBytes(kept.depth_m, full.depth_m)) << "depth differs after " << after;
  EXPECT_TRUE(SameBytes(kept.ids, full.ids)) << "ids differ after " << after;
  EXPECT_TRUE(SameBytes(kept.mask, full.mask)) << "mask differs after " << after;
}

class CameraIncrementalTest : public ::testing::TestWithParam<AgreementCase> {};

TEST_P(CameraIncrementalTest, EveryRenderIsTheFullTraceToTheBit) {
  Scene scene = BuildScene(LoadScenario("bin-45"), 1);
  if (std::string(GetParam().name) != "Scenario") scene.camera.X_WC = GetParam().X_WC;
  World world(scene);
  world.Populate(1);
  Camera camera(scene.camera);
  const int tiles = camera.Render(world).depth_m.total() / 16;
  EXPECT_EQ(camera.last_render().traced_tiles, tiles);  // no last frame: everything

  ExpectAsTracedAfresh(world, camera, "nothing changed");
  EXPECT_EQ(camera.last_render().traced_tiles, 0);

  world.RemoveObject(7);
  ExpectAsTracedAfresh(world, camera, "a removal");
  EXPECT_GT(camera.last_render().traced_tiles, 0);
  EXPECT_LT(camera.last_render().traced_tiles, tiles / 4);

  // An object moved by the smallest step a float transform shows, one turned, one dropped in
  // from above the others, one put back.
  Eigen::Isometry3d X = world.ObjectPose(3);
  X.translation().x() = std::nextafter(static_cast<float>(X.translation().x()), 1.0f);
  world.PlaceObject(3, X);
  ExpectAsTracedAfresh(world, camera, "a move of one float step");
  X = world.ObjectPose(12);
  X.linear() = X.linear() * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  world.PlaceObject(12, X);
  ExpectAsTracedAfresh(world, camera, "a turn");
  world.PlaceObject(20, At(0.02, -0.03, 0.3));
  ExpectAsTracedAfresh(world, camera, "a move over the pile");
  world.PlaceObject(7, world.ObjectPose(7));
  ExpectAsTracedAfresh(world, camera, "an object put back");

  // Physics: the pile resettles around the moved objects.
  world.Step(120);
  ExpectAsTracedAfresh(world, camera, "120 steps");
  // Another world (a new Embree scene) and back.
  World other(scene);
  other.Populate(2);
  ExpectAsTracedAfresh(other, camera, "another world");
  world.Restore(world.Snapshot());
  ExpectAsTracedAfresh(world, camera, "a restore");

  camera.Invalidate();
  ExpectAsTracedAfresh(world, camera, "Invalidate");
}

INSTANTIATE_TEST_SUITE_P(
    Views, CameraIncrementalTest,
    ::testing::Values(AgreementCase{"Scenario", Eigen::Isometry3d::Identity()},
                      AgreementCase{"Slanted", LookAt({0.35, -0.3, 0.45}, {0.0, 0.0, 0.05})}),
    [](const ::testing::TestParamInfo<AgreementCase>& info) { return info.param.name; });

// The fast path against Bullet's own rayTest on a settled pile of every part kind.
class CameraAgreementTest : public ::testing::TestWithParam<AgreementCase> {};

TEST_P(CameraAgreementTest, FastPathAgreesWithBulletRayTest) {
  Scene scene;
  scene.container.inner_size_m = {0.30, 0.24, 0.15};
  for (const char* t : {"cracker_box", "tomato_soup_can", "apple", "banana", "lemon", "pear",
                        "mustard_bottle", "flat_screwdriver", "gelatin_box", "tuna_fish_can",
                        "golf_ball", "sponge"}) {
    scene.objects.push_back(FindCatalogueType(t));
  }
  scene.camera = SmallCamera(GetParam().X_WC);
  World world(scene);
  world.Populate(2);
  const Frame fast = world.Render();
  const Frame ref = RenderWithBullet(world, scene.camera);

  const int w = fast.depth_m.cols, h = fast.depth_m.rows;
  // A pixel is on a silhouette if a neighbour of it in the reference has another id or a depth
  // step over 3 mm.
  auto silhouette = [&](int u, int v) {
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= w || vv >= h) continue;
        if (ref.ids.at<uint16_t>(vv, uu) != ref.ids.at<uint16_t>(v, u) ||
            std::abs(ref.depth_m.at<float>(vv, uu) - ref.depth_m.at<float>(v, u)) > 0.003f) {
          return true;
        }
      }
    }
    return false;
  };
  int close = 0, object_px = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float a = fast.depth_m.at<float>(v, u), b = ref.depth_m.at<float>(v, u);
      if ((a > 0) == (b > 0) && std::abs(a - b) <= 1e-3f) ++close;
      const uint16_t ia = fast.ids.at<uint16_t>(v, u), ib = ref.ids.at<uint16_t>(v, u);
      if (ib > 0) ++object_px;
      if (ia != ib) {
        EXPECT_TRUE(silhouette(u, v)) << "ids " << ia << " vs " << ib << " at " << u << "," << v;
      }
    }
  }
  EXPECT_GE(close, 0.99 * w * h);
  EXPECT_GT(object_px, 0.05 * w * h);  // the objects are in view
  EXPECT_TRUE(cv::countNonZero(fast.mask != ref.mask) == 0);
}

INSTANTIATE_TEST_SUITE_P(
    Views, CameraAgreementTest,
    ::testing::Values(AgreementCase{"LookingDown", LookDown(0.6)},
                      AgreementCase{"Slanted", LookAt({0.25, -0.2, 0.55}, {0.0, 0.0, 0.0})}),
    [](const ::testing::TestParamInfo<AgreementCase>& info) { return info.param.name; });

TEST(CameraTest, ReferencePathIgnoresTheGripper) {
  Scene scene;
  scene.camera = SmallCamera(LookDown(0.85));
  World world(scene);
  // A plate with a gripper user index right under the camera.
  btBoxShape plate(btVector3(0.1, 0.1, 0.005));
  btCollisionObject gripper;
  gripper.setCollisionShape(&plate);
  btTransform pose;
  pose.setIdentity();
  pose.setOrigin(btVector3(0, 0, 0.5));
  gripper.setWorldTransform(pose);
  gripper.setUserIndex(-1);
  world.dynamics_world().addCollisionObject(&gripper);
  const Frame ref = RenderWithBullet(world, scene.camera);
  world.dynamics_world().removeCollisionObject(&gripper);
  EXPECT_NEAR(ref.depth_m.at<float>(60, 80), 0.85, 1e-5);
}

// ---- Noise models.

cv::Mat StepDepth() {
  cv::Mat d = test::FlatDepth(64, 48, 0.85f);
  test::AddBoxTop(d, 20, 10, 40, 30, 0.70f);
  d.at<float>(0, 0) = 0.0f;  // no reading
  return d;
}

TEST(NoiseTest, ParsesModelLists) {
  EXPECT_TRUE(ParseNoiseModels("none").empty());
  EXPECT_EQ(ParseNoiseModels("gamma+dropout+quantise"),
            (std::vector<NoiseModel>{NoiseModel::kGamma, NoiseModel::kEdgeDropout,
                                     NoiseModel::kQuantise}));
  EXPECT_EQ(ParseNoiseModels("gaussian+quantize"),
            (std::vector<NoiseModel>{NoiseModel::kGaussian, NoiseModel::kQuantise}));
  EXPECT_THROWS_NAMING(ParseNoiseModels("gamma+speckle", "--noise"), "--noise");
  EXPECT_THROWS_NAMING(ParseNoiseModels("gamma+speckle"), "'speckle'");
  EXPECT_THROWS_NAMING(ParseNoiseModels(""), "noise is empty");
  NoiseOptions o;
  EXPECT_NO_THROW(o.Validate());
  o.gamma_shape = 0.5;
  EXPECT_THROWS_NAMING(o.Validate(), "noise.gamma_shape = 0.5");
}

TEST(NoiseTest, NoneIsTheIdentityAndMissingReadingsStayMissing) {
  const cv::Mat d = StepDepth();
  NoiseOptions o;
  EXPECT_EQ(cv::countNonZero(ApplyNoise(d, o, 1) != d), 0);
  o.models = {NoiseModel::kGaussian, NoiseModel::kGamma, NoiseModel::kEdgeDropout,
              NoiseModel::kQuantise};
  const cv::Mat n = ApplyNoise(d, o, 1);
  EXPECT_EQ(n.at<float>(0, 0), 0.0f);
  double lo = 0;
  cv::minMaxLoc(n, &lo);
  EXPECT_GE(lo, 0.0);
  EXPECT_THROWS_NAMING(ApplyNoise(cv::Mat(), o, 1), "depth");
}

TEST(NoiseTest, GaussianSigmaIsProportionalToDepth) {
  NoiseOptions o;
  o.models = {NoiseModel::kGaussian};
  o.relative_sigma = 0.01;
  const cv::Mat flat = test::FlatDepth(200, 200, 0.5f);
  const cv::Mat n = ApplyNoise(flat, o, 3);
  cv::Scalar mean, sd;
  cv::meanStdDev(n, mean, sd);
  EXPECT_NEAR(mean[0], 0.5, 5e-4);
  EXPECT_NEAR(sd[0], 0.005, 2.5e-4);  // 0.01 x 0.5 m, 40000 samples
  const cv::Mat far = ApplyNoise(test::FlatDepth(200, 200, 1.0f), o, 3);
  cv::meanStdDev(far, mean, sd);
  EXPECT_NEAR(sd[0], 0.010, 5e-4);
}

TEST(NoiseTest, GammaScalesTheFrameAndAddsASmoothField) {
  NoiseOptions o;
  o.models = {NoiseModel::kGamma};
  o.field_sigma_m = 0.0;
  // Without the field, the frame is scaled by one Gamma(k, 1/k) factor: ratios are constant.
  const cv::Mat d = StepDepth();
  const cv::Mat n = ApplyNoise(d, o, 5);
  const double gain = n.at<float>(5, 5) / d.at<float>(5, 5);
  EXPECT_NEAR(n.at<float>(20, 30) / d.at<float>(20, 30), gain, 1e-6);
  // Over many seeds the factor has mean 1 and sd 1/sqrt(k).
  double sum = 0, sum2 = 0;
  const int seeds = 400;
  for (int s = 0; s < seeds; ++s) {
    const double g = ApplyNoise(d, o, 1000 + s).at<float>(5, 5) / 0.85;
    sum += g;
    sum2 += g * g;
  }
  const double mean = sum / seeds, sd = std::sqrt(sum2 / seeds - mean * mean);
  EXPECT_NEAR(mean, 1.0, 0.005);
  EXPECT_NEAR(sd, 1.0 / std::sqrt(1000.0), 0.006);
  // The field alone: neighbouring pixels move together (it is drawn 4x coarser).
  o.gamma_shape = 1e9;
  o.field_sigma_m = 0.005;
  const cv::Mat f = ApplyNoise(test::FlatDepth(128, 128, 0.8f), o, 9) - 0.8f;
  double corr = 0, var = 0;
  for (int v = 0; v < 128; ++v) {
    for (int u = 0; u + 1 < 128; ++u) {
      corr += f.at<float>(v, u) * f.at<float>(v, u + 1);
      var += f.at<float>(v, u) * f.at<float>(v, u);
    }
  }
  EXPECT_GT(corr / var, 0.8);
  cv::Scalar m, s;
  cv::meanStdDev(f, m, s);
  EXPECT_GT(s[0], 0.002);
  EXPECT_LT(s[0], 0.008);
}

TEST(NoiseTest, DropoutHitsOnlyPixelsNearDepthSteps) {
  NoiseOptions o;
  o.models = {NoiseModel::kEdgeDropout};
  o.edge_dropout_probability = 1.0;
  o.edge_width_px = 1;
  const cv::Mat d = StepDepth();
  const cv::Mat n = ApplyNoise(d, o, 2);
  for (int v = 0; v < d.rows; ++v) {
    for (int u = 0; u < d.cols; ++u) {
      if (d.at<float>(v, u) == 0) continue;
      // The box top spans [20, 40) x [10, 30): the steps lie between columns 19|20 and 39|40
      // (rows 10-29) and rows 9|10 and 29|30 (columns 20-39). Both sides of each, grown by 1 px:
      auto in = [u, v](int u0, int u1, int v0, int v1) {
        return u >= u0 && u <= u1 && v >= v0 && v <= v1;
      };
      const bool near = in(18, 21, 9, 30) || in(38, 41, 9, 30) || in(19, 40, 8, 11) ||
                        in(19, 40, 28, 31);
      EXPECT_EQ(n.at<float>(v, u) == 0.0f, near) << u << "," << v;
    }
  }
  o.edge_dropout_probability = 0.5;
  const int dropped = cv::countNonZero(ApplyNoise(d, o, 2) == 0) - 1;
  const int band = cv::countNonZero(n == 0) - 1;
  EXPECT_GT(dropped, band / 4);
  EXPECT_LT(dropped, 3 * band / 4);
}

TEST(NoiseTest, QuantiseRoundsToTheMillimetre) {
  NoiseOptions o;
  o.models = {NoiseModel::kQuantise};
  cv::Mat d(1, 3, CV_32FC1);
  d.at<float>(0, 0) = 0.8504f;
  d.at<float>(0, 1) = 0.8506f;
  d.at<float>(0, 2) = 0.0f;
  const cv::Mat n = ApplyNoise(d, o, 0);
  EXPECT_NEAR(n.at<float>(0, 0), 0.850, 1e-6);
  EXPECT_NEAR(n.at<float>(0, 1), 0.851, 1e-6);
  EXPECT_EQ(n.at<float>(0, 2), 0.0f);
}

TEST(NoiseTest, SameSeedSameBytesOtherSeedOtherBytes) {
  NoiseOptions o;
  o.models = {NoiseModel::kGaussian, NoiseModel::kGamma, NoiseModel::kEdgeDropout};
  const cv::Mat d = StepDepth();
  const cv::Mat a = ApplyNoise(d, o, 42), b = ApplyNoise(d, o, 42), c = ApplyNoise(d, o, 43);
  EXPECT_EQ(std::memcmp(a.data, b.data, a.total() * a.elemSize()), 0);
  EXPECT_NE(std::memcmp(a.data, c.data, a.total() * a.elemSize()), 0);
}

}  // namespace
}  // namespace dbp::sim
