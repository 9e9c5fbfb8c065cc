#include "dbp/gmm.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>

#include "dbp/check.h"
#include "gmm_internal.h"

namespace dbp {

namespace {

constexpr double kLog2Pi = 1.8378770664093454836;  // log(2 pi)
constexpr double kMinusInf = -std::numeric_limits<double>::infinity();
// Inputs beyond this magnitude could overflow the squared distances of the E step.
// Largest coordinate, sample or weight magnitude accepted (gmm.h). The 2-D fit squares
// covariances in its determinant (magnitude^4) and sums n such terms; 1e30 keeps every
// intermediate far from overflow (1e41 did not: a 2-D fit failed its own finiteness check).
constexpr double kMaxMagnitude = 1e30;

// The k = 3 kernels are also compiled for AVX2 and AVX-512 on x86-64 (GCC and Clang); the
// helpers they call must then be inlined into them.
#if defined(__x86_64__) && defined(__GNUC__)
#define DBP_GMM_HAVE_X86_KERNELS 1
#else
#define DBP_GMM_HAVE_X86_KERNELS 0
#endif
#if defined(__GNUC__)
#define DBP_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define DBP_ALWAYS_INLINE inline
#endif

[[noreturn]] void Fail(const std::string& message) { throw std::invalid_argument(message); }

void ValidateK(int k, size_t n, const char* data_name) {
  if (k < 1) {
    std::ostringstream os;
    os << "k must be >= 1, got " << k;
    Fail(os.str());
  }
  if (static_cast<size_t>(k) > n) {
    std::ostringstream os;
    os << "k (" << k << ") must not exceed the number of " << data_name << " (" << n << ")";
    Fail(os.str());
  }
}

bool Usable(double v) { return std::isfinite(v) && std::abs(v) <= kMaxMagnitude; }

// Closest covariance (in the Gaussian likelihood sense) to the symmetric 2x2 matrix
// [[a, b], [b, c]] whose eigenvalues are all >= floor: eigenvalues below the floor are raised to
// it, eigenvectors are kept.
void FloorCovariance2d(double floor, double& a, double& b, double& c) {
  const double half_tr = 0.5 * (a + c);
  const double half_diff = 0.5 * (a - c);
  const double r = std::sqrt(half_diff * half_diff + b * b);
  const double l1 = half_tr + r, l2 = half_tr - r;
  if (l2 >= floor) return;
  if (l1 <= floor) {
    a = floor;
    b = 0.0;
    c = floor;
    return;
  }
  // Unit eigenvector of l1, from the better-conditioned of the two equivalent formulas.
  double vx, vy;
  if (a >= c) {
    vx = l1 - c;
    vy = b;
  } else {
    vx = b;
    vy = l1 - a;
  }
  const double norm = std::hypot(vx, vy);
  if (!(norm > 0.0)) {  // isotropic: cannot happen with l2 < floor < l1, kept for safety
    a = c = std::max(l1, floor);
    b = 0.0;
    return;
  }
  vx /= norm;
  vy /= norm;
  // Sigma = floor * I + (l1 - floor) v v^T.
  const double extra = l1 - floor;
  a = floor + extra * vx * vx;
  b = extra * vx * vy;
  c = floor + extra * vy * vy;
}

// Sorts the components by mean(0) (stable) and renumbers the assignment accordingly.
void SortComponents(GmmFit& fit) {
  const int k = static_cast<int>(fit.components.size());
  std::vector<int> order(k);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int i, int j) {
    return fit.components[i].mean(0) < fit.components[j].mean(0);
  });
  std::vector<int> rank(k);
  std::vector<GaussianComponent> sorted(k);
  for (int r = 0; r < k; ++r) {
    rank[order[r]] = r;
    sorted[r] = fit.components[order[r]];
  }
  fit.components = std::move(sorted);
  for (int& a : fit.assignment) a = rank[a];
}

// Accumulates, in one pass over the data, everything an EM iteration needs: the E step under the
// current parameters (log-sum-exp per point) gives the mean log-likelihood, and the M step's
// sufficient statistics are summed on the fly. The statistics are moments about each component's
// current mean (dx = x - mean), which keeps the variance formula free of cancellation.
// The arrays of the structs below share one allocation (a fit makes many small ones).
struct Stats2d {
  std::vector<double> storage;
  double *n, *sx, *sy, *sxx, *sxy, *syy;
  explicit Stats2d(int k) : storage(6 * static_cast<size_t>(k)) {
    double* p = storage.data();
    for (double** a : {&n, &sx, &sy, &sxx, &sxy, &syy}) {
      *a = p;
      p += k;
    }
  }
  Stats2d(const Stats2d&) = delete;
  Stats2d& operator=(const Stats2d&) = delete;
};

