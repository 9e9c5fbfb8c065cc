// Tests of stage 5, the grasp pose evaluator (lib/src/evaluate.cpp): the width index, profile
// sampling geometry, the cost of synthetic profiles, whole-scene evaluation and the ranking rule.
#include "dbp/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "dbp/ddi.h"
#include "fixture.h"

namespace dbp {
namespace {

using test::Uniform01;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <typename Fn>
void ExpectInvalid(Fn fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no exception thrown";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    for (const std::string& part : parts) {
      EXPECT_NE(what.find(part), std::string::npos)
          << "message \"" << what << "\" lacks \"" << part << "\"";
    }
  }
}

EvaluatorOptions Options(GmmMode mode) {
  EvaluatorOptions options;
  options.gmm_mode = mode;
  return options;
}

// n samples at t = k - (n - 1) / 2, DDI 0 except `spikes` (sample index, value [m]).
Profile MakeProfile(int n, const std::vector<std::pair<int, double>>& spikes) {
  Profile p;
  for (int k = 0; k < n; ++k) {
    p.t_px.push_back(k - (n - 1) / 2.0);
    p.ddi_m.push_back(0.0);
  }
  for (const auto& [k, value] : spikes) p.ddi_m[k] = value;
  return p;
}

Profile Mirror(const Profile& p) {
  Profile m;
  for (size_t i = p.t_px.size(); i-- > 0;) {
    m.t_px.push_back(-p.t_px[i]);
    m.ddi_m.push_back(p.ddi_m[i]);
  }
  return m;
}

// A profile like those read off real DDIs: sensor noise of up to 2 mm on part of the line and a
// few edges (1-3 samples wide, 5-80 mm high) at random places.
Profile RandomProfile(std::mt19937_64& rng) {
  const int n = 60 + static_cast<int>(Uniform01(rng) * 100);
  Profile p = MakeProfile(n, {});
  const double noisy = Uniform01(rng);
  for (double& d : p.ddi_m) {
    if (Uniform01(rng) < noisy) d = Uniform01(rng) * 0.002;
  }
  const int edges = static_cast<int>(Uniform01(rng) * 5);
  for (int e = 0; e < edges; ++e) {
    const int at = static_cast<int>(Uniform01(rng) * n);
    const int width = 1 + static_cast<int>(Uniform01(rng) * 3);
    const double height = 0.005 + Uniform01(rng) * 0.075;
    for (int k = at; k < std::min(n, at + width); ++k) p.ddi_m[k] = height;
  }
  return p;
}

class EvaluatorModeTest : public ::testing::TestWithParam<GmmMode> {};

std::string ModeName(const ::testing::TestParamInfo<GmmMode>& info) { return ToString(info.param); }

// ---------------------------------------------------------------------------------------------
// Options

TEST(EvaluatorOptionsTest, DefaultsAreValidAndFollowThePaper) {
  const EvaluatorOptions options;
  EXPECT_NO_THROW(options.Validate());
  EXPECT_EQ(options.c_px, 80.0);
  EXPECT_EQ(options.max_opening_m, 0.085);
  EXPECT_EQ(options.gmm_mode, GmmMode::kPoints2d);
}

TEST(EvaluatorOptionsTest, RejectsBadFieldsByName) {
  for (double bad : {0.0, -0.01, 1.5, kNaN, kInf}) {
    EvaluatorOptions o;
    o.max_opening_m = bad;
    ExpectInvalid([&] { o.Validate(); }, {"evaluator.max_opening_m"});
  }
  for (double bad : {0.0, -80.0, 2e5, kNaN, kInf}) {
    EvaluatorOptions o;
    o.c_px = bad;
    ExpectInvalid([&] { o.Validate(); }, {"evaluator.c_px"});
  }
  {
    EvaluatorOptions o;
    o.c_px = -80.0;
    ExpectInvalid([&] { o.Validate(); }, {"evaluator.c_px", "-80"});
  }
  for (double bad : {-0.1, 1.5, kNaN, kInf}) {
    EvaluatorOptions o;
    o.c_fraction = bad;
    ExpectInvalid([&] { o.Validate(); }, {"evaluator.c_fraction"});
  }
  for (double bad : {0.0, -1.0, 10.5, kNaN}) {
    EvaluatorOptions o;
    o.sample_step_px = bad;
    ExpectInvalid([&] { o.Validate(); }, {"evaluator.sample_step_px"});
  }
  EvaluatorOptions mode;
  mode.gmm_mode = static_cast<GmmMode>(7);
  ExpectInvalid([&] { mode.Validate(); }, {"evaluator.gmm_mode", "7"});
  EvaluatorOptions gmm;
  gmm.gmm.max_iterations = 0;
  ExpectInvalid([&] { gmm.Validate(); }, {"evaluator.gmm.max_iterations", "0"});
  ExpectInvalid([&] { EvaluateProfile(MakeProfile(10, {}), 100, gmm); },
                {"evaluator.gmm.max_iterations"});
}

