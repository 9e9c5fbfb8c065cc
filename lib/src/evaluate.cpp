#include "dbp/evaluate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "dbp/check.h"
#include "gmm_internal.h"

namespace dbp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Profiles longer than this many samples are refused (the image clips them anyway).
constexpr double kMaxProfileSamples = 1e12;

[[noreturn]] void Fail(const std::string& message) { throw std::invalid_argument(message); }

template <typename T>
std::string Describe(const char* field, const char* rule, T value) {
  std::ostringstream os;
  os << field << " must be " << rule << ", got " << value;
  return os.str();
}

void ValidateDdiImage(const cv::Mat& ddi_m) {
  if (ddi_m.empty()) Fail("ddi: image is empty");
  if (ddi_m.type() != CV_32FC1) {
    std::ostringstream os;
    os << "ddi: expected a CV_32FC1 image, got type " << ddi_m.type() << " with "
       << ddi_m.channels() << " channel(s)";
    Fail(os.str());
  }
}

// cos and sin of an angle in degrees, exact at multiples of 90 degrees so that axis-aligned
// profiles stay on one row or column.
void CosSinDeg(double angle_deg, double& c, double& s) {
  const double q = angle_deg / 90.0;
  if (q == std::floor(q) && std::abs(q) < 1e15) {
    const long long quadrant = static_cast<long long>(q) % 4;
    static const double kCos[4] = {1.0, 0.0, -1.0, 0.0};
    static const double kSin[4] = {0.0, 1.0, 0.0, -1.0};
    const int i = static_cast<int>((quadrant + 4) % 4);
    c = kCos[i];
    s = kSin[i];
    return;
  }
  const double a = angle_deg * (CV_PI / 180.0);
  c = std::cos(a);
  s = std::sin(a);
}

// Narrows [t_lo, t_hi] to the t for which p + t * dir rounds to a pixel index in [0, size).
void ClipAxis(double p, double dir, int size, double& t_lo, double& t_hi) {
  const double lo = -0.5, hi = size - 0.5;
  if (dir == 0.0) {
    if (!(p >= lo && p < hi)) t_hi = -kInf;
    return;
  }
  double a = (lo - p) / dir, b = (hi - p) / dir;
  if (a > b) std::swap(a, b);
  t_lo = std::max(t_lo, a);
  t_hi = std::min(t_hi, b);
}

// std::floor without the library call (the baseline instruction set has no rounding
// instruction): equal to it for every input, except that it gives +0 for -0, which the callers
// compare with 0 and convert to int alike.
inline double Floor(double x) {
  if (!(std::abs(x) < 4503599627370496.0)) return x;  // 2^52: already an integer, or inf / NaN
  const double truncated = static_cast<double>(static_cast<long long>(x));
  return truncated > x ? truncated - 1.0 : truncated;
}

double MaxOf3(const double v[3]) { return std::max(v[0], std::max(v[1], v[2])); }

// Fills p, h and x from the hard assignment of the samples. Each sample counts 1 in points mode
// and its DDI value when `weighted`.
void ComponentTerms(const Profile& profile, const GmmFit& fit, bool weighted, CostTerms& terms) {
  DBP_CHECK(fit.components.size() == 3);
  const size_t n = profile.t_px.size();
  double mass[3] = {0, 0, 0}, t_sum[3] = {0, 0, 0}, total = 0.0;
  double h[3] = {0, 0, 0};
  // Every component's sums take every sample, +0 where it is not the sample's component: that
  // leaves them unchanged (they are never -0, and h >= 0), and the sums of neighbouring samples,
  // which mostly share a component, do not wait for each other through memory.
  for (size_t i = 0; i < n; ++i) {
    const int a = fit.assignment[i];
    DBP_CHECK(a >= 0 && a < 3);
    const double m = weighted ? profile.ddi_m[i] : 1.0;
    const double mt = m * profile.t_px[i];
    const double d = profile.ddi_m[i];
    for (int j = 0; j < 3; ++j) {
      const bool mine = a == j;
      mass[j] += mine ? m : 0.0;
      t_sum[j] += mine ? mt : 0.0;
      h[j] = std::max(h[j], mine ? d : 0.0);
    }
    total += m;
  }
  DBP_CHECK(total > 0.0);
  for (int j = 0; j < 3; ++j) {
    terms.p[j] = mass[j] / total;
    terms.h[j] = h[j];
    // A component without (weighted) samples sits at its fitted mean.
    terms.x[j] = mass[j] > 0.0 ? t_sum[j] / mass[j] : fit.components[j].mean(0);
  }
}

}  // namespace