// Parameters and the per-iteration constants of the log densities.
struct Model2d {
  int k;
  std::vector<double> storage;
  double *w, *mx, *my, *sxx, *sxy, *syy;  // weight, mean, covariance
  double *lc, *ia, *ib, *ic;              // log(w) - log(2 pi) - log|S| / 2; S^-1 entries
  explicit Model2d(int k_in) : k(k_in), storage(10 * static_cast<size_t>(k_in)) {
    double* p = storage.data();
    for (double** a : {&w, &mx, &my, &sxx, &sxy, &syy, &lc, &ia, &ib, &ic}) {
      *a = p;
      p += k;
    }
  }
  Model2d(const Model2d&) = delete;
  Model2d& operator=(const Model2d&) = delete;
  void Prepare() {
    for (int j = 0; j < k; ++j) {
      if (w[j] > 0.0) {
        const double det = sxx[j] * syy[j] - sxy[j] * sxy[j];
        lc[j] = std::log(w[j]) - kLog2Pi - 0.5 * std::log(det);
        ia[j] = syy[j] / det;
        ib[j] = -sxy[j] / det;
        ic[j] = sxx[j] / det;
      } else {  // a component without weight contributes exp(-inf) = 0 everywhere
        lc[j] = kMinusInf;
        ia[j] = ib[j] = ic[j] = 0.0;
      }
    }
  }
};

// exp(x) for x <= 0 to about 2 ulp, and exactly 0 for x < -200 (such a term is < 1.4e-87 of
// the sum it joins, which includes exp(0) = 1, and flushing it keeps the M step's products clear
// of subnormal numbers). The caller passes xc = max(x, -200) as well as x: clamping in a loop of
// its own keeps both loops free of branches, so that they vectorise. x = k ln2 + r with
// |r| <= ln2 / 2; exp(r) by its Taylor polynomial of degree 12 (truncation < 2e-16) in Estrin's
// form; 2^k is assembled in the exponent bits.
DBP_ALWAYS_INLINE double ExpNonPositive(double xc, double x) {
  constexpr double kLog2e = 1.4426950408889634074;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;  // ln 2 with 32 trailing zero bits
  constexpr double kLn2Lo = 1.90821492927058770002e-10;  // ln 2 - kLn2Hi
  constexpr double kShift = 6755399441055744.0;          // 1.5 * 2^52: rounds to an integer
  const double t = xc * kLog2e + kShift;
  const double kf = t - kShift;  // k = round(xc / ln 2), in [-289, 0]
  const double r = (xc - kf * kLn2Hi) - kf * kLn2Lo;
  const double r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;
  const double c01 = 1.0 + r, c23 = 0.5 + r * (1.0 / 6.0);
  const double c45 = 1.0 / 24.0 + r * (1.0 / 120.0), c67 = 1.0 / 720.0 + r * (1.0 / 5040.0);
  const double c89 = 1.0 / 40320.0 + r * (1.0 / 362880.0);
  const double c1011 = 1.0 / 3628800.0 + r * (1.0 / 39916800.0), c12 = 1.0 / 479001600.0;
  const double p = (c01 + r2 * c23) + r4 * (c45 + r2 * c67) + r8 * ((c89 + r2 * c1011) + r4 * c12);
  int64_t t_bits, shift_bits;
  std::memcpy(&t_bits, &t, sizeof t);
  std::memcpy(&shift_bits, &kShift, sizeof kShift);
  const uint64_t scale_bits = static_cast<uint64_t>(t_bits - shift_bits + 1023) << 52;
  double scale;
  std::memcpy(&scale, &scale_bits, sizeof scale);
  const double value = p * scale;
  // Zero unless x >= -200: the sign bit of x + 200 (set also for -inf) clears every bit.
  const double below = x + 200.0;
  uint64_t below_bits, value_bits;
  std::memcpy(&below_bits, &below, sizeof below);
  std::memcpy(&value_bits, &value, sizeof value);
  value_bits &= (below_bits >> 63) - 1;
  double out;
  std::memcpy(&out, &value_bits, sizeof out);
  return out;
}

// Points are processed in blocks so that the density, maximum and exp loops run over arrays.
constexpr int kBlock = 64;

