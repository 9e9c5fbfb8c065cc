#include "dbp/sim/failure_memory.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace dbp::sim {
namespace {

bool Read(float d) { return std::isfinite(d) && d > 0.0f; }

void CheckDepth(const cv::Mat& depth_m, const char* what) {
  if (depth_m.type() != CV_32FC1 || depth_m.empty()) {
    throw std::invalid_argument(std::string("FailureMemory::") + what +
                                ": the depth must be a non-empty CV_32FC1 image");
  }
}

void Require(bool ok, const char* field, double value, const char* range) {
  if (ok) return;
  std::ostringstream os;
  os << "round.forget." << field << " must be in " << range << ", got " << value;
  throw std::invalid_argument(os.str());
}

}  // namespace

void ValidateAvoidRadius(double radius_m, const std::string& field) {
  if (radius_m > 0.0 && radius_m <= 1.0) return;
  std::ostringstream os;
  os << field << " must be in (0, 1] m, got " << radius_m;
  throw std::invalid_argument(os.str());
}

const char* ToString(ForgetRule rule) {
  return rule == ForgetRule::kOnSuccess ? "on-success" : "on-change";
}

ForgetRule ParseForgetRule(const std::string& text, const std::string& field) {
  if (text == "on-change") return ForgetRule::kOnChange;
  if (text == "on-success") return ForgetRule::kOnSuccess;
  throw std::invalid_argument(field + ": expected on-change or on-success, got '" + text + "'");
}

void ForgetOptions::Validate() const {
  Require(rule == ForgetRule::kOnChange || rule == ForgetRule::kOnSuccess, "rule",
          static_cast<int>(rule), "{on-change, on-success}");
  Require(radius_m > 0.0 && radius_m <= 1.0, "radius_m", radius_m, "(0, 1] m");
  Require(depth_m > 0.0 && depth_m <= 1.0, "depth_m", depth_m, "(0, 1] m");
  Require(share >= 0.0 && share < 1.0, "share", share, "[0, 1)");
}

FailureMemory::FailureMemory(bool enabled, double avoid_radius_m, const ForgetOptions& forget)
    : enabled_(enabled), avoid_radius_m_(avoid_radius_m), forget_(forget) {
  forget_.Validate();
  ValidateAvoidRadius(avoid_radius_m, "round.avoid_radius_m");
}

bool FailureMemory::Changed(const Reference& ref, const cv::Mat& depth_m) {
  if (ref.size != depth_m.size()) {
    std::ostringstream os;
    os << "FailureMemory::See: a " << depth_m.cols << " x " << depth_m.rows << " frame after a "
       << ref.size.width << " x " << ref.size.height << " one";
    throw std::invalid_argument(os.str());
  }
  moves_.clear();
  for (size_t j = 0; j < ref.pixels.size(); ++j) {
    const float before = ref.depth_m[j];
    const float now = depth_m.at<float>(ref.pixels[j]);
    if (Read(before) && Read(now)) moves_.push_back(now - before);
  }
  if (moves_.empty()) return true;  // nothing read in both frames: cannot tell
  // Take off the disc's median move (a per-frame offset or scale error of the sensor).
  const size_t mid = moves_.size() / 2;
  std::nth_element(moves_.begin(), moves_.begin() + static_cast<std::ptrdiff_t>(mid), moves_.end());
  const double median = moves_[mid];
  size_t count = 0;
  for (float m : moves_) count += std::abs(m - median) > forget_.depth_m;
  return static_cast<double>(count) > forget_.share * static_cast<double>(moves_.size());
}

void FailureMemory::See(const cv::Mat& depth_m) {
  if (!compare_) return;
  compare_ = false;
  CheckDepth(depth_m, "See");
  size_t kept = 0;
  for (size_t i = 0; i < places_.size(); ++i) {
    if (Changed(references_[i], depth_m)) {
      ++forgotten_;
      continue;
    }
    if (kept != i) {
      places_[kept] = places_[i];
      references_[kept] = std::move(references_[i]);
    }
    ++kept;
  }
  places_.resize(kept);
  references_.resize(kept);
}

void FailureMemory::Record(bool success, const Eigen::Vector3d& p_CG, const cv::Mat& depth_m,
                           const Intrinsics& k) {
  if (!enabled_) return;
  if (success) {
    if (forget_.rule == ForgetRule::kOnSuccess) {
      forgotten_ += static_cast<int>(places_.size());
      places_.clear();
    } else {
      compare_ = !places_.empty();
    }
    return;
  }
  places_.push_back({p_CG, avoid_radius_m_});
  if (forget_.rule != ForgetRule::kOnChange) return;
  CheckDepth(depth_m, "Record");
  // The disc of radius_m around the place, projected at the place's depth. A place that is not
  // in front of the camera has none (and is forgotten at the next success).
  Reference ref;
  ref.size = depth_m.size();
  if (!p_CG.allFinite() || !(p_CG.z() > 0.0)) {
    references_.push_back(std::move(ref));
    return;
  }
  const double z = p_CG.z();
  const double u0 = k.fx * p_CG.x() / z + k.cx, v0 = k.fy * p_CG.y() / z + k.cy;
  const double ru = k.fx * forget_.radius_m / z, rv = k.fy * forget_.radius_m / z;
  const int u_lo = static_cast<int>(std::max(0.0, std::ceil(u0 - ru)));
  const int u_hi = static_cast<int>(std::min(depth_m.cols - 1.0, std::floor(u0 + ru)));
  const int v_lo = static_cast<int>(std::max(0.0, std::ceil(v0 - rv)));
  const int v_hi = static_cast<int>(std::min(depth_m.rows - 1.0, std::floor(v0 + rv)));
  for (int v = v_lo; v <= v_hi; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = u_lo; u <= u_hi; ++u) {
      const double du = (u - u0) / ru, dv = (v - v0) / rv;
      if (du * du + dv * dv > 1.0) continue;
      ref.pixels.emplace_back(u, v);
      ref.depth_m.push_back(row[u]);
    }
  }
  references_.push_back(std::move(ref));
}

}  // namespace dbp::sim