const char* ToString(GmmMode mode) {
  switch (mode) {
    case GmmMode::kPoints2d:
      return "points2d";
    case GmmMode::kWeighted1d:
      return "weighted1d";
  }
  return "unknown";
}

GmmMode ParseGmmMode(const std::string& text, const std::string& field) {
  if (text == "points2d") return GmmMode::kPoints2d;
  if (text == "weighted1d") return GmmMode::kWeighted1d;
  Fail(field + " must be \"points2d\" or \"weighted1d\", got \"" + text + "\"");
}

void EvaluatorOptions::Validate() const {
  if (!(max_opening_m > 0.0 && max_opening_m <= 1.0)) {
    Fail(Describe("evaluator.max_opening_m", "in (0, 1] m", max_opening_m));
  }
  if (!(c_px > 0.0 && c_px <= 1e5)) Fail(Describe("evaluator.c_px", "in (0, 1e5] px", c_px));
  if (!(c_fraction == 0.0 || (c_fraction > 0.0 && c_fraction <= 1.0))) {
    Fail(Describe("evaluator.c_fraction", "0 (off) or in (0, 1]", c_fraction));
  }
  if (!(sample_step_px > 0.0 && sample_step_px <= 10.0)) {
    Fail(Describe("evaluator.sample_step_px", "in (0, 10] px", sample_step_px));
  }
  if (gmm_mode != GmmMode::kPoints2d && gmm_mode != GmmMode::kWeighted1d) {
    Fail(Describe("evaluator.gmm_mode", "points2d or weighted1d", static_cast<int>(gmm_mode)));
  }
  try {
    gmm.Validate();
  } catch (const std::invalid_argument& e) {
    Fail(std::string("evaluator.") + e.what());
  }
}

Profile SampleProfile(const cv::Mat& ddi_m, cv::Point2d center_px, double angle_deg,
                      double length_px, double step_px) {
  ValidateDdiImage(ddi_m);
  if (!std::isfinite(center_px.x) || !std::isfinite(center_px.y)) {
    std::ostringstream os;
    os << "center_px must be finite, got (" << center_px.x << ", " << center_px.y << ")";
    Fail(os.str());
  }
  if (!std::isfinite(angle_deg)) Fail(Describe("angle_deg", "finite", angle_deg));
  if (!(length_px >= 0.0) || !std::isfinite(length_px)) {
    Fail(Describe("length_px", "finite and >= 0", length_px));
  }
  if (!(step_px > 0.0) || !std::isfinite(step_px)) {
    Fail(Describe("step_px", "finite and > 0", step_px));
  }
  const double steps = std::floor(length_px / step_px + 1e-9);
  if (steps + 1.0 > kMaxProfileSamples) {
    std::ostringstream os;
    os << "length_px / step_px must give at most 1e12 samples, got length_px " << length_px
       << " and step_px " << step_px;
    Fail(os.str());
  }
  const long long count = static_cast<long long>(steps) + 1;
  const double half = 0.5 * static_cast<double>(count - 1);  // t_k = (k - half) * step

  double c, s;
  CosSinDeg(angle_deg, c, s);
  // Only the part of the segment over the image is walked; the exact test below decides.
  double t_lo = -kInf, t_hi = kInf;
  ClipAxis(center_px.x, c, ddi_m.cols, t_lo, t_hi);
  ClipAxis(center_px.y, s, ddi_m.rows, t_lo, t_hi);
  Profile profile;
  if (!(t_lo <= t_hi)) return profile;
  const double k_lo = std::max(0.0, std::floor(t_lo / step_px + half) - 1.0);
  const double k_hi =
      std::min(static_cast<double>(count - 1), std::ceil(t_hi / step_px + half) + 1.0);
  if (k_lo > k_hi) return profile;
  const size_t capacity = static_cast<size_t>(k_hi - k_lo) + 1;
  profile.t_px.resize(capacity);
  profile.ddi_m.resize(capacity);
  size_t kept = 0;
  for (long long k = static_cast<long long>(k_lo); k <= static_cast<long long>(k_hi); ++k) {
    const double t = (static_cast<double>(k) - half) * step_px;
    const double u = Floor(center_px.x + t * c + 0.5);
    const double v = Floor(center_px.y + t * s + 0.5);
    if (u < 0.0 || v < 0.0 || u >= ddi_m.cols || v >= ddi_m.rows) continue;
    profile.t_px[kept] = t;
    profile.ddi_m[kept] = ddi_m.at<float>(static_cast<int>(v), static_cast<int>(u));
    ++kept;
  }
  profile.t_px.resize(kept);
  profile.ddi_m.resize(kept);
  return profile;
}