// K > 0 fixes the component count at compile time (the evaluator's k = 3); K = 0 uses k and
// takes its per-block arrays from `scratch` (k * kBlock doubles).
template <int K>
double Pass2d(const double* px, const double* py, size_t n, int k_runtime, const Model2d& m,
              Stats2d& st, std::vector<double>& scratch) {
  const int k = K > 0 ? K : k_runtime;
  double l_fixed[K > 0 ? K * kBlock : 1];
  double* l = K > 0 ? l_fixed : scratch.data();
  double top[kBlock], inv[kBlock], arg[kBlock];
  double max_sum = 0.0, log_sum = 0.0;
  for (int j = 0; j < k; ++j) {
    st.n[j] = st.sx[j] = st.sy[j] = st.sxx[j] = st.sxy[j] = st.syy[j] = 0.0;
  }
  for (size_t i0 = 0; i0 < n; i0 += kBlock) {
    const int nb = static_cast<int>(std::min<size_t>(kBlock, n - i0));
    const double* bx = px + i0;
    const double* by = py + i0;
    for (int j = 0; j < k; ++j) {
      const double ux = m.mx[j], uy = m.my[j], c = m.lc[j];
      const double a = -0.5 * m.ia[j], b = -m.ib[j], d = -0.5 * m.ic[j];
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) {
        const double dx = bx[i] - ux, dy = by[i] - uy;
        lj[i] = c + (a * dx * dx + b * dx * dy + d * dy * dy);
      }
    }
    for (int i = 0; i < nb; ++i) top[i] = l[i];
    for (int j = 1; j < k; ++j) {
      const double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) top[i] = std::max(top[i], lj[i]);
    }
    for (int j = 0; j < k; ++j) {
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) arg[i] = std::max(lj[i] - top[i], -200.0);
      for (int i = 0; i < nb; ++i) lj[i] = ExpNonPositive(arg[i], lj[i] - top[i]);
    }
    // Every sum includes exp(0) = 1 and is <= k, so the block's product stays far from overflow
    // for any k <= 2^31 and one log per block suffices.
    double prod = 1.0;
    for (int i = 0; i < nb; ++i) {
      double s = l[i];
      for (int j = 1; j < k; ++j) s += l[j * kBlock + i];
      inv[i] = 1.0 / s;
      max_sum += top[i];
      prod *= s;
      if (prod > 1e200) {
        log_sum += std::log(prod);
        prod = 1.0;
      }
    }
    log_sum += std::log(prod);
    for (int j = 0; j < k; ++j) {
      const double ux = m.mx[j], uy = m.my[j];
      const double* lj = l + j * kBlock;
      double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0, s5 = 0.0;
      for (int i = 0; i < nb; ++i) {
        const double r = lj[i] * inv[i];
        const double dx = bx[i] - ux, dy = by[i] - uy;
        const double rx = r * dx, ry = r * dy;
        s0 += r;
        s1 += rx;
        s2 += ry;
        s3 += rx * dx;
        s4 += rx * dy;
        s5 += ry * dy;
      }
      st.n[j] += s0;
      st.sx[j] += s1;
      st.sy[j] += s2;
      st.sxx[j] += s3;
      st.sxy[j] += s4;
      st.syy[j] += s5;
    }
  }
  return (max_sum + log_sum) / static_cast<double>(n);
}

// The M step from the statistics; covariances floored (see FloorCovariance2d).
void Update2d(const Stats2d& st, double n, double floor, Model2d& m) {
  for (int j = 0; j < m.k; ++j) {
    const double nj = st.n[j];
    if (!(nj > 0.0)) {  // lost all responsibility: weight 0, parameters kept
      m.w[j] = 0.0;
      continue;
    }
    const double ux = st.sx[j] / nj, uy = st.sy[j] / nj;
    double a = st.sxx[j] / nj - ux * ux;
    double b = st.sxy[j] / nj - ux * uy;
    double c = st.syy[j] / nj - uy * uy;
    FloorCovariance2d(floor, a, b, c);
    m.w[j] = nj / n;
    m.mx[j] += ux;
    m.my[j] += uy;
    m.sxx[j] = a;
    m.sxy[j] = b;
    m.syy[j] = c;
  }
  m.Prepare();
}

struct Stats1d {
  std::vector<double> storage;
  double *n, *s1, *s2;
  explicit Stats1d(int k) : storage(3 * static_cast<size_t>(k)) {
    n = storage.data();
    s1 = n + k;
    s2 = s1 + k;
  }
  Stats1d(const Stats1d&) = delete;
  Stats1d& operator=(const Stats1d&) = delete;
};

struct Model1d {
  int k;
  std::vector<double> storage;
  double *w, *mu, *var;  // weight, mean, variance
  double *lc, *iv;       // log(w) - log(2 pi) / 2 - log(var) / 2; 1 / var
  explicit Model1d(int k_in) : k(k_in), storage(5 * static_cast<size_t>(k_in)) {
    double* p = storage.data();
    for (double** a : {&w, &mu, &var, &lc, &iv}) {
      *a = p;
      p += k;
    }
  }
  Model1d(const Model1d&) = delete;
  Model1d& operator=(const Model1d&) = delete;
  void Prepare() {
    for (int j = 0; j < k; ++j) {
      if (w[j] > 0.0) {
        lc[j] = std::log(w[j]) - 0.5 * kLog2Pi - 0.5 * std::log(var[j]);
        iv[j] = 1.0 / var[j];
      } else {
        lc[j] = kMinusInf;
        iv[j] = 0.0;
      }
    }
  }
};

