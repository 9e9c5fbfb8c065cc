// Tests of the EM fits of Gaussian mixtures (lib/src/gmm.cpp): invariants of EM on seeded random
// data, recovery of known mixtures, determinism and input validation.
#include "dbp/gmm.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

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

// Standard normal by Box-Muller from the library-independent uniform mapping.
double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

struct Truth2d {
  double weight;
  Eigen::Vector2d mean;
  Eigen::Vector2d stddev;
};

// n points from the mixture; labels[i] is the true component of point i.
std::vector<Eigen::Vector2d> Sample2d(std::mt19937_64& rng, const std::vector<Truth2d>& truth,
                                      int n, std::vector<int>* labels = nullptr) {
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < n; ++i) {
    double u = Uniform01(rng);
    size_t c = 0;
    while (c + 1 < truth.size() && u >= truth[c].weight) u -= truth[c++].weight;
    points.emplace_back(truth[c].mean(0) + truth[c].stddev(0) * Normal(rng),
                        truth[c].mean(1) + truth[c].stddev(1) * Normal(rng));
    if (labels) labels->push_back(static_cast<int>(c));
  }
  return points;
}

// Random data with random structure: 1-4 clusters of random spread, sometimes degenerate
// (duplicated points, a constant coordinate).
std::vector<Eigen::Vector2d> RandomData(std::mt19937_64& rng) {
  const int clusters = 1 + static_cast<int>(Uniform01(rng) * 4);
  std::vector<Truth2d> truth;
  for (int c = 0; c < clusters; ++c) {
    truth.push_back(
        {1.0 / clusters,
         {Uniform01(rng) * 200 - 100, Uniform01(rng) * 60},
         {0.1 + Uniform01(rng) * 20, Uniform01(rng) < 0.2 ? 0.0 : Uniform01(rng) * 10}});
  }
  const int n = 5 + static_cast<int>(Uniform01(rng) * 200);
  std::vector<Eigen::Vector2d> points = Sample2d(rng, truth, n);
  if (Uniform01(rng) < 0.2) {
    for (int i = 0; i < n / 2; ++i) points[i] = points[0];
  }
  return points;
}

// Checks the invariants every fit must satisfy.
void ExpectWellFormed(const GmmFit& fit, size_t n, int k, const GmmOptions& options, bool two_d) {
  ASSERT_EQ(fit.components.size(), static_cast<size_t>(k));
  ASSERT_EQ(fit.assignment.size(), n);
  ASSERT_EQ(fit.log_likelihood_history.size(), static_cast<size_t>(fit.iterations) + 1);
  EXPECT_GE(fit.iterations, 1);
  EXPECT_LE(fit.iterations, options.max_iterations);
  EXPECT_EQ(fit.log_likelihood, fit.log_likelihood_history.back());
  EXPECT_TRUE(std::isfinite(fit.log_likelihood));
  double weight_sum = 0.0;
  for (int j = 0; j < k; ++j) {
    const GaussianComponent& g = fit.components[j];
    EXPECT_GE(g.weight, 0.0);
    weight_sum += g.weight;
    if (j > 0) {
      EXPECT_LE(fit.components[j - 1].mean(0), g.mean(0)) << "not sorted by mean x";
    }
    EXPECT_TRUE(g.mean.allFinite());
    EXPECT_TRUE(g.covariance.allFinite());
    if (two_d) {
      EXPECT_EQ(g.covariance(0, 1), g.covariance(1, 0));
      const Eigen::Vector2d eig =
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(g.covariance, Eigen::EigenvaluesOnly)
              .eigenvalues();
      EXPECT_GE(eig.minCoeff(), options.variance_floor * (1 - 1e-9)) << "below the variance floor";
    } else {
      EXPECT_GE(g.covariance(0, 0), options.variance_floor);
      EXPECT_EQ(g.mean(1), 0.0);
      EXPECT_EQ(g.covariance(1, 1), 0.0);
      EXPECT_EQ(g.covariance(0, 1), 0.0);
    }
  }
  EXPECT_NEAR(weight_sum, 1.0, 1e-12);
  for (int a : fit.assignment) {
    EXPECT_GE(a, 0);
    EXPECT_LT(a, k);
  }
}