TEST(EvaluatorOptionsTest, GmmModeNamesRoundTrip) {
  for (GmmMode mode : {GmmMode::kPoints2d, GmmMode::kWeighted1d}) {
    EXPECT_EQ(ParseGmmMode(ToString(mode)), mode);
  }
  EXPECT_STREQ(ToString(GmmMode::kPoints2d), "points2d");
  EXPECT_STREQ(ToString(GmmMode::kWeighted1d), "weighted1d");
  ExpectInvalid([] { ParseGmmMode("points"); }, {"evaluator.gmm_mode", "points"});
  ExpectInvalid([] { ParseGmmMode("", "cfg.mode"); }, {"cfg.mode"});
}

// ---------------------------------------------------------------------------------------------
// Width index (eq. 4)

TEST(WidthIndexTest, KnownValues) {
  EXPECT_NEAR(WidthIndex(40, 80, 141), 1.0 + std::log(2.0), 1e-15);
  EXPECT_NEAR(WidthIndex(20, 80, 141), 1.0 + std::log(4.0), 1e-15);
  EXPECT_NEAR(WidthIndex(160, 80, 200), 3.0, 1e-15);
  EXPECT_NEAR(WidthIndex(120, 80, 141), std::pow(2.0, 1.5) - 1.0, 1e-15);
  EXPECT_EQ(WidthIndex(80, 80, 141), 1.0);
  EXPECT_NEAR(WidthIndex(141, 80, 141), std::pow(2.0, 141.0 / 80.0) - 1.0, 1e-15);  // x_l included
}

TEST(WidthIndexTest, ContinuousAndMinimalAtC) {
  for (double c : {10.0, 80.0, 333.0}) {
    SCOPED_TRACE(c);
    const double x_l = 4 * c;
    for (double eps : {1e-2, 1e-5, 1e-8}) {
      const double below = WidthIndex(c - eps, c, x_l), above = WidthIndex(c + eps, c, x_l);
      EXPECT_GT(below, 1.0);
      EXPECT_GT(above, 1.0);
      // Slopes at c: -1/c on the left, 2 ln2 / c on the right.
      EXPECT_NEAR(below, 1.0 + eps / c, 10 * (eps / c) * (eps / c) + 1e-15);
      EXPECT_NEAR(above, 1.0 + 2 * std::log(2.0) * eps / c, 10 * (eps / c) * (eps / c) + 1e-15);
    }
    // Decreasing up to c, increasing after, and 1 only at c.
    double previous = kInf;
    for (double x = c / 50; x < c; x += c / 50) {
      const double w = WidthIndex(x, c, x_l);
      EXPECT_LT(w, previous) << x;
      EXPECT_GT(w, 1.0) << x;
      previous = w;
    }
    previous = 1.0;
    for (double x = c + c / 50; x <= x_l; x += c / 50) {
      const double w = WidthIndex(x, c, x_l);
      EXPECT_GT(w, previous) << x;
      previous = w;
    }
  }
}

TEST(WidthIndexTest, InfiniteOutsideTheOpening) {
  for (double x_d : {0.0, -0.0, -1.0, -1e300, 141.000001, 1e9, kInf, -kInf, kNaN}) {
    EXPECT_EQ(WidthIndex(x_d, 80, 141), kInf) << x_d;
  }
  EXPECT_EQ(WidthIndex(50, 80, 40), kInf);  // x_l below c: beyond the opening wins
  EXPECT_TRUE(std::isfinite(WidthIndex(1e-9, 80, 141)));
}

TEST(WidthIndexTest, RejectsBadParameters) {
  ExpectInvalid([] { WidthIndex(10, 0, 141); }, {"c_px", "0"});
  ExpectInvalid([] { WidthIndex(10, -5, 141); }, {"c_px", "-5"});
  ExpectInvalid([] { WidthIndex(10, kNaN, 141); }, {"c_px"});
  ExpectInvalid([] { WidthIndex(10, 80, kNaN); }, {"x_l_px"});
}

// ---------------------------------------------------------------------------------------------
// Profile sampling

// DDI image whose value encodes the pixel: 1 + u + 1000 v (exact in float).
cv::Mat IndexImage(int width, int height) {
  cv::Mat img(height, width, CV_32FC1);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) img.at<float>(v, u) = static_cast<float>(1 + u + 1000 * v);
  }
  return img;
}

double Code(int u, int v) { return 1 + u + 1000 * v; }

TEST(SampleProfileTest, HorizontalLine) {
  const Profile p = SampleProfile(IndexImage(30, 20), {10, 5}, 0.0, 8.0, 1.0);
  ASSERT_EQ(p.t_px.size(), 9u);
  for (int k = 0; k < 9; ++k) {
    EXPECT_EQ(p.t_px[k], k - 4.0);
    EXPECT_EQ(p.ddi_m[k], Code(6 + k, 5));
  }
  // 180 degrees walks the same pixels the other way.
  const Profile back = SampleProfile(IndexImage(30, 20), {10, 5}, 180.0, 8.0, 1.0);
  ASSERT_EQ(back.t_px.size(), 9u);
  for (int k = 0; k < 9; ++k) EXPECT_EQ(back.ddi_m[k], Code(14 - k, 5));
}