// As Pass2d for weighted 1-D samples. Only the positive-weight samples are passed in (the
// others carry nothing); their weights are `pw`.
template <int K>
double Pass1d(const double* x, const double* pw, size_t n, double total_w, int k_runtime,
              const Model1d& m, Stats1d& st, std::vector<double>& scratch) {
  const int k = K > 0 ? K : k_runtime;
  double l_fixed[K > 0 ? K * kBlock : 1];
  double* l = K > 0 ? l_fixed : scratch.data();
  double top[kBlock], inv[kBlock], arg[kBlock];
  double ll = 0.0;
  for (int j = 0; j < k; ++j) st.n[j] = st.s1[j] = st.s2[j] = 0.0;
  for (size_t i0 = 0; i0 < n; i0 += kBlock) {
    const int nb = static_cast<int>(std::min<size_t>(kBlock, n - i0));
    const double* bx = x + i0;
    const double* bw = pw + i0;
    for (int j = 0; j < k; ++j) {
      const double u = m.mu[j], c = m.lc[j], a = -0.5 * m.iv[j];
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) {
        const double d = bx[i] - u;
        lj[i] = c + a * d * d;
      }
    }
    for (int i = 0; i < nb; ++i) top[i] = l[i];
    for (int j = 1; j < k; ++j) {
      const double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) top[i] = std::max(top[i], lj[i]);
    }
    for (int j = 0; j < k; ++j) {
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) arg[i] = std::max(lj[i] - top[i], -200.0);
      for (int i = 0; i < nb; ++i) lj[i] = ExpNonPositive(arg[i], lj[i] - top[i]);
    }
    for (int i = 0; i < nb; ++i) {
      double s = l[i];
      for (int j = 1; j < k; ++j) s += l[j * kBlock + i];
      inv[i] = bw[i] / s;
      ll += bw[i] * (top[i] + std::log(s));
    }
    for (int j = 0; j < k; ++j) {
      const double u = m.mu[j];
      const double* lj = l + j * kBlock;
      double s0 = 0.0, s1 = 0.0, s2 = 0.0;
      for (int i = 0; i < nb; ++i) {
        const double r = lj[i] * inv[i];
        const double d = bx[i] - u;
        s0 += r;
        s1 += r * d;
        s2 += r * d * d;
      }
      st.n[j] += s0;
      st.s1[j] += s1;
      st.s2[j] += s2;
    }
  }
  return ll / total_w;
}

// The k = 3 kernels. The blocked loops above cannot vectorise the M step's sums across points
// without reordering them (and so changing the rounding); here they run across the three
// components instead: one lane of a 4-double vector per component (lane 3 idle), the points
// still added one by one in input order. Everything else is computed exactly as in Pass2d and
// Pass1d, so every lane performs the same operations in the same order and the fit is the same
// to the last bit. GCC vector extensions (also understood by Clang); without SIMD registers of
// that width the compiler splits them.
typedef double V4d __attribute__((vector_size(32)));
typedef int64_t V4i __attribute__((vector_size(32)));
typedef uint64_t V4u __attribute__((vector_size(32)));

// Pass2d<3> with the M step's sums three components wide: the exponentials of a block are
// computed as in Pass2d (vectorised across points), then each point's responsibilities are
// gathered into one vector.
DBP_ALWAYS_INLINE double Pass2dK3Body(const double* px, const double* py, size_t n,
                                      const Model2d& m, Stats2d& st) {
  constexpr int k = 3;
  double l[k * kBlock];
  double top[kBlock], inv[kBlock], arg[kBlock], sum[kBlock];
  const V4d ux = {m.mx[0], m.mx[1], m.mx[2], 0.0}, uy = {m.my[0], m.my[1], m.my[2], 0.0};
  V4d tn = {0, 0, 0, 0}, tx = tn, ty = tn, txx = tn, txy = tn, tyy = tn;
  double max_sum = 0.0, log_sum = 0.0;
  for (size_t i0 = 0; i0 < n; i0 += kBlock) {
    const int nb = static_cast<int>(std::min<size_t>(kBlock, n - i0));
    const double* bx = px + i0;
    const double* by = py + i0;
    for (int j = 0; j < k; ++j) {
      const double mx = m.mx[j], my = m.my[j], c = m.lc[j];
      const double a = -0.5 * m.ia[j], b = -m.ib[j], d = -0.5 * m.ic[j];
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) {
        const double dx = bx[i] - mx, dy = by[i] - my;
        lj[i] = c + (a * dx * dx + b * dx * dy + d * dy * dy);
      }
    }
    for (int i = 0; i < nb; ++i) top[i] = std::max(std::max(l[i], l[kBlock + i]), l[2 * kBlock + i]);
    for (int j = 0; j < k; ++j) {
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) arg[i] = std::max(lj[i] - top[i], -200.0);
      for (int i = 0; i < nb; ++i) lj[i] = ExpNonPositive(arg[i], lj[i] - top[i]);
    }
    // The sums and their reciprocals across the points (vectorised divisions), then the running
    // sum and product side by side with the M step's sums: the chains of dependent additions and
    // multiplications overlap.
    for (int i = 0; i < nb; ++i) sum[i] = l[i] + l[kBlock + i] + l[2 * kBlock + i];
    for (int i = 0; i < nb; ++i) inv[i] = 1.0 / sum[i];
    double prod = 1.0;
    V4d s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0, s3 = s0, s4 = s0, s5 = s0;
    for (int i = 0; i < nb; ++i) {
      const double s = sum[i];
      max_sum += top[i];
      prod *= s;
      if (prod > 1e200) {
        log_sum += std::log(prod);
        prod = 1.0;
      }
      const V4d e = {l[i], l[kBlock + i], l[2 * kBlock + i], 0.0};
      const V4d r = e * inv[i];
      const V4d dx = bx[i] - ux, dy = by[i] - uy;
      const V4d rx = r * dx, ry = r * dy;
      s0 += r;
      s1 += rx;
      s2 += ry;
      s3 += rx * dx;
      s4 += rx * dy;
      s5 += ry * dy;
    }
    log_sum += std::log(prod);
    tn += s0;
    tx += s1;
    ty += s2;
    txx += s3;
    txy += s4;
    tyy += s5;
  }
  for (int j = 0; j < k; ++j) {
    st.n[j] = tn[j];
    st.sx[j] = tx[j];
    st.sy[j] = ty[j];
    st.sxx[j] = txx[j];
    st.sxy[j] = txy[j];
    st.syy[j] = tyy[j];
  }
  return (max_sum + log_sum) / static_cast<double>(n);
}