void ExpectNonDecreasing(const std::vector<double>& history) {
  for (size_t i = 1; i < history.size(); ++i) {
    const double slack = 1e-9 * std::max(1.0, std::abs(history[i - 1]));
    EXPECT_GE(history[i], history[i - 1] - slack) << "log-likelihood fell at iteration " << i;
  }
}

TEST(GmmOptionsTest, DefaultsAreValid) {
  GmmOptions options;
  EXPECT_EQ(options.max_iterations, 100);
  EXPECT_NO_THROW(options.Validate());
}

TEST(GmmOptionsTest, RejectsBadFieldsByName) {
  for (int bad : {0, -1, 100001}) {
    GmmOptions o;
    o.max_iterations = bad;
    ExpectInvalid([&] { o.Validate(); }, {"gmm.max_iterations", std::to_string(bad)});
  }
  for (double bad : {-1e-9, kNaN, kInf}) {
    GmmOptions o;
    o.tolerance = bad;
    ExpectInvalid([&] { o.Validate(); }, {"gmm.tolerance"});
  }
  for (double bad : {0.0, -1.0, 1e-13, 1e13, kNaN, kInf}) {
    GmmOptions o;
    o.variance_floor = bad;
    ExpectInvalid([&] { o.Validate(); }, {"gmm.variance_floor"});
  }
  GmmOptions o;
  o.max_iterations = 0;
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, 1}}, 1, o); }, {"gmm.max_iterations"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {1, 1}, 1, o); }, {"gmm.max_iterations"});
}

TEST(Gmm2dTest, RejectsBadInputByName) {
  const GmmOptions o;
  ExpectInvalid([&] { FitGmm2d({}, 3, o); }, {"points", "0"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, 1}}, 0, o); }, {"k", "0"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, 1}}, -2, o); }, {"k", "-2"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, 1}}, 3, o); }, {"k (3)", "2"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, 1}, {kNaN, 2}}, 1, o); }, {"points[2]", "nan"});
  ExpectInvalid([&] { FitGmm2d({{0, kInf}, {1, 1}}, 1, o); }, {"points[0]", "inf"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1e200, 1}}, 1, o); }, {"points[1]"});
  ExpectInvalid([&] { FitGmm2d({{0, 0}, {1, -2e30}}, 1, o); }, {"points[1]", "1e30"});
}

// The documented bound holds: points spread over +-1e30 fit to finite, well-formed components.
TEST(Gmm2dTest, CoordinatesAtTheDocumentedBoundFit) {
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < 40; ++i) {
    const double t = (i % 7 - 3) / 3.0, u = (i % 5 - 2) / 2.0;
    points.emplace_back(1e30 * t, 1e30 * u);
  }
  for (int k : {1, 3}) {
    const GmmFit fit = FitGmm2d(points, k, GmmOptions());
    EXPECT_TRUE(std::isfinite(fit.log_likelihood)) << k;
    for (const GaussianComponent& g : fit.components) {
      EXPECT_TRUE(g.mean.allFinite() && g.covariance.allFinite()) << k;
    }
  }
  std::vector<double> x, w;
  for (int i = 0; i < 40; ++i) {
    x.push_back(1e30 * ((i % 9) - 4) / 4.0);
    w.push_back(1e29 * (1 + i % 3));
  }
  EXPECT_TRUE(std::isfinite(FitGmm1dWeighted(x, w, 3, GmmOptions()).log_likelihood));
}

TEST(Gmm1dTest, RejectsBadInputByName) {
  const GmmOptions o;
  ExpectInvalid([&] { FitGmm1dWeighted({}, {}, 1, o); }, {"x", "0"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {1}, 1, o); }, {"x and w", "2", "1"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {1, 1}, 0, o); }, {"k", "0"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {1, 1}, 3, o); }, {"k (3)"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, kNaN}, {1, 1}, 1, o); }, {"x[1]", "nan"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {1, -0.5}, 1, o); }, {"w[1]", "-0.5"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {kNaN, 1}, 1, o); }, {"w[0]", "nan"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1}, {kInf, 1}, 1, o); }, {"w[0]", "inf"});
  ExpectInvalid([&] { FitGmm1dWeighted({0, 1, 2}, {0, 0, 0}, 1, o); }, {"w", "positive"});
}