TEST(SampleProfileTest, VerticalLine) {
  const Profile p = SampleProfile(IndexImage(30, 20), {7, 10}, 90.0, 6.0, 2.0);
  ASSERT_EQ(p.t_px.size(), 4u);
  const double t[] = {-3, -1, 1, 3};
  const int v[] = {7, 9, 11, 13};
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(p.t_px[k], t[k]);
    EXPECT_EQ(p.ddi_m[k], Code(7, v[k]));
  }
}

TEST(SampleProfileTest, DiagonalLine) {
  // At 45 degrees a step of sqrt(2) moves one pixel in u and in v.
  const Profile p =
      SampleProfile(IndexImage(30, 30), {15, 12}, 45.0, 10 * std::sqrt(2.0), std::sqrt(2.0));
  ASSERT_EQ(p.t_px.size(), 11u);
  for (int k = 0; k < 11; ++k) {
    EXPECT_NEAR(p.t_px[k], (k - 5) * std::sqrt(2.0), 1e-12);
    EXPECT_EQ(p.ddi_m[k], Code(10 + k, 7 + k)) << k;
  }
  // 135 degrees: +u -> -u as t grows.
  const Profile q =
      SampleProfile(IndexImage(30, 30), {15, 12}, 135.0, 4 * std::sqrt(2.0), std::sqrt(2.0));
  ASSERT_EQ(q.t_px.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(q.ddi_m[k], Code(17 - k, 10 + k)) << k;
}

TEST(SampleProfileTest, SamplesAreSymmetricAboutTheCentre) {
  const Profile p = SampleProfile(IndexImage(50, 50), {25, 25}, 30.0, 7.0, 2.0);
  ASSERT_EQ(p.t_px.size(), 4u);  // floor(7 / 2) + 1
  EXPECT_EQ(p.t_px, std::vector<double>({-3, -1, 1, 3}));
  const Profile one = SampleProfile(IndexImage(50, 50), {25, 25}, 30.0, 0.0, 1.0);
  ASSERT_EQ(one.t_px.size(), 1u);
  EXPECT_EQ(one.t_px[0], 0.0);
  EXPECT_EQ(one.ddi_m[0], Code(25, 25));
}

TEST(SampleProfileTest, NearestPixelRoundsHalvesUp) {
  const Profile p = SampleProfile(IndexImage(10, 10), {2.5, 3.49}, 0.0, 0.0, 1.0);
  ASSERT_EQ(p.ddi_m.size(), 1u);
  EXPECT_EQ(p.ddi_m[0], Code(3, 3));
}

TEST(SampleProfileTest, DropsSamplesOutsideTheImage) {
  const cv::Mat img = IndexImage(12, 8);
  // Centre at u = 1: t = -5..5 reaches u = -4..6; u < 0 is dropped (u = -0.4 rounds to 0).
  const Profile p = SampleProfile(img, {1, 3}, 0.0, 10.0, 1.0);
  ASSERT_EQ(p.t_px.size(), 7u);
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(p.t_px[k], k - 1.0);
    EXPECT_EQ(p.ddi_m[k], Code(k, 3));
  }
  // Both ends outside.
  const Profile across = SampleProfile(img, {6, 4}, 90.0, 40.0, 1.0);
  ASSERT_EQ(across.t_px.size(), 8u);
  EXPECT_EQ(across.t_px.front(), -4.0);
  EXPECT_EQ(across.ddi_m.front(), Code(6, 0));
  EXPECT_EQ(across.ddi_m.back(), Code(6, 7));
  // A centre outside the image whose line crosses it.
  const Profile from_outside = SampleProfile(img, {-10, 2}, 0.0, 30.0, 1.0);
  ASSERT_EQ(from_outside.t_px.size(), 6u);  // u = 0..5 (t = 10..15)
  EXPECT_EQ(from_outside.t_px.front(), 10.0);
  EXPECT_EQ(from_outside.ddi_m.front(), Code(0, 2));
  // A line that misses the image, and a very long line that is clipped cheaply.
  EXPECT_TRUE(SampleProfile(img, {-10, -10}, 0.0, 10.0, 1.0).t_px.empty());
  EXPECT_TRUE(SampleProfile(img, {5, -3}, 0.0, 1e6, 1.0).t_px.empty());
  const Profile long_line = SampleProfile(img, {5, 5}, 0.0, 1e9, 1.0);
  EXPECT_EQ(long_line.t_px.size(), 12u);
}