// Pass1d<3> with the M step's sums three components wide, like Pass2dK3Body.
DBP_ALWAYS_INLINE double Pass1dK3Body(const double* x, const double* pw, size_t n, double total_w,
                                      const Model1d& m, Stats1d& st) {
  constexpr int k = 3;
  double l[k * kBlock];
  double top[kBlock], inv[kBlock], arg[kBlock];
  const V4d u = {m.mu[0], m.mu[1], m.mu[2], 0.0};
  V4d tn = {0, 0, 0, 0}, t1 = tn, t2 = tn;
  double ll = 0.0;
  for (size_t i0 = 0; i0 < n; i0 += kBlock) {
    const int nb = static_cast<int>(std::min<size_t>(kBlock, n - i0));
    const double* bx = x + i0;
    const double* bw = pw + i0;
    for (int j = 0; j < k; ++j) {
      const double mu = m.mu[j], c = m.lc[j], a = -0.5 * m.iv[j];
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) {
        const double d = bx[i] - mu;
        lj[i] = c + a * d * d;
      }
    }
    for (int i = 0; i < nb; ++i) top[i] = std::max(std::max(l[i], l[kBlock + i]), l[2 * kBlock + i]);
    for (int j = 0; j < k; ++j) {
      double* lj = l + j * kBlock;
      for (int i = 0; i < nb; ++i) arg[i] = std::max(lj[i] - top[i], -200.0);
      for (int i = 0; i < nb; ++i) lj[i] = ExpNonPositive(arg[i], lj[i] - top[i]);
    }
    for (int i = 0; i < nb; ++i) {
      const double s = l[i] + l[kBlock + i] + l[2 * kBlock + i];
      inv[i] = bw[i] / s;
      ll += bw[i] * (top[i] + std::log(s));
    }
    V4d s0 = {0, 0, 0, 0}, s1 = s0, s2 = s0;
    for (int i = 0; i < nb; ++i) {
      const V4d e = {l[i], l[kBlock + i], l[2 * kBlock + i], 0.0};
      const V4d r = e * inv[i];
      const V4d d = bx[i] - u;
      s0 += r;
      s1 += r * d;
      s2 += r * d * d;
    }
    tn += s0;
    t1 += s1;
    t2 += s2;
  }
  for (int j = 0; j < k; ++j) {
    st.n[j] = tn[j];
    st.s1[j] = t1[j];
    st.s2[j] = t2[j];
  }
  return ll / total_w;
}

// The kernels of k = 3, compiled for the baseline instruction set and, on x86-64, for AVX2 and
// AVX-512F. Neither target enables FMA, so every product and sum is rounded exactly as in the
// baseline code and all of them give the same bits.
double Pass2dK3(const double* px, const double* py, size_t n, const Model2d& m, Stats2d& st) {
  return Pass2dK3Body(px, py, n, m, st);
}
double Pass1dK3(const double* x, const double* pw, size_t n, double total_w, const Model1d& m,
                Stats1d& st) {
  return Pass1dK3Body(x, pw, n, total_w, m, st);
}
#if DBP_GMM_HAVE_X86_KERNELS
__attribute__((target("avx2"))) double Pass2dK3Avx2(const double* px, const double* py, size_t n,
                                                    const Model2d& m, Stats2d& st) {
  return Pass2dK3Body(px, py, n, m, st);
}
__attribute__((target("avx2"))) double Pass1dK3Avx2(const double* x, const double* pw, size_t n,
                                                    double total_w, const Model1d& m,
                                                    Stats1d& st) {
  return Pass1dK3Body(x, pw, n, total_w, m, st);
}
__attribute__((target("avx512f"))) double Pass2dK3Avx512(const double* px, const double* py,
                                                         size_t n, const Model2d& m,
                                                         Stats2d& st) {
  return Pass2dK3Body(px, py, n, m, st);
}
__attribute__((target("avx512f"))) double Pass1dK3Avx512(const double* x, const double* pw,
                                                         size_t n, double total_w,
                                                         const Model1d& m, Stats1d& st) {
  return Pass1dK3Body(x, pw, n, total_w, m, st);
}
#endif

bool CpuHas(GmmKernel kernel) {
#if DBP_GMM_HAVE_X86_KERNELS
  static const bool avx2 = __builtin_cpu_supports("avx2");
  static const bool avx512 = __builtin_cpu_supports("avx512f");
  if (kernel == GmmKernel::kVectorAvx2) return avx2;
  if (kernel == GmmKernel::kVectorAvx512) return avx512;
#endif
  return kernel == GmmKernel::kReference || kernel == GmmKernel::kVector ||
         kernel == GmmKernel::kAuto;
}

std::atomic<GmmKernel> g_kernel{GmmKernel::kAuto};