TEST(Gmm2dTest, LogLikelihoodNeverDecreasesAndFitsAreWellFormed) {
  std::mt19937_64 rng(test::TestSeed(11));
  GmmOptions options;
  options.tolerance = 0.0;  // run every iteration: the whole EM path is checked
  options.max_iterations = 60;
  const int iterations = test::TestIterations(60);
  for (int it = 0; it < iterations; ++it) {
    const std::vector<Eigen::Vector2d> points = RandomData(rng);
    const int k = 1 + static_cast<int>(Uniform01(rng) * std::min<size_t>(5, points.size()));
    SCOPED_TRACE(::testing::Message()
                 << "iteration " << it << ", n " << points.size() << ", k " << k);
    const GmmFit fit = FitGmm2d(points, k, options);
    ExpectWellFormed(fit, points.size(), k, options, true);
    ExpectNonDecreasing(fit.log_likelihood_history);
  }
}

TEST(Gmm1dTest, LogLikelihoodNeverDecreasesAndFitsAreWellFormed) {
  std::mt19937_64 rng(test::TestSeed(12));
  GmmOptions options;
  options.tolerance = 0.0;
  options.max_iterations = 60;
  const int iterations = test::TestIterations(60);
  for (int it = 0; it < iterations; ++it) {
    const std::vector<Eigen::Vector2d> points = RandomData(rng);
    std::vector<double> x, w;
    for (const Eigen::Vector2d& p : points) {
      x.push_back(p(0));
      w.push_back(Uniform01(rng) < 0.3 ? 0.0
                                       : std::abs(p(1)));  // many zero weights, as in a DDI profile
    }
    w[0] = 1.0;
    const int k = 1 + static_cast<int>(Uniform01(rng) * std::min<size_t>(5, x.size()));
    SCOPED_TRACE(::testing::Message() << "iteration " << it << ", n " << x.size() << ", k " << k);
    const GmmFit fit = FitGmm1dWeighted(x, w, k, options);
    ExpectWellFormed(fit, x.size(), k, options, false);
    ExpectNonDecreasing(fit.log_likelihood_history);
  }
}

TEST(Gmm2dTest, RecoversAWellSeparatedThreeComponentMixture) {
  const std::vector<Truth2d> truth = {
      {0.2, {-50, 0}, {3, 1}}, {0.5, {0, 30}, {4, 2}}, {0.3, {50, 5}, {3, 1.5}}};
  std::mt19937_64 rng(test::TestSeed(13));
  const int iterations = test::TestIterations(5);
  for (int it = 0; it < iterations; ++it) {
    SCOPED_TRACE(it);
    std::vector<int> labels;
    const std::vector<Eigen::Vector2d> points = Sample2d(rng, truth, 3000, &labels);
    const GmmFit fit = FitGmm2d(points, 3, GmmOptions());
    EXPECT_TRUE(fit.converged);
    ASSERT_EQ(fit.components.size(), 3u);
    // Compared with the sample's own statistics per true label, which removes sampling noise.
    for (int j = 0; j < 3; ++j) {
      double count = 0.0;
      Eigen::Vector2d mean = Eigen::Vector2d::Zero(), sq = Eigen::Vector2d::Zero();
      for (size_t i = 0; i < points.size(); ++i) {
        if (labels[i] != j) continue;
        count += 1.0;
        mean += points[i];
        sq += points[i].cwiseProduct(points[i]);
      }
      mean /= count;
      const Eigen::Vector2d sd = (sq / count - mean.cwiseProduct(mean)).cwiseSqrt();
      const GaussianComponent& g = fit.components[j];
      EXPECT_NEAR(g.weight, count / points.size(), 0.005) << j;
      EXPECT_NEAR(g.weight, truth[j].weight, 0.05) << j;
      EXPECT_NEAR(g.mean(0), mean(0), 0.2) << j;
      EXPECT_NEAR(g.mean(1), mean(1), 0.2) << j;
      EXPECT_NEAR(std::sqrt(g.covariance(0, 0)), sd(0), 0.1 * sd(0)) << j;
      EXPECT_NEAR(std::sqrt(g.covariance(1, 1)), sd(1), 0.1 * sd(1)) << j;
      EXPECT_NEAR(std::sqrt(g.covariance(1, 1)), truth[j].stddev(1), 0.3 * truth[j].stddev(1)) << j;
    }
    int agree = 0;
    for (size_t i = 0; i < points.size(); ++i) agree += fit.assignment[i] == labels[i];
    EXPECT_GE(agree, 0.995 * points.size());
  }
}