TEST(SampleProfileTest, RejectsBadArgumentsByName) {
  const cv::Mat img = IndexImage(10, 10);
  ExpectInvalid([&] { SampleProfile(cv::Mat(), {1, 1}, 0, 5, 1); }, {"ddi", "empty"});
  ExpectInvalid(
      [&] {
        SampleProfile(cv::Mat(5, 5, CV_64FC1), {1, 1}, 0, 5, 1);
      },
      {"ddi", "CV_32FC1"});
  ExpectInvalid([&] { SampleProfile(img, {kNaN, 1}, 0, 5, 1); }, {"center_px"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, kInf, 5, 1); }, {"angle_deg"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, 0, -1, 1); }, {"length_px", "-1"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, 0, kNaN, 1); }, {"length_px"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, 0, 5, 0); }, {"step_px", "0"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, 0, 5, kNaN); }, {"step_px"});
  ExpectInvalid([&] { SampleProfile(img, {1, 1}, 0, 1e300, 1e-3); }, {"length_px / step_px"});
}

// ---------------------------------------------------------------------------------------------
// EvaluateProfile

TEST(EvaluateProfileTest, KnownTermsOfThreeSeparatedGroups) {
  // G1: 11 samples at t = -60..-50 with 20 mm; G2: 21 at -10..10 with 30 mm; G3: 21 at 40..60
  // with 20 mm.
  Profile p;
  auto add = [&](int from, int to, double ddi) {
    for (int t = from; t <= to; ++t) {
      p.t_px.push_back(t);
      p.ddi_m.push_back(ddi);
    }
  };
  add(-60, -50, 0.02);
  add(-10, 10, 0.03);
  add(40, 60, 0.02);
  const double w_c = std::pow(2.0, 105.0 / 80.0) - 1.0;  // x_d = 50 - (-55)
  const double d_h = (0.03 - 0.02) / 0.03;

  const CostTerms points = EvaluateProfile(p, 141, Options(GmmMode::kPoints2d));
  const double p_counts[3] = {11.0 / 53, 21.0 / 53, 21.0 / 53};
  const double x_expected[3] = {-55, 0, 50};
  const double h_expected[3] = {0.02, 0.03, 0.02};
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(points.p[j], p_counts[j], 1e-12) << j;
    EXPECT_NEAR(points.x[j], x_expected[j], 1e-9) << j;
    EXPECT_NEAR(points.h[j], h_expected[j], 1e-15) << j;
  }
  EXPECT_NEAR(points.d_p, 10.0 / 21.0, 1e-12);
  EXPECT_NEAR(points.d_h, d_h, 1e-12);
  EXPECT_NEAR(points.x_d, 105.0, 1e-9);
  EXPECT_NEAR(points.w_c, w_c, 1e-9);
  EXPECT_NEAR(points.e, (10.0 / 21.0) * w_c / d_h, 1e-9);
  EXPECT_EQ(points.num_samples, 53);
  EXPECT_GE(points.gmm_iterations, 1);

  // Weighted: p is the share of the DDI weight, 0.22 : 0.63 : 0.42.
  const CostTerms weighted = EvaluateProfile(p, 141, Options(GmmMode::kWeighted1d));
  const double p_weight[3] = {0.22 / 1.27, 0.63 / 1.27, 0.42 / 1.27};
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(weighted.p[j], p_weight[j], 1e-12) << j;
    EXPECT_NEAR(weighted.x[j], x_expected[j], 1e-9) << j;
    EXPECT_NEAR(weighted.h[j], h_expected[j], 1e-15) << j;
  }
  EXPECT_NEAR(weighted.d_p, 0.20 / 0.63, 1e-12);
  EXPECT_NEAR(weighted.e, (0.20 / 0.63) * w_c / d_h, 1e-9);

  // The same groups beyond the opening: x_d = 105 > x_l = 100 gives w_c = e = inf.
  const CostTerms narrow = EvaluateProfile(p, 100, Options(GmmMode::kPoints2d));
  EXPECT_EQ(narrow.w_c, kInf);
  EXPECT_EQ(narrow.e, kInf);
}

TEST_P(EvaluatorModeTest, IsolatedObjectScoresLowAndATouchingNeighbourRaisesTheCost) {
  const EvaluatorOptions options = Options(GetParam());
  // 141 samples (centre index 70); an object 50 px wide with its edges at t = -25 and +25.
  const Profile isolated = MakeProfile(141, {{45, 0.05}, {95, 0.05}});
  const CostTerms iso = EvaluateProfile(isolated, 141, options);
  EXPECT_TRUE(std::isfinite(iso.e));
  EXPECT_LT(iso.e, 0.05);
  EXPECT_NEAR(iso.d_h, 1.0, 1e-12);
  EXPECT_LT(iso.d_p, 0.05);

  // A neighbour of equal height touching the right side and reaching past the opening: no
  // depth step on the right any more.
  const Profile crowded = MakeProfile(141, {{45, 0.05}});
  const CostTerms nb = EvaluateProfile(crowded, 141, options);
  // The one-sided space shows in d_p (eq. 2), and so in e. How much depends on where EM stops:
  // with scikit-learn's tolerance (the default) e doubles; converged (1e-8) it is about 8x.
  EXPECT_GT(nb.d_p, 1.5 * iso.d_p);
  EXPECT_GT(nb.e, 1.5 * iso.e);

  // Mirrored, the neighbour on the left costs the same.
  const CostTerms nb_left = EvaluateProfile(Mirror(crowded), 141, options);
  if (std::isinf(nb.e)) {
    EXPECT_EQ(nb_left.e, kInf);
  } else {
    EXPECT_NEAR(nb_left.e, nb.e, 1e-6 * nb.e);
  }
}