double WidthIndex(double x_d_px, double c_px, double x_l_px) {
  if (!(c_px > 0.0) || !std::isfinite(c_px)) Fail(Describe("c_px", "finite and > 0", c_px));
  if (std::isnan(x_l_px)) Fail(Describe("x_l_px", "a number", x_l_px));
  if (!(x_d_px > 0.0) || !(x_d_px <= x_l_px)) return kInf;  // also NaN x_d
  if (x_d_px < c_px) return 1.0 - std::log(x_d_px / c_px);
  if (x_d_px == c_px) return 1.0;
  return std::exp2(x_d_px / c_px) - 1.0;
}

CostTerms EvaluateProfile(const Profile& profile, double x_l_px, const EvaluatorOptions& options) {
  options.Validate();
  if (!(x_l_px > 0.0) || !std::isfinite(x_l_px)) {
    Fail(Describe("x_l_px", "finite and > 0", x_l_px));
  }
  if (profile.t_px.size() != profile.ddi_m.size()) {
    std::ostringstream os;
    os << "profile: t_px and ddi_m must have equal sizes, got " << profile.t_px.size() << " and "
       << profile.ddi_m.size();
    Fail(os.str());
  }
  const size_t n = profile.t_px.size();
  double total_ddi = 0.0;
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(profile.t_px[i])) {
      std::ostringstream os;
      os << "profile.t_px[" << i << "] must be finite, got " << profile.t_px[i];
      Fail(os.str());
    }
    if (!(profile.ddi_m[i] >= 0.0) || !std::isfinite(profile.ddi_m[i])) {
      std::ostringstream os;
      os << "profile.ddi_m[" << i << "] must be finite and >= 0, got " << profile.ddi_m[i];
      Fail(os.str());
    }
    total_ddi += profile.ddi_m[i];
  }

  CostTerms terms;
  terms.num_samples = static_cast<int>(n);
  if (n < 3) return terms;

  GmmFit fit;
  if (options.gmm_mode == GmmMode::kPoints2d) {
    // The points (t, DDI in mm) as two columns; t is the profile's own array.
    std::vector<double> ddi_mm(n);
    for (size_t i = 0; i < n; ++i) ddi_mm[i] = profile.ddi_m[i] * 1e3;
    fit = internal::FitGmm2dColumns(profile.t_px.data(), ddi_mm.data(), n, 3, options.gmm);
  } else {
    if (!(total_ddi > 0.0)) return terms;  // nothing to weigh: no depth step on the line
    fit = FitGmm1dWeighted(profile.t_px, profile.ddi_m, 3, options.gmm);
  }
  terms.gmm_iterations = fit.iterations;
  terms.gmm_converged = fit.converged;
  ComponentTerms(profile, fit, options.gmm_mode == GmmMode::kWeighted1d, terms);

  terms.d_p = std::abs(terms.p[0] - terms.p[2]) / MaxOf3(terms.p);
  const double h_max = MaxOf3(terms.h);
  terms.d_h = h_max > 0.0 ? std::abs(terms.h[1] - std::min(terms.h[0], terms.h[2])) / h_max : 0.0;
  terms.x_d = terms.x[2] - terms.x[0];
  const double c_px = options.c_fraction > 0.0 ? options.c_fraction * x_l_px : options.c_px;
  terms.w_c = WidthIndex(terms.x_d, c_px, x_l_px);
  // e = d_p w_c / d_h, written so that 0 * inf never yields NaN.
  if (!(terms.d_h > 0.0) || std::isinf(terms.w_c)) {
    terms.e = kInf;
  } else {
    terms.e = terms.d_p * terms.w_c / terms.d_h;
  }
  DBP_CHECK(!std::isnan(terms.e));
  return terms;
}