// The kernel that runs for k components.
GmmKernel KernelFor(int k) {
  if (k != 3) return GmmKernel::kReference;
  const GmmKernel chosen = g_kernel.load(std::memory_order_relaxed);
  if (chosen != GmmKernel::kAuto) return chosen;
  if (CpuHas(GmmKernel::kVectorAvx512)) return GmmKernel::kVectorAvx512;
  if (CpuHas(GmmKernel::kVectorAvx2)) return GmmKernel::kVectorAvx2;
  return GmmKernel::kVector;
}

void Update1d(const Stats1d& st, double total_w, double floor, Model1d& m) {
  for (int j = 0; j < m.k; ++j) {
    const double nj = st.n[j];
    if (!(nj > 0.0)) {
      m.w[j] = 0.0;
      continue;
    }
    const double u = st.s1[j] / nj;
    m.w[j] = nj / total_w;
    m.mu[j] += u;
    m.var[j] = std::max(st.s2[j] / nj - u * u, floor);
  }
  m.Prepare();
}

// Runs EM: history entry t is the mean log-likelihood of the parameters after t M steps.
// `pass(stats)` returns the log-likelihood of the current parameters and fills the statistics;
// `update(stats)` performs the M step.
template <typename Stats, typename PassFn, typename UpdateFn>
void RunEm(const GmmOptions& options, Stats& stats, PassFn pass, UpdateFn update, GmmFit& fit) {
  fit.log_likelihood_history.reserve(static_cast<size_t>(options.max_iterations) + 1);
  double ll = pass(stats);
  fit.log_likelihood_history.push_back(ll);
  for (int it = 0; it < options.max_iterations; ++it) {
    update(stats);
    const double next = pass(stats);
    fit.log_likelihood_history.push_back(next);
    ++fit.iterations;
    const double gain = next - ll;
    ll = next;
    if (gain < options.tolerance) {
      fit.converged = true;
      break;
    }
  }
  fit.log_likelihood = ll;
}

}  // namespace

void GmmOptions::Validate() const {
  if (max_iterations < 1 || max_iterations > 100000) {
    std::ostringstream os;
    os << "gmm.max_iterations must be in [1, 100000], got " << max_iterations;
    Fail(os.str());
  }
  if (!(tolerance >= 0.0) || !std::isfinite(tolerance)) {
    std::ostringstream os;
    os << "gmm.tolerance must be finite and >= 0, got " << tolerance;
    Fail(os.str());
  }
  if (!(variance_floor >= 1e-12 && variance_floor <= 1e12)) {
    std::ostringstream os;
    os << "gmm.variance_floor must be in [1e-12, 1e12], got " << variance_floor;
    Fail(os.str());
  }
}

const char* ToString(GmmKernel kernel) {
  switch (kernel) {
    case GmmKernel::kAuto:
      return "auto";
    case GmmKernel::kReference:
      return "reference";
    case GmmKernel::kVector:
      return "vector";
    case GmmKernel::kVectorAvx2:
      return "vector_avx2";
    case GmmKernel::kVectorAvx512:
      return "vector_avx512";
  }
  return "unknown";
}

bool GmmKernelSupported(GmmKernel kernel) { return CpuHas(kernel); }

void SetGmmKernel(GmmKernel kernel) {
  if (!GmmKernelSupported(kernel)) {
    std::ostringstream os;
    os << "gmm kernel " << ToString(kernel) << " (" << static_cast<int>(kernel)
       << ") is not available on this CPU or build";
    Fail(os.str());
  }
  g_kernel.store(kernel, std::memory_order_relaxed);
}

GmmKernel ActiveGmmKernel(int k) { return KernelFor(k); }

GmmFit FitGmm2d(const std::vector<Eigen::Vector2d>& points, int k, const GmmOptions& options) {
  std::vector<double> px(points.size()), py(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    px[i] = points[i](0);
    py[i] = points[i](1);
  }
  return internal::FitGmm2dColumns(px.data(), py.data(), points.size(), k, options);
}

