// Gaussian mixture models fitted by expectation-maximisation, used by the grasp evaluator
// (paper Sec. 2.2.2). Deterministic: the same input always gives the same fit.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace dbp {

struct GmmOptions {
  /// Maximum EM iterations (M steps), in [1, 100000]. Default 100: scikit-learn's
  /// GaussianMixture default.
  int max_iterations = 100;
  /// Stop when one iteration improves the mean log-likelihood per point by less than this,
  /// finite and >= 0 (0 = run all max_iterations unless the gain is negative).
  /// Default 1e-3: scikit-learn's GaussianMixture default (on the same quantity). Tighter values
  /// cost about 10x more iterations on DDI profiles without making the chosen grasp angle more
  /// stable: the likelihood of these profiles is flat along several directions.
  double tolerance = 1e-3;
  /// Smallest variance in any direction, in the squared units of the data, in [1e-12, 1e12].
  /// Each M step raises the eigenvalues of every covariance that fall below it to it (keeping
  /// the eigenvectors); this is the exact M step under that constraint, so the log-likelihood
  /// still never decreases. Default 1e-3: our choice (scikit-learn's reg_covar is 1e-6 for
  /// standardised data; our data are in px and mm).
  double variance_floor = 1e-3;

  /// Throws std::invalid_argument naming the field and its value.
  void Validate() const;
};

/// One fitted component; for a 1-D fit only the first coordinate of mean/covariance is used and
/// the rest is zero.
struct GaussianComponent {
  double weight = 0.0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
};

struct GmmFit {
  std::vector<GaussianComponent> components;  ///< sorted by mean(0) ascending (stable)
  /// Per point: index (into the sorted components) of the most responsible component under the
  /// final parameters; the lowest index wins a tie.
  std::vector<int> assignment;
  /// Mean log-likelihood per point (natural log) of the initial parameters and then after each
  /// iteration: iterations + 1 entries, never decreasing up to rounding.
  std::vector<double> log_likelihood_history;
  double log_likelihood = 0.0;  ///< final mean log-likelihood per point (last history entry)
  int iterations = 0;           ///< EM iterations (M steps) run, in [1, max_iterations]
  bool converged = false;       ///< the last gain was below the tolerance
};

/// Fits k components with full 2x2 covariances to 2-D points by EM (log-sum-exp E step).
/// Initialisation: with the points sorted by first coordinate (ties by second coordinate, then
/// index), component i starts at fractional rank (i + 0.5) / k * (n - 1), i.e. at the
/// (i + 0.5)/k quantile of the first coordinate, linearly interpolated (both coordinates)
/// between the two points of neighbouring rank; equal weights; every covariance is the data's
/// covariance (divided by n, floored). The rule is symmetric: mirrored data start mirrored.
/// Requires 1 <= k <= n = points.size() and finite coordinates of magnitude <= 1e30; throws
/// std::invalid_argument naming "points", "k" or the options field otherwise. Components that lose
/// all responsibility keep weight 0 and their last mean and covariance, and are still reported.
GmmFit FitGmm2d(const std::vector<Eigen::Vector2d>& points, int k, const GmmOptions& options);

/// Fits k components to 1-D samples x with non-negative weights w (a weighted histogram): the
/// EM of a mixture in which sample i counts w[i] times. Initialisation on x as above but with
/// weighted quantiles: with the positive-weight samples sorted by x (ties by index), sample j
/// sits at cumulative share (W_<j + w_j / 2) / W; component i starts at the x where that share,
/// interpolated linearly, is (i + 0.5)/k (clamped to the first and last sample); equal weights;
/// the weighted variance of x (floored). The mean log-likelihood is per unit weight,
/// sum_i w_i log p(x_i) / sum_i w_i. Zero-weight samples do not influence the fit but are
/// assigned like the others. Requires equal sizes, 1 <= k <= x.size(), finite x and w (magnitude
/// <= 1e30), w >= 0 and at least one positive weight; throws std::invalid_argument naming "x",
/// "w", "k" or the options field otherwise.
GmmFit FitGmm1dWeighted(const std::vector<double>& x, const std::vector<double>& w, int k,
                        const GmmOptions& options);

/// Implementations of the E and M steps' per-point loops. They give bit-identical fits (the same
/// operations on every number, in the same order) and differ only in speed; a test compares
/// them on random data.
enum class GmmKernel {
  kAuto,          ///< the fastest available one (default): for k = 3 the widest of kVectorAvx512,
                  ///< kVectorAvx2 and kVector that the CPU runs; for k != 3 kReference
  kReference,     ///< blocks of points, any k: vectorised across points except the M step's sums
  kVector,        ///< k = 3 only (other k use kReference): the M step's sums with one vector
                  ///< lane per component; baseline instruction set
  kVectorAvx2,    ///< kVector compiled for AVX2, without FMA (x86-64 CPUs with AVX2 only)
  kVectorAvx512,  ///< kVector compiled for AVX-512F, without FMA (x86-64 with AVX-512F only)
};
/// "auto", "reference", "vector", "vector_avx2" or "vector_avx512".
const char* ToString(GmmKernel kernel);
/// Whether `kernel` can run on this CPU and build.
bool GmmKernelSupported(GmmKernel kernel);
/// Selects the kernel of every later fit in the process (thread-safe; meant for tests and
/// benchmarks). Throws std::invalid_argument naming the kernel if it is not supported here.
void SetGmmKernel(GmmKernel kernel);
/// The kernel a fit with k components runs now (never kAuto).
GmmKernel ActiveGmmKernel(int k);

}  // namespace dbp