std::vector<ScoredCandidate> EvaluateCandidates(const cv::Mat& ddi_m,
                                                const std::vector<Region>& regions,
                                                const std::vector<Candidate>& candidates, double fx,
                                                const EvaluatorOptions& options) {
  ValidateDdiImage(ddi_m);
  options.Validate();
  if (!(fx > 0.0) || !std::isfinite(fx)) Fail(Describe("fx", "finite and > 0", fx));
  std::vector<ScoredCandidate> scored;
  scored.reserve(candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    const Candidate& c = candidates[i];
    if (c.region_index < 0 || static_cast<size_t>(c.region_index) >= regions.size()) {
      std::ostringstream os;
      os << "candidates[" << i << "].region_index must be in [0, " << regions.size() << "), got "
         << c.region_index;
      Fail(os.str());
    }
    const Region& region = regions[c.region_index];
    if (!(region.median_depth_m > 0.0) || !std::isfinite(region.median_depth_m)) {
      std::ostringstream os;
      os << "regions[" << c.region_index << "].median_depth_m must be finite and > 0, got "
         << region.median_depth_m;
      Fail(os.str());
    }
    ScoredCandidate sc;
    sc.candidate = c;
    sc.x_l_px = fx * options.max_opening_m / region.median_depth_m;
    const Profile profile =
        SampleProfile(ddi_m, c.center_px, c.angle_deg, sc.x_l_px, options.sample_step_px);
    sc.terms = EvaluateProfile(profile, sc.x_l_px, options);
    scored.push_back(std::move(sc));
  }
  return scored;
}

namespace {

// NaN never occurs in the cost terms; mapping it to +inf keeps the order strict weak regardless.
double OrderKey(double v) { return std::isnan(v) ? kInf : v; }

double CostWithoutDp(const CostTerms& t) {
  if (!(t.d_h > 0.0)) return kInf;
  return OrderKey(t.w_c / t.d_h);
}

const Region& RegionOf(const ScoredCandidate& s, const std::vector<Region>& regions,
                       const char* which) {
  const int r = s.candidate.region_index;
  if (r < 0 || static_cast<size_t>(r) >= regions.size()) {
    std::ostringstream os;
    os << which << ".candidate.region_index must be in [0, " << regions.size() << "), got " << r;
    Fail(os.str());
  }
  return regions[r];
}

}  // namespace

bool BetterCandidate(const ScoredCandidate& a, const ScoredCandidate& b,
                     const std::vector<Region>& regions) {
  const Region& ra = RegionOf(a, regions, "a");
  const Region& rb = RegionOf(b, regions, "b");
  const double ea = OrderKey(a.terms.e), eb = OrderKey(b.terms.e);
  if (ea != eb) return ea < eb;
  const double ca = CostWithoutDp(a.terms), cb = CostWithoutDp(b.terms);
  if (ca != cb) return ca < cb;
  const double da = OrderKey(ra.median_depth_m), db = OrderKey(rb.median_depth_m);
  if (da != db) return da < db;
  if (a.candidate.cluster_id != b.candidate.cluster_id) {
    return a.candidate.cluster_id < b.candidate.cluster_id;
  }
  return a.candidate.angle_index < b.candidate.angle_index;
}

}  // namespace dbp