namespace internal {

GmmFit FitGmm2dColumns(const double* px, const double* py, size_t n, int k,
                       const GmmOptions& options) {
  options.Validate();
  if (n == 0) Fail("points: at least one point is required, got 0");
  ValidateK(k, n, "points");
  unsigned unusable = 0;  // an integer reduction, so that the check vectorises
  for (size_t i = 0; i < n; ++i) {
    unusable |= static_cast<unsigned>(!(std::abs(px[i]) <= kMaxMagnitude)) |
                static_cast<unsigned>(!(std::abs(py[i]) <= kMaxMagnitude));
  }
  if (unusable != 0) {
    for (size_t i = 0; i < n; ++i) {
      if (!Usable(px[i]) || !Usable(py[i])) {
        std::ostringstream os;
        os << "points[" << i << "] must be finite with magnitude <= 1e30, got (" << px[i]
           << ", " << py[i] << ")";
        Fail(os.str());
      }
    }
  }
  const double floor = options.variance_floor;
  Model2d model(k);

  // Initialisation: quantile points of the first coordinate, equal weights, data covariance.
  {
    const auto point_less = [&](size_t i, size_t j) {
      if (px[i] != px[j]) return px[i] < px[j];
      if (py[i] != py[j]) return py[i] < py[j];
      return i < j;
    };
    // The order is a strict total one, so the sorted permutation is unique; profiles arrive
    // sorted by t already, and then it is the identity.
    bool sorted = true;
    for (size_t i = 1; i < n && sorted; ++i) sorted = !point_less(i, i - 1);
    std::vector<size_t> order;
    if (!sorted) {
      order.resize(n);
      std::iota(order.begin(), order.end(), size_t{0});
      std::sort(order.begin(), order.end(), point_less);
    }
    double cx = 0.0, cy = 0.0;
    for (size_t i = 0; i < n; ++i) {
      cx += px[i];
      cy += py[i];
    }
    cx /= n;
    cy /= n;
    double a = 0.0, b = 0.0, c = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const double dx = px[i] - cx, dy = py[i] - cy;
      a += dx * dx;
      b += dx * dy;
      c += dy * dy;
    }
    a /= n;
    b /= n;
    c /= n;
    FloorCovariance2d(floor, a, b, c);
    for (int j = 0; j < k; ++j) {
      // Fractional rank (j + 0.5) / k * (n - 1), interpolated between its two neighbours: the
      // rule is symmetric under mirroring the data, so a mirrored profile gets a mirrored fit.
      const double pos = (j + 0.5) / k * static_cast<double>(n - 1);
      const size_t lo = std::min(n - 1, static_cast<size_t>(std::floor(pos)));
      const size_t hi = std::min(n - 1, lo + 1);
      const double f = pos - static_cast<double>(lo);
      const size_t p = sorted ? lo : order[lo];
      const size_t q = sorted ? hi : order[hi];
      model.w[j] = 1.0 / k;
      model.mx[j] = (1.0 - f) * px[p] + f * px[q];
      model.my[j] = (1.0 - f) * py[p] + f * py[q];
      model.sxx[j] = a;
      model.sxy[j] = b;
      model.syy[j] = c;
    }
    model.Prepare();
  }

  GmmFit fit;
  Stats2d stats(k);
  std::vector<double> scratch(k == 3 ? 0 : static_cast<size_t>(k) * kBlock);
  const GmmKernel kernel = KernelFor(k);
  auto pass = [&](Stats2d& st) {
    switch (kernel) {
      case GmmKernel::kVector:
        return Pass2dK3(px, py, n, model, st);
#if DBP_GMM_HAVE_X86_KERNELS
      case GmmKernel::kVectorAvx2:
        return Pass2dK3Avx2(px, py, n, model, st);
      case GmmKernel::kVectorAvx512:
        return Pass2dK3Avx512(px, py, n, model, st);
#endif
      default:
        return k == 3 ? Pass2d<3>(px, py, n, k, model, st, scratch)
                      : Pass2d<0>(px, py, n, k, model, st, scratch);
    }
  };
  auto update = [&](const Stats2d& st) { Update2d(st, static_cast<double>(n), floor, model); };
  RunEm(options, stats, pass, update, fit);
  DBP_CHECK_MSG(std::isfinite(fit.log_likelihood), "2-D GMM log-likelihood is not finite");

  fit.components.resize(k);
  for (int j = 0; j < k; ++j) {
    GaussianComponent& g = fit.components[j];
    g.weight = model.w[j];
    g.mean = Eigen::Vector2d(model.mx[j], model.my[j]);
    g.covariance << model.sxx[j], model.sxy[j], model.sxy[j], model.syy[j];
  }
  // Hard assignment under the final parameters: the largest responsibility is the largest
  // log density (lowest index on ties).
  fit.assignment.resize(n);
  const auto log_density = [&](size_t i, int j) {
    const double dx = px[i] - model.mx[j], dy = py[i] - model.my[j];
    return model.lc[j] - 0.5 * (model.ia[j] * dx * dx + 2.0 * model.ib[j] * dx * dy +
                                model.ic[j] * dy * dy);
  };
  if (k == 3) {
    // The same comparisons as below with selects instead of branches, so that the loop
    // vectorises.
    for (size_t i = 0; i < n; ++i) {
      const double l0 = log_density(i, 0), l1 = log_density(i, 1), l2 = log_density(i, 2);
      const bool take0 = l0 > kMinusInf;
      const double b0 = take0 ? l0 : kMinusInf;
      const bool take1 = l1 > b0;
      const double b1 = take1 ? l1 : b0;
      const int best = l2 > b1 ? 2 : (take1 ? 1 : 0);
      fit.assignment[i] = best;
    }
  } else {
    for (size_t i = 0; i < n; ++i) {
      int best = 0;
      double best_l = kMinusInf;
      for (int j = 0; j < k; ++j) {
        const double l = log_density(i, j);
        if (l > best_l) {
          best_l = l;
          best = j;
        }
      }
      fit.assignment[i] = best;
    }
  }
  SortComponents(fit);
  return fit;
}

}  // namespace internal