TEST(Gmm1dTest, RecoversAMixtureFromItsWeightedHistogram) {
  // The histogram of 0.2 N(-40, 5^2) + 0.5 N(0, 3^2) + 0.3 N(35, 6^2) on a 0.25-wide grid.
  const double wt[3] = {0.2, 0.5, 0.3}, mu[3] = {-40, 0, 35}, sd[3] = {5, 3, 6};
  std::vector<double> x, w;
  for (double t = -100; t <= 100; t += 0.25) {
    double density = 0.0;
    for (int j = 0; j < 3; ++j) {
      const double z = (t - mu[j]) / sd[j];
      density += wt[j] * std::exp(-0.5 * z * z) / (sd[j] * std::sqrt(2 * M_PI));
    }
    x.push_back(t);
    w.push_back(density);
  }
  GmmOptions options;
  options.tolerance = 1e-10;
  options.max_iterations = 2000;
  const GmmFit fit = FitGmm1dWeighted(x, w, 3, options);
  EXPECT_TRUE(fit.converged);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(fit.components[j].weight, wt[j], 1e-3) << j;
    EXPECT_NEAR(fit.components[j].mean(0), mu[j], 1e-2) << j;
    // The grid adds its spacing^2 / 12 to the variance (Sheppard's correction).
    EXPECT_NEAR(fit.components[j].covariance(0, 0), sd[j] * sd[j] + 0.25 * 0.25 / 12, 2e-2) << j;
  }
  // The hard assignment splits the axis between the components.
  for (size_t i = 0; i < x.size(); ++i) {
    const int expected = x[i] < -20 ? 0 : (x[i] < 15 ? 1 : 2);
    if (std::abs(x[i] + 20) > 5 && std::abs(x[i] - 15) > 5) {
      EXPECT_EQ(fit.assignment[i], expected) << x[i];
    }
  }
}

TEST(Gmm2dTest, OneComponentIsTheSampleMeanAndCovariance) {
  std::mt19937_64 rng(test::TestSeed(14));
  const std::vector<Eigen::Vector2d> points = Sample2d(rng, {{1.0, {3, -2}, {2, 5}}}, 200);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) mean += p;
  mean /= points.size();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& p : points) cov += (p - mean) * (p - mean).transpose();
  cov /= points.size();
  const GmmFit fit = FitGmm2d(points, 1, GmmOptions());
  ASSERT_EQ(fit.components.size(), 1u);
  EXPECT_NEAR(fit.components[0].weight, 1.0, 1e-15);
  EXPECT_NEAR((fit.components[0].mean - mean).norm(), 0.0, 1e-9);
  EXPECT_NEAR((fit.components[0].covariance - cov).norm(), 0.0, 1e-9);
  // The mean log-likelihood of a Gaussian at its ML fit: -log(2 pi) - log|S| / 2 - 1.
  EXPECT_NEAR(fit.log_likelihood, -std::log(2 * M_PI) - 0.5 * std::log(cov.determinant()) - 1.0,
              1e-9);
  EXPECT_TRUE(fit.converged);
}

TEST(Gmm1dTest, OneComponentIsTheWeightedMeanAndVariance) {
  const std::vector<double> x = {1, 2, 4, 8}, w = {1, 0, 2, 1};
  const double mean = (1 + 8 + 8) / 4.0;
  const double var =
      ((1 - mean) * (1 - mean) + 2 * (4 - mean) * (4 - mean) + (8 - mean) * (8 - mean)) / 4.0;
  const GmmFit fit = FitGmm1dWeighted(x, w, 1, GmmOptions());
  EXPECT_NEAR(fit.components[0].mean(0), mean, 1e-12);
  EXPECT_NEAR(fit.components[0].covariance(0, 0), var, 1e-12);
  EXPECT_EQ(fit.assignment, std::vector<int>({0, 0, 0, 0}));
}