TEST_P(EvaluatorModeTest, MirroringTheProfileLeavesTheCostUnchanged) {
  const EvaluatorOptions options = Options(GetParam());
  std::mt19937_64 rng(test::TestSeed(31));
  const int iterations = test::TestIterations(60);
  int finite = 0;
  for (int it = 0; it < iterations; ++it) {
    SCOPED_TRACE(it);
    const Profile p = RandomProfile(rng);
    const CostTerms a = EvaluateProfile(p, 150, options);
    const CostTerms b = EvaluateProfile(Mirror(p), 150, options);
    ASSERT_FALSE(std::isnan(a.e));
    if (std::isinf(a.e)) {
      EXPECT_EQ(b.e, kInf);
      continue;
    }
    ++finite;
    EXPECT_NEAR(b.e, a.e, 1e-6 * std::max(1.0, a.e));
    EXPECT_NEAR(b.x_d, a.x_d, 1e-6);
    EXPECT_NEAR(b.p[0], a.p[2], 1e-6);
    EXPECT_NEAR(b.p[2], a.p[0], 1e-6);
    EXPECT_NEAR(b.h[1], a.h[1], 1e-12);
  }
  EXPECT_GT(finite, iterations / 3) << "too few finite costs for the sweep to mean much";
}

TEST_P(EvaluatorModeTest, TermsAreConsistentAndNeverNaN) {
  const EvaluatorOptions options = Options(GetParam());
  std::mt19937_64 rng(test::TestSeed(32));
  for (int it = 0; it < test::TestIterations(60); ++it) {
    SCOPED_TRACE(it);
    const Profile p = RandomProfile(rng);
    const double x_l = 60 + Uniform01(rng) * 120;
    const CostTerms t = EvaluateProfile(p, x_l, options);
    EXPECT_EQ(t.num_samples, static_cast<int>(p.t_px.size()));
    const double h_max = *std::max_element(p.ddi_m.begin(), p.ddi_m.end());
    if (h_max == 0.0 && GetParam() == GmmMode::kWeighted1d) {
      // Nothing to weigh: no fit, infinite cost, terms left at zero.
      EXPECT_EQ(t.e, kInf);
      EXPECT_EQ(t.gmm_iterations, 0);
      EXPECT_EQ(t.p[0] + t.p[1] + t.p[2], 0.0);
      continue;
    }
    EXPECT_NEAR(t.p[0] + t.p[1] + t.p[2], 1.0, 1e-12);
    EXPECT_EQ(std::max({t.h[0], t.h[1], t.h[2]}), h_max);
    for (double x : t.x) {  // means of samples, or fitted means: inside the sampled span
      EXPECT_GE(x, p.t_px.front() - 1e-9);
      EXPECT_LE(x, p.t_px.back() + 1e-9);
    }
    EXPECT_GE(t.d_p, 0.0);
    EXPECT_LE(t.d_p, 1.0);
    EXPECT_GE(t.d_h, 0.0);
    EXPECT_LE(t.d_h, 1.0);
    EXPECT_EQ(t.x_d, t.x[2] - t.x[0]);
    EXPECT_EQ(t.w_c, WidthIndex(t.x_d, options.c_px, x_l));
    EXPECT_FALSE(std::isnan(t.e));
    if (t.d_h == 0.0 || std::isinf(t.w_c)) {
      EXPECT_EQ(t.e, kInf);
    } else {
      EXPECT_NEAR(t.e, t.d_p * t.w_c / t.d_h, 1e-12 * std::max(1.0, t.e));
    }
  }
}

TEST_P(EvaluatorModeTest, CFractionScalesCWithTheOpeningInPixels) {
  // Two steps 50 px apart on a 141 px line: x_d is about 50 px either way.
  const Profile p = MakeProfile(141, {{45, 0.02}, {95, 0.02}});
  EvaluatorOptions fixed = Options(GetParam());
  fixed.c_px = 80.0;
  EvaluatorOptions scaled = fixed;
  scaled.c_fraction = 0.6;
  for (double x_l : {141.0, 90.0}) {
    const CostTerms a = EvaluateProfile(p, x_l, fixed);
    const CostTerms b = EvaluateProfile(p, x_l, scaled);
    EXPECT_EQ(a.x_d, b.x_d);
    EXPECT_EQ(a.w_c, WidthIndex(a.x_d, 80.0, x_l));
    EXPECT_EQ(b.w_c, WidthIndex(b.x_d, 0.6 * x_l, x_l)) << x_l;
  }
  EXPECT_NE(EvaluateProfile(p, 90.0, scaled).w_c, EvaluateProfile(p, 90.0, fixed).w_c);
}