GmmFit FitGmm1dWeighted(const std::vector<double>& x, const std::vector<double>& wt, int k,
                        const GmmOptions& options) {
  options.Validate();
  if (x.size() != wt.size()) {
    std::ostringstream os;
    os << "x and w must have equal sizes, got " << x.size() << " and " << wt.size();
    Fail(os.str());
  }
  if (x.empty()) Fail("x: at least one sample is required, got 0");
  const size_t n = x.size();
  ValidateK(k, n, "samples");
  double total_w = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (!Usable(x[i])) {
      std::ostringstream os;
      os << "x[" << i << "] must be finite with magnitude <= 1e30, got " << x[i];
      Fail(os.str());
    }
    if (!(wt[i] >= 0.0) || !Usable(wt[i])) {
      std::ostringstream os;
      os << "w[" << i << "] must be finite, >= 0 and <= 1e30, got " << wt[i];
      Fail(os.str());
    }
    total_w += wt[i];
  }
  if (!(total_w > 0.0)) Fail("w: at least one weight must be positive, all are 0");
  const double floor = options.variance_floor;
  Model1d model(k);

  // Initialisation: weighted quantiles of x, equal weights, the weighted variance of x.
  {
    std::vector<size_t> order(n);
    std::iota(order.begin(), order.end(), size_t{0});
    const auto sample_less = [&](size_t i, size_t j) {
      if (x[i] != x[j]) return x[i] < x[j];
      return i < j;
    };
    if (!std::is_sorted(order.begin(), order.end(), sample_less)) {
      std::sort(order.begin(), order.end(), sample_less);
    }
    double mean = 0.0;
    for (size_t i = 0; i < n; ++i) mean += wt[i] * x[i];
    mean /= total_w;
    double v = 0.0;
    for (size_t i = 0; i < n; ++i) v += wt[i] * (x[i] - mean) * (x[i] - mean);
    v = std::max(v / total_w, floor);
    // Weighted quantiles with each positive-weight sample placed at the middle of its share of
    // the cumulative weight, interpolated linearly in between: symmetric under mirroring x.
    std::vector<double> xs, mid;
    xs.reserve(n);
    mid.reserve(n);
    double cum = 0.0;
    for (size_t i : order) {
      if (!(wt[i] > 0.0)) continue;
      xs.push_back(x[i]);
      mid.push_back((cum + 0.5 * wt[i]) / total_w);
      cum += wt[i];
    }
    size_t at = 0;
    for (int j = 0; j < k; ++j) {
      const double q = (j + 0.5) / k;
      double m;
      if (q <= mid.front()) {
        m = xs.front();
      } else if (q >= mid.back()) {
        m = xs.back();
      } else {
        while (mid[at + 1] < q) ++at;
        const double f = (q - mid[at]) / (mid[at + 1] - mid[at]);
        m = (1.0 - f) * xs[at] + f * xs[at + 1];
      }
      model.w[j] = 1.0 / k;
      model.mu[j] = m;
      model.var[j] = v;
    }
    model.Prepare();
  }

  GmmFit fit;
  Stats1d stats(k);
  std::vector<double> px, pw;  // the positive-weight samples
  px.reserve(n);
  pw.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (wt[i] > 0.0) {
      px.push_back(x[i]);
      pw.push_back(wt[i]);
    }
  }
  std::vector<double> scratch(k == 3 ? 0 : static_cast<size_t>(k) * kBlock);
  const GmmKernel kernel = KernelFor(k);
  auto pass = [&](Stats1d& st) {
    switch (kernel) {
      case GmmKernel::kVector:
        return Pass1dK3(px.data(), pw.data(), px.size(), total_w, model, st);
#if DBP_GMM_HAVE_X86_KERNELS
      case GmmKernel::kVectorAvx2:
        return Pass1dK3Avx2(px.data(), pw.data(), px.size(), total_w, model, st);
      case GmmKernel::kVectorAvx512:
        return Pass1dK3Avx512(px.data(), pw.data(), px.size(), total_w, model, st);
#endif
      default:
        return k == 3 ? Pass1d<3>(px.data(), pw.data(), px.size(), total_w, k, model, st, scratch)
                      : Pass1d<0>(px.data(), pw.data(), px.size(), total_w, k, model, st, scratch);
    }
  };
  auto update = [&](const Stats1d& st) { Update1d(st, total_w, floor, model); };
  RunEm(options, stats, pass, update, fit);
  DBP_CHECK_MSG(std::isfinite(fit.log_likelihood), "1-D GMM log-likelihood is not finite");

  fit.components.resize(k);
  for (int j = 0; j < k; ++j) {
    GaussianComponent& g = fit.components[j];
    g.weight = model.w[j];
    g.mean = Eigen::Vector2d(model.mu[j], 0.0);
    g.covariance = Eigen::Matrix2d::Zero();
    g.covariance(0, 0) = model.var[j];
  }
  fit.assignment.resize(n);
  for (size_t i = 0; i < n; ++i) {
    int best = 0;
    double best_l = kMinusInf;
    for (int j = 0; j < k; ++j) {
      const double d = x[i] - model.mu[j];
      const double l = model.lc[j] - 0.5 * model.iv[j] * d * d;
      if (l > best_l) {
        best_l = l;
        best = j;
      }
    }
    fit.assignment[i] = best;
  }
  SortComponents(fit);
  return fit;
}

}  // namespace dbp