TEST(Gmm1dTest, ScalingAllWeightsChangesNothing) {
  std::mt19937_64 rng(test::TestSeed(15));
  std::vector<double> x, w, w3;
  for (int i = 0; i < 150; ++i) {
    x.push_back(i - 75.0);
    w.push_back(Uniform01(rng) < 0.8 ? 0.0 : Uniform01(rng) * 0.05);
    w3.push_back(4.0 * w.back());  // a power of two keeps every product exact
  }
  w[10] = 0.05;
  w3[10] = 0.2;
  const GmmFit a = FitGmm1dWeighted(x, w, 3, GmmOptions());
  const GmmFit b = FitGmm1dWeighted(x, w3, 3, GmmOptions());
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.iterations, b.iterations);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(a.components[j].mean(0), b.components[j].mean(0), 1e-9);
    EXPECT_NEAR(a.components[j].weight, b.components[j].weight, 1e-12);
  }
}

TEST(Gmm2dTest, IsDeterministic) {
  std::mt19937_64 rng(test::TestSeed(16));
  for (int it = 0; it < test::TestIterations(10); ++it) {
    const std::vector<Eigen::Vector2d> points = RandomData(rng);
    const int k = std::min<int>(3, static_cast<int>(points.size()));
    const GmmFit a = FitGmm2d(points, k, GmmOptions());
    const GmmFit b = FitGmm2d(points, k, GmmOptions());
    EXPECT_EQ(a.assignment, b.assignment);
    EXPECT_EQ(a.log_likelihood_history, b.log_likelihood_history);
    for (int j = 0; j < k; ++j) {
      EXPECT_EQ(a.components[j].weight, b.components[j].weight);
      EXPECT_EQ(a.components[j].mean, b.components[j].mean);
      EXPECT_EQ(a.components[j].covariance, b.components[j].covariance);
    }
  }
}

TEST(Gmm1dTest, IsDeterministic) {
  const std::vector<double> x = {-3, -2, -1, 0, 1, 2, 3, 10, 11, 12};
  const std::vector<double> w = {0.1, 0.5, 0.1, 0, 0, 0.2, 0.7, 0.3, 0.3, 0};
  const GmmFit a = FitGmm1dWeighted(x, w, 3, GmmOptions());
  const GmmFit b = FitGmm1dWeighted(x, w, 3, GmmOptions());
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.log_likelihood_history, b.log_likelihood_history);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(a.components[j].mean, b.components[j].mean);
}

TEST(Gmm2dTest, MirroredDataGiveAMirroredFit) {
  std::mt19937_64 rng(test::TestSeed(17));
  for (int it = 0; it < test::TestIterations(20); ++it) {
    SCOPED_TRACE(it);
    const std::vector<Eigen::Vector2d> points =
        Sample2d(rng,
                 {{0.3, {-40, 2}, {8, 1}},
                  {0.3, {Uniform01(rng) * 20 - 10, 40}, {4, 5}},
                  {0.4, {45, 1}, {10, 1}}},
                 100 + static_cast<int>(Uniform01(rng) * 60));
    std::vector<Eigen::Vector2d> mirrored;
    for (auto p = points.rbegin(); p != points.rend(); ++p)
      mirrored.emplace_back(-(*p)(0), (*p)(1));
    const GmmFit a = FitGmm2d(points, 3, GmmOptions());
    const GmmFit b = FitGmm2d(mirrored, 3, GmmOptions());
    for (int j = 0; j < 3; ++j) {
      const GaussianComponent& ga = a.components[j];
      const GaussianComponent& gb = b.components[2 - j];
      EXPECT_NEAR(ga.weight, gb.weight, 1e-6);
      EXPECT_NEAR(ga.mean(0), -gb.mean(0), 1e-6);
      EXPECT_NEAR(ga.mean(1), gb.mean(1), 1e-6);
      EXPECT_NEAR(ga.covariance(0, 1), -gb.covariance(0, 1), 1e-6);
    }
  }
}