TEST_P(EvaluatorModeTest, FlatProfilesAndTinyProfilesCostInfinity) {
  const EvaluatorOptions options = Options(GetParam());
  const CostTerms flat = EvaluateProfile(MakeProfile(100, {}), 141, options);
  EXPECT_EQ(flat.e, kInf);
  EXPECT_EQ(flat.d_h, 0.0);
  EXPECT_EQ(flat.num_samples, 100);
  // Constant non-zero DDI: every h is equal, so d_h = 0.
  Profile constant = MakeProfile(50, {});
  for (double& d : constant.ddi_m) d = 0.01;
  EXPECT_EQ(EvaluateProfile(constant, 141, options).e, kInf);
  for (int n : {0, 1, 2}) {
    const CostTerms tiny = EvaluateProfile(MakeProfile(n, {}), 141, options);
    EXPECT_EQ(tiny.e, kInf) << n;
    EXPECT_EQ(tiny.num_samples, n);
    EXPECT_EQ(tiny.gmm_iterations, 0);
  }
}

TEST(EvaluateProfileTest, EmptyComponentHasNoShareNoHeightAndSitsAtItsMean) {
  // Weighted: two spikes carry all the weight; the middle component gets none of it.
  const CostTerms t = EvaluateProfile(MakeProfile(141, {{45, 0.05}, {95, 0.05}}), 141,
                                      Options(GmmMode::kWeighted1d));
  EXPECT_EQ(t.p[1], 0.0);
  EXPECT_EQ(t.h[1], 0.0);
  EXPECT_TRUE(std::isfinite(t.x[1]));
  EXPECT_NEAR(t.p[0], 0.5, 1e-12);
  EXPECT_NEAR(t.p[2], 0.5, 1e-12);
  EXPECT_NEAR(t.x[0], -25.0, 1e-9);
  EXPECT_NEAR(t.x[2], 25.0, 1e-9);
  EXPECT_EQ(t.d_p, 0.0);
  EXPECT_EQ(t.e, 0.0);  // d_p = 0 with finite w_c: exactly 0, not NaN
}

TEST(EvaluateProfileTest, RejectsBadInputByName) {
  const EvaluatorOptions o;
  Profile p = MakeProfile(10, {});
  ExpectInvalid([&] { EvaluateProfile(p, 0, o); }, {"x_l_px", "0"});
  ExpectInvalid([&] { EvaluateProfile(p, kNaN, o); }, {"x_l_px"});
  ExpectInvalid([&] { EvaluateProfile(p, kInf, o); }, {"x_l_px"});
  Profile unequal = p;
  unequal.ddi_m.pop_back();
  ExpectInvalid([&] { EvaluateProfile(unequal, 100, o); }, {"profile", "10", "9"});
  Profile nan_ddi = p;
  nan_ddi.ddi_m[3] = kNaN;
  ExpectInvalid([&] { EvaluateProfile(nan_ddi, 100, o); }, {"profile.ddi_m[3]"});
  Profile negative = p;
  negative.ddi_m[4] = -0.01;
  ExpectInvalid([&] { EvaluateProfile(negative, 100, o); }, {"profile.ddi_m[4]", "-0.01"});
  Profile bad_t = p;
  bad_t.t_px[2] = kInf;
  ExpectInvalid([&] { EvaluateProfile(bad_t, 100, o); }, {"profile.t_px[2]"});
}

INSTANTIATE_TEST_SUITE_P(Modes, EvaluatorModeTest,
                         ::testing::Values(GmmMode::kPoints2d, GmmMode::kWeighted1d), ModeName);

// ---------------------------------------------------------------------------------------------
// EvaluateCandidates and the ranking

Candidate MakeCandidate(int region_index, int cluster_id, int angle_index, cv::Point2d center,
                        double angle_deg) {
  Candidate c;
  c.region_index = region_index;
  c.cluster_id = cluster_id;
  c.angle_index = angle_index;
  c.center_px = center;
  c.angle_deg = angle_deg;
  c.width_px = 40;
  return c;
}

Region MakeRegion(int id, double median_depth_m) {
  Region r;
  r.id = id;
  r.median_depth_m = median_depth_m;
  return r;
}

// A 40 x 100 px box 50 mm above a floor at 0.5 m, centred at (149.5, 99.5); optionally a
// neighbour of the same height touching its right side.
cv::Mat BoxScene(bool neighbour) {
  cv::Mat depth = test::FlatDepth(300, 200, 0.5f);
  test::AddBoxTop(depth, 130, 50, 170, 150, 0.45f);
  if (neighbour) test::AddBoxTop(depth, 170, 50, 290, 150, 0.45f);
  return ComputeDdi(depth, DdiOptions());
}

TEST(EvaluateCandidatesTest, UsesTheOpeningAtTheRegionDepthAndTheSampledProfile) {
  const cv::Mat ddi = BoxScene(false);
  const std::vector<Region> regions = {MakeRegion(4, 0.45), MakeRegion(7, 0.30)};
  const std::vector<Candidate> candidates = {MakeCandidate(0, 4, 0, {149.5, 99.5}, 0.0),
                                             MakeCandidate(0, 4, 1, {149.5, 99.5}, 90.0),
                                             MakeCandidate(1, 7, 0, {60, 60}, 45.0)};
  const double fx = 615.0;
  for (GmmMode mode : {GmmMode::kPoints2d, GmmMode::kWeighted1d}) {
    const EvaluatorOptions options = Options(mode);
    const std::vector<ScoredCandidate> scored =
        EvaluateCandidates(ddi, regions, candidates, fx, options);
    ASSERT_EQ(scored.size(), 3u);
    for (size_t i = 0; i < 3; ++i) {
      const Candidate& c = candidates[i];
      const double depth = regions[c.region_index].median_depth_m;
      EXPECT_NEAR(scored[i].x_l_px, 615.0 * 0.085 / depth, 1e-9);
      EXPECT_EQ(scored[i].candidate.angle_index, c.angle_index);
      EXPECT_EQ(scored[i].candidate.cluster_id, c.cluster_id);
      const CostTerms direct =
          EvaluateProfile(SampleProfile(ddi, c.center_px, c.angle_deg, scored[i].x_l_px, 1.0),
                          scored[i].x_l_px, options);
      EXPECT_EQ(scored[i].terms.e, direct.e);
      EXPECT_EQ(scored[i].terms.num_samples, direct.num_samples);
    }
    // x_l = 116 px at 0.45 m: floor(116.2) + 1 samples.
    EXPECT_EQ(scored[0].terms.num_samples, 117);
    EXPECT_TRUE(std::isfinite(scored[0].terms.e));
    // The candidate on the empty floor sees no depth step.
    EXPECT_EQ(scored[2].terms.e, kInf);
  }
  EXPECT_TRUE(EvaluateCandidates(ddi, regions, {}, fx, EvaluatorOptions()).empty());
}

TEST(EvaluateCandidatesTest, PrefersClosingWhereThereIsSpaceOnBothSides) {
  const std::vector<Region> regions = {MakeRegion(0, 0.45)};
  std::vector<Candidate> candidates;
  for (int k = 0; k < 4; ++k) candidates.push_back(MakeCandidate(0, 0, k, {149.5, 99.5}, 45.0 * k));
  for (GmmMode mode : {GmmMode::kPoints2d, GmmMode::kWeighted1d}) {
    SCOPED_TRACE(ToString(mode));
    const auto scored =
        EvaluateCandidates(BoxScene(true), regions, candidates, 615.0, Options(mode));
    // Closing along u runs into the neighbour; along v there is floor on both sides.
    EXPECT_GT(scored[0].terms.e, scored[2].terms.e);
    const auto best = std::min_element(
        scored.begin(), scored.end(),
        [&](const auto& a, const auto& b) { return BetterCandidate(a, b, regions); });
    EXPECT_EQ(best->candidate.angle_index, 2);
    // Alone, the box is graspable both ways.
    const auto alone =
        EvaluateCandidates(BoxScene(false), regions, candidates, 615.0, Options(mode));
    EXPECT_LT(alone[0].terms.e, 0.05);
    EXPECT_LT(alone[2].terms.e, 0.05);
  }
}

TEST(EvaluateCandidatesTest, RejectsBadInputByName) {
  const cv::Mat ddi = BoxScene(false);
  const std::vector<Region> regions = {MakeRegion(0, 0.45)};
  const std::vector<Candidate> ok = {MakeCandidate(0, 0, 0, {100, 100}, 0)};
  const EvaluatorOptions o;
  ExpectInvalid([&] { EvaluateCandidates(cv::Mat(), regions, ok, 615, o); }, {"ddi"});
  ExpectInvalid([&] { EvaluateCandidates(ddi, regions, ok, 0, o); }, {"fx", "0"});
  ExpectInvalid([&] { EvaluateCandidates(ddi, regions, ok, kNaN, o); }, {"fx"});
  const std::vector<Candidate> bad_index = {ok[0], MakeCandidate(3, 0, 0, {100, 100}, 0)};
  ExpectInvalid([&] { EvaluateCandidates(ddi, regions, bad_index, 615, o); },
                {"candidates[1].region_index", "3"});
  const std::vector<Region> bad_depth = {MakeRegion(0, 0.0)};
  ExpectInvalid([&] { EvaluateCandidates(ddi, bad_depth, ok, 615, o); },
                {"regions[0].median_depth_m"});
  EvaluatorOptions bad = o;
  bad.sample_step_px = 0;
  ExpectInvalid([&] { EvaluateCandidates(ddi, regions, ok, 615, bad); },
                {"evaluator.sample_step_px"});
}

ScoredCandidate Scored(int region_index, int cluster_id, int angle_index, double e, double w_c,
                       double d_h) {
  ScoredCandidate s;
  s.candidate = MakeCandidate(region_index, cluster_id, angle_index, {0, 0}, 0);
  s.terms.e = e;
  s.terms.w_c = w_c;
  s.terms.d_h = d_h;
  return s;
}