TEST(Gmm2dTest, DegenerateDataStayFinite) {
  // Identical points, k = n: every component sits on the point with the floor as covariance.
  GmmOptions options;
  const GmmFit same = FitGmm2d({{2, 3}, {2, 3}, {2, 3}}, 3, options);
  ExpectWellFormed(same, 3, 3, options, true);
  for (const GaussianComponent& g : same.components) {
    EXPECT_EQ(g.mean, Eigen::Vector2d(2, 3));
    EXPECT_NEAR(g.covariance(0, 0), options.variance_floor, 1e-15);
    EXPECT_NEAR(g.covariance(1, 1), options.variance_floor, 1e-15);
    EXPECT_NEAR(g.covariance(0, 1), 0.0, 1e-15);
  }
  // Collinear points: the covariance across the line is held at the floor.
  std::vector<Eigen::Vector2d> line;
  for (int i = 0; i < 30; ++i) line.emplace_back(i, 2.0 * i);
  const GmmFit fit = FitGmm2d(line, 2, options);
  ExpectWellFormed(fit, line.size(), 2, options, true);
  // A single point with k = 1.
  const GmmFit single = FitGmm2d({{5, -1}}, 1, options);
  ExpectWellFormed(single, 1, 1, options, true);
  EXPECT_EQ(single.components[0].mean, Eigen::Vector2d(5, -1));
}

TEST(Gmm2dTest, MoreComponentsThanTheEvaluatorUsesWork) {
  // k = 5 runs the general (not fixed-k) code path.
  const std::vector<Truth2d> truth = {{0.2, {-80, 0}, {2, 1}},
                                      {0.2, {-40, 10}, {2, 1}},
                                      {0.2, {0, 20}, {2, 1}},
                                      {0.2, {40, 10}, {2, 1}},
                                      {0.2, {80, 0}, {2, 1}}};
  std::mt19937_64 rng(test::TestSeed(18));
  const std::vector<Eigen::Vector2d> points = Sample2d(rng, truth, 2000);
  const GmmFit fit = FitGmm2d(points, 5, GmmOptions());
  for (int j = 0; j < 5; ++j) {
    EXPECT_NEAR(fit.components[j].mean(0), truth[j].mean(0), 0.5) << j;
    EXPECT_NEAR(fit.components[j].mean(1), truth[j].mean(1), 0.5) << j;
    EXPECT_NEAR(fit.components[j].weight, 0.2, 0.03) << j;
  }
}

TEST(Gmm2dTest, StopsAtTheIterationLimitOrTheTolerance) {
  std::mt19937_64 rng(test::TestSeed(19));
  const std::vector<Eigen::Vector2d> points =
      Sample2d(rng, {{0.5, {-5, 0}, {4, 1}}, {0.5, {5, 0}, {4, 1}}}, 300);
  GmmOptions options;
  options.max_iterations = 3;
  options.tolerance = 0.0;
  const GmmFit capped = FitGmm2d(points, 2, options);
  EXPECT_EQ(capped.iterations, 3);
  EXPECT_FALSE(capped.converged);
  EXPECT_EQ(capped.log_likelihood_history.size(), 4u);

  options.max_iterations = 1000;
  options.tolerance = 1e-4;
  const GmmFit loose = FitGmm2d(points, 2, options);
  EXPECT_TRUE(loose.converged);
  const auto& h = loose.log_likelihood_history;
  EXPECT_LT(h[h.size() - 1] - h[h.size() - 2], 1e-4);
  for (size_t i = 1; i + 1 < h.size(); ++i) EXPECT_GE(h[i] - h[i - 1], 1e-4) << i;
}

// Restores the automatic kernel choice when a test that forces one ends.
struct KernelGuard {
  ~KernelGuard() { SetGmmKernel(GmmKernel::kAuto); }
};

// Bitwise equality of two fits.
void ExpectSameBits(const GmmFit& a, const GmmFit& b) {
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.converged, b.converged);
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.log_likelihood_history, b.log_likelihood_history);
  ASSERT_EQ(a.components.size(), b.components.size());
  for (size_t j = 0; j < a.components.size(); ++j) {
    EXPECT_EQ(a.components[j].weight, b.components[j].weight) << j;
    EXPECT_EQ(a.components[j].mean, b.components[j].mean) << j;
    EXPECT_EQ(a.components[j].covariance, b.components[j].covariance) << j;
  }
}

// Profile-like data: t ascending on a pixel grid, the value 0 for most samples and bumps at a
// few places (some rows of zeros only), n across the kernels' block size of 64.
void ProfileData(std::mt19937_64& rng, std::vector<double>& t, std::vector<double>& y) {
  const int n = 3 + static_cast<int>(Uniform01(rng) * 200);
  t.resize(n);
  y.assign(n, 0.0);
  const double half = 0.5 * (n - 1);
  for (int i = 0; i < n; ++i) t[i] = i - half;
  const int bumps = static_cast<int>(Uniform01(rng) * 4);
  for (int b = 0; b < bumps; ++b) {
    const int at = static_cast<int>(Uniform01(rng) * n);
    const int width = 1 + static_cast<int>(Uniform01(rng) * 4);
    const double height = Uniform01(rng) * 60;
    for (int i = at; i < std::min(n, at + width); ++i) y[i] = height * (0.5 + Uniform01(rng));
  }
}