TEST(BetterCandidateTest, FollowsTheDocumentedTieOrder) {
  const std::vector<Region> regions = {MakeRegion(0, 0.50), MakeRegion(1, 0.40),
                                       MakeRegion(2, 0.50)};
  // Lower e first.
  EXPECT_TRUE(BetterCandidate(Scored(0, 0, 0, 0.1, 5, 1), Scored(1, 1, 0, 0.2, 1, 1), regions));
  EXPECT_FALSE(BetterCandidate(Scored(1, 1, 0, 0.2, 1, 1), Scored(0, 0, 0, 0.1, 5, 1), regions));
  EXPECT_TRUE(BetterCandidate(Scored(0, 0, 0, 3.0, 5, 1), Scored(1, 1, 0, kInf, 1, 1), regions));
  // Equal e (the common 0): lower w_c / d_h.
  EXPECT_TRUE(
      BetterCandidate(Scored(0, 0, 0, 0.0, 1.2, 1.0), Scored(1, 1, 0, 0.0, 1.2, 0.5), regions));
  EXPECT_FALSE(
      BetterCandidate(Scored(1, 1, 0, 0.0, 1.2, 0.5), Scored(0, 0, 0, 0.0, 1.2, 1.0), regions));
  // ... where d_h = 0 counts as +inf.
  EXPECT_TRUE(
      BetterCandidate(Scored(0, 0, 0, kInf, 100, 0.01), Scored(1, 1, 0, kInf, 1.0, 0.0), regions));
  // Then the closer region.
  EXPECT_TRUE(
      BetterCandidate(Scored(1, 1, 5, kInf, kInf, 0), Scored(0, 0, 0, kInf, kInf, 0), regions));
  EXPECT_FALSE(
      BetterCandidate(Scored(0, 0, 0, kInf, kInf, 0), Scored(1, 1, 5, kInf, kInf, 0), regions));
  // Then the lower cluster id (regions 0 and 2 are at the same depth).
  EXPECT_TRUE(BetterCandidate(Scored(2, 3, 9, 0.0, 2, 1), Scored(0, 8, 0, 0.0, 2, 1), regions));
  // Then the lower angle index.
  EXPECT_TRUE(BetterCandidate(Scored(0, 3, 1, 0.0, 2, 1), Scored(0, 3, 4, 0.0, 2, 1), regions));
  EXPECT_FALSE(BetterCandidate(Scored(0, 3, 4, 0.0, 2, 1), Scored(0, 3, 1, 0.0, 2, 1), regions));
  // Irreflexive.
  const ScoredCandidate a = Scored(0, 3, 1, 0.0, 2, 1);
  EXPECT_FALSE(BetterCandidate(a, a, regions));
}

TEST(BetterCandidateTest, IsAStrictWeakOrderThatSortsLexicographically) {
  std::mt19937_64 rng(test::TestSeed(33));
  std::vector<Region> regions;
  for (int r = 0; r < 4; ++r) regions.push_back(MakeRegion(r, 0.4 + 0.05 * (r % 2)));
  const double es[] = {0.0, 0.0, 0.3, kInf};
  const double dhs[] = {0.0, 0.5, 1.0};
  std::vector<ScoredCandidate> all;
  for (int i = 0; i < 200; ++i) {
    const int r = static_cast<int>(Uniform01(rng) * 4);
    all.push_back(Scored(r, r, static_cast<int>(Uniform01(rng) * 3),
                         es[static_cast<int>(Uniform01(rng) * 4)],
                         Uniform01(rng) < 0.3 ? kInf : 1.0 + static_cast<int>(Uniform01(rng) * 3),
                         dhs[static_cast<int>(Uniform01(rng) * 3)]));
  }
  // The documented key, written out independently.
  auto key = [&](const ScoredCandidate& s) {
    const double secondary = s.terms.d_h > 0 ? s.terms.w_c / s.terms.d_h : kInf;
    return std::make_tuple(s.terms.e, secondary, regions[s.candidate.region_index].median_depth_m,
                           s.candidate.cluster_id, s.candidate.angle_index);
  };
  for (const ScoredCandidate& a : all) {
    for (const ScoredCandidate& b : all) {
      ASSERT_EQ(BetterCandidate(a, b, regions), key(a) < key(b));
    }
  }
  std::vector<ScoredCandidate> sorted = all;
  std::sort(sorted.begin(), sorted.end(),
            [&](const auto& a, const auto& b) { return BetterCandidate(a, b, regions); });
  for (size_t i = 1; i < sorted.size(); ++i) EXPECT_FALSE(key(sorted[i]) < key(sorted[i - 1]));
}

TEST(BetterCandidateTest, RejectsRegionIndicesOutsideTheRegions) {
  const std::vector<Region> regions = {MakeRegion(0, 0.5)};
  ExpectInvalid(
      [&] { BetterCandidate(Scored(1, 0, 0, 0, 1, 1), Scored(0, 0, 0, 0, 1, 1), regions); },
      {"a.candidate.region_index", "1"});
  ExpectInvalid(
      [&] { BetterCandidate(Scored(0, 0, 0, 0, 1, 1), Scored(-1, 0, 0, 0, 1, 1), regions); },
      {"b.candidate.region_index", "-1"});
}

}  // namespace
}  // namespace dbp