TEST(GmmKernelTest, EveryKernelGivesTheSameBits) {
  // The kernels reorganise the loops but must perform the same operations on every number in
  // the same order (and without fused multiply-adds), so the fits agree to the last bit.
  const KernelGuard guard;
  std::vector<GmmKernel> kernels;
  for (GmmKernel kernel : {GmmKernel::kVector, GmmKernel::kVectorAvx2, GmmKernel::kVectorAvx512}) {
    if (GmmKernelSupported(kernel)) kernels.push_back(kernel);
  }
  std::mt19937_64 rng(test::TestSeed(21));
  GmmOptions options;
  const int iterations = test::TestIterations(150);
  for (int it = 0; it < iterations; ++it) {
    std::vector<Eigen::Vector2d> points;
    std::vector<double> x, w;
    if (it % 2 == 0) {
      points = RandomData(rng);
      for (const Eigen::Vector2d& p : points) {
        x.push_back(p(0));
        w.push_back(Uniform01(rng) < 0.3 ? 0.0 : std::abs(p(1)));
      }
    } else {
      ProfileData(rng, x, w);
      for (size_t i = 0; i < x.size(); ++i) points.emplace_back(x[i], w[i]);
    }
    w[0] += 1.0;  // at least one positive weight
    if (points.size() < 3) continue;
    options.tolerance = it % 3 == 0 ? 0.0 : 1e-3;
    options.max_iterations = it % 3 == 0 ? 40 : 100;
    SCOPED_TRACE(::testing::Message() << "iteration " << it << ", n " << points.size());
    SetGmmKernel(GmmKernel::kReference);
    ASSERT_EQ(ActiveGmmKernel(3), GmmKernel::kReference);
    const GmmFit ref2 = FitGmm2d(points, 3, options);
    const GmmFit ref1 = FitGmm1dWeighted(x, w, 3, options);
    for (GmmKernel kernel : kernels) {
      SCOPED_TRACE(ToString(kernel));
      SetGmmKernel(kernel);
      ASSERT_EQ(ActiveGmmKernel(3), kernel);
      ExpectSameBits(FitGmm2d(points, 3, options), ref2);
      ExpectSameBits(FitGmm1dWeighted(x, w, 3, options), ref1);
    }
  }
}

TEST(GmmKernelTest, AutomaticChoiceAndUnsupportedKernels) {
  const KernelGuard guard;
  SetGmmKernel(GmmKernel::kAuto);
  const GmmKernel chosen = ActiveGmmKernel(3);
  EXPECT_NE(chosen, GmmKernel::kAuto);
  EXPECT_NE(chosen, GmmKernel::kReference);
  EXPECT_TRUE(GmmKernelSupported(chosen));
  if (GmmKernelSupported(GmmKernel::kVectorAvx512)) {
    EXPECT_EQ(chosen, GmmKernel::kVectorAvx512);
  }
  // Only k = 3 has vector kernels.
  EXPECT_EQ(ActiveGmmKernel(2), GmmKernel::kReference);
  EXPECT_EQ(ActiveGmmKernel(5), GmmKernel::kReference);
  SetGmmKernel(GmmKernel::kVector);
  EXPECT_EQ(ActiveGmmKernel(5), GmmKernel::kReference);
  EXPECT_STREQ(ToString(GmmKernel::kVectorAvx2), "vector_avx2");
  ExpectInvalid([] { SetGmmKernel(static_cast<GmmKernel>(42)); }, {"gmm kernel", "42"});
  for (GmmKernel kernel : {GmmKernel::kVectorAvx2, GmmKernel::kVectorAvx512}) {
    if (!GmmKernelSupported(kernel)) {
      ExpectInvalid([&] { SetGmmKernel(kernel); }, {"gmm kernel", ToString(kernel)});
    }
  }
}

}  // namespace
}  // namespace dbp
