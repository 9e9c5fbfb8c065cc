// The properties the fuzz targets check, shared by the libFuzzer programs in tests/fuzz/ and by
// the replay tests in tests/lib/robustness_test.cpp (which run every seed and regression input
// of fixtures/fuzz/ through the same checks in the default test suite, with any compiler).
//
// Each Check*() function takes arbitrary bytes, feeds them to one parser or to the planner, and
// returns normally when the code behaved as documented: either it refused the input with the
// documented exception type and a message that names the file or field, or it accepted it and
// the result satisfies the documented postconditions. Anything else (a crash, an undocumented
// exception type, a message without the file name, a result that breaks a postcondition) throws
// Finding or lets the unexpected exception escape; the fuzz drivers turn that into an abort.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/json.h"
#include "dbp/overlay.h"
#include "dbp/planner.h"

namespace dbp::fuzz {

/// A violated property: a bug in the code under test (or in the property).
class Finding : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

#define DBP_FUZZ_REQUIRE(cond, what)                                                        \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      std::ostringstream dbp_fuzz_os_;                                                      \
      dbp_fuzz_os_ << __FILE__ << ":" << __LINE__ << ": property failed: " << #cond << ": " \
                   << what;                                                                 \
      throw ::dbp::fuzz::Finding(dbp_fuzz_os_.str());                                       \
    }                                                                                       \
  } while (0)

inline bool StartsWith(const std::string& text, const std::string& prefix) {
  return text.size() >= prefix.size() && text.compare(0, prefix.size(), prefix) == 0;
}

/// A file that each check rewrites with its input, unique to the process and the tag. The loaders
/// only take paths, so the bytes go through the file system (a tmpfs keeps this cheap).
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& tag)
      : path_((std::filesystem::temp_directory_path() /
               ("dbp-fuzz-" + std::to_string(::getpid()) + "-" + tag))
                  .string()) {}
  ~ScratchFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  const std::string& Write(const std::string& bytes) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(path_ + ": cannot write the scratch file");
    return path_;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// Runs `load`; an IoError must start with "<path>: " (the loaders' documented form). Returns
/// whether the loader accepted the input.
template <typename Load>
bool AcceptedByLoader(const std::string& path, Load&& load) {
  try {
    load();
    return true;
  } catch (const IoError& e) {
    DBP_FUZZ_REQUIRE(StartsWith(e.what(), path + ": "),
                     "IoError message does not start with the path: " << e.what());
    return false;
  }
}

/// A loaded depth image: non-empty CV_32FC1 within the size limit. When `finite_non_negative`
/// (16-bit sources), every value is finite and >= 0.
inline void RequireDepthImage(const cv::Mat& depth_m, bool finite_non_negative,
                              const std::string& what) {
  DBP_FUZZ_REQUIRE(!depth_m.empty(), what << ": empty image returned");
  DBP_FUZZ_REQUIRE(depth_m.type() == CV_32FC1,
                   what << ": type " << cv::typeToString(depth_m.type()));
  DBP_FUZZ_REQUIRE(
      depth_m.dims == 2 && depth_m.rows <= kMaxImageSide && depth_m.cols <= kMaxImageSide,
      what << ": size " << depth_m.cols << "x" << depth_m.rows);
  if (finite_non_negative) {
    for (int v = 0; v < depth_m.rows; ++v) {
      const float* row = depth_m.ptr<float>(v);
      for (int u = 0; u < depth_m.cols; ++u) {
        DBP_FUZZ_REQUIRE(std::isfinite(row[u]) && row[u] >= 0.0f,
                         what << ": value " << row[u] << " at (" << u << ", " << v << ")");
      }
    }
  }
}

// ------------------------------------------------------------------------------------ loaders

/// 16-bit PNG depth, the PNG mask and the magic-byte dispatcher on the same bytes.
inline void CheckPngBytes(const std::string& bytes, const ScratchFile& file) {
  const std::string& path = file.Write(bytes);
  cv::Mat png;
  const bool png_ok = AcceptedByLoader(path, [&] { png = LoadDepthPng(path, 0.001); });
  if (png_ok) {
    RequireDepthImage(png, true, "LoadDepthPng");
    cv::Mat dispatched;
    DBP_FUZZ_REQUIRE(AcceptedByLoader(path, [&] { dispatched = LoadDepth(path, 0.001); }),
                     "LoadDepthPng accepted a file LoadDepth refused");
    DBP_FUZZ_REQUIRE(
        dispatched.size() == png.size() && cv::norm(dispatched, png, cv::NORM_INF) == 0,
        "LoadDepth and LoadDepthPng disagree");
  }
  cv::Mat mask;
  if (AcceptedByLoader(path, [&] { mask = LoadMask(path); })) {
    DBP_FUZZ_REQUIRE(!mask.empty() && mask.type() == CV_8UC1,
                     "LoadMask returned " << cv::typeToString(mask.type()));
    DBP_FUZZ_REQUIRE(mask.rows <= kMaxImageSide && mask.cols <= kMaxImageSide, "mask too large");
    for (int v = 0; v < mask.rows; ++v) {
      for (int u = 0; u < mask.cols; ++u) {
        const uint8_t m = mask.at<uint8_t>(v, u);
        DBP_FUZZ_REQUIRE(m == 0 || m == 255, "mask value " << int(m));
      }
    }
  }
}

/// NPY depth through LoadDepthNpy and the dispatcher.
inline void CheckNpyBytes(const std::string& bytes, const ScratchFile& file) {
  const std::string& path = file.Write(bytes);
  cv::Mat npy;
  if (!AcceptedByLoader(path, [&] { npy = LoadDepthNpy(path, 0.001); })) return;
  RequireDepthImage(npy, false, "LoadDepthNpy");
  cv::Mat dispatched;
  DBP_FUZZ_REQUIRE(AcceptedByLoader(path, [&] { dispatched = LoadDepth(path, 0.001); }),
                   "LoadDepthNpy accepted a file LoadDepth refused");
  DBP_FUZZ_REQUIRE(dispatched.size() == npy.size() && dispatched.type() == npy.type(),
                   "LoadDepth and LoadDepthNpy disagree on the size");
  for (int v = 0; v < npy.rows; ++v) {
    // Bitwise: NaN payloads must survive as they are.
    DBP_FUZZ_REQUIRE(std::memcmp(dispatched.ptr(v), npy.ptr(v), npy.cols * sizeof(float)) == 0,
                     "LoadDepth and LoadDepthNpy disagree in row " << v);
  }
}

/// Intrinsics from a K text or JSON; an accepted file must pass Validate and round-trip through
/// SaveIntrinsicsJson.
inline void CheckIntrinsicsBytes(const std::string& bytes, const ScratchFile& file,
                                 const ScratchFile& copy) {
  const std::string& path = file.Write(bytes);
  Intrinsics k;
  if (!AcceptedByLoader(path, [&] { k = LoadIntrinsics(path); })) return;
  try {
    k.Validate();
  } catch (const std::invalid_argument& e) {
    DBP_FUZZ_REQUIRE(false, "accepted intrinsics fail Validate: " << e.what());
  }
  DBP_FUZZ_REQUIRE(
      k.width >= 0 && k.width <= kMaxImageSide && k.height >= 0 && k.height <= kMaxImageSide,
      "image size " << k.width << "x" << k.height);
  SaveIntrinsicsJson(copy.path(), k);
  const Intrinsics back = LoadIntrinsics(copy.path());
  DBP_FUZZ_REQUIRE(back.fx == k.fx && back.fy == k.fy && back.cx == k.cx && back.cy == k.cy &&
                       back.width == k.width && back.height == k.height,
                   "intrinsics do not round-trip through JSON");
}

/// YAML planner options: refused with std::invalid_argument starting with the source name, or
/// valid options that ToYaml writes and ParsePlannerConfig reads back to the same text.
inline void CheckConfigBytes(const std::string& bytes) {
  const std::string source = "fuzz.yaml";
  PlannerOptions options;
  try {
    options = ParsePlannerConfig(bytes, source);
  } catch (const std::invalid_argument& e) {
    DBP_FUZZ_REQUIRE(StartsWith(e.what(), source + ":"),
                     "message does not start with the source: " << e.what());
    return;
  }
  try {
    options.Validate();
  } catch (const std::invalid_argument& e) {
    DBP_FUZZ_REQUIRE(false, "accepted options fail Validate: " << e.what());
  }
  const std::string yaml = ToYaml(options);
  const std::string again = ToYaml(ParsePlannerConfig(yaml, "round-trip"));
  DBP_FUZZ_REQUIRE(yaml == again, "ToYaml does not round-trip:\n" << yaml << "---\n" << again);
}

/// The JSON plan-result reader: refused with std::invalid_argument, or a result that ToJson
/// writes and PlanResultFromJson reads back to the same document.
inline void CheckPlanJsonBytes(const std::string& bytes) {
  // nlohmann::json's parser and destructor do not recurse, so any nesting may reach the reader.
  const nlohmann::json doc = nlohmann::json::parse(bytes, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return;
  PlanResult result;
  try {
    result = PlanResultFromJson(doc);
  } catch (const std::invalid_argument& e) {
    DBP_FUZZ_REQUIRE(std::strlen(e.what()) > 0, "empty message");
    return;
  }
  const nlohmann::json written = ToJson(result, Method::kDbp);
  const PlanResult back = PlanResultFromJson(written);
  DBP_FUZZ_REQUIRE(ToJson(back, Method::kDbp) == written, "the JSON form does not round-trip");
  DBP_FUZZ_REQUIRE(back.grasps.size() == result.grasps.size(), "grasp count changed");
  for (const Grasp& g : result.grasps) {
    DBP_FUZZ_REQUIRE(g.p_CG.allFinite() && g.R_CG.allFinite() && std::isfinite(g.width_m) &&
                         std::isfinite(g.reach_depth_m) && std::isfinite(g.angle_deg),
                     "a required field read back non-finite");
  }
}

// ------------------------------------------------------------------------------------ planner

/// Bytes read one at a time; past the end every read gives 0.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  uint8_t Byte() { return pos_ < size_ ? data_[pos_++] : 0; }
  float Float() {
    uint32_t bits = 0;
    for (int i = 0; i < 4; ++i) bits |= uint32_t{Byte()} << (8 * i);
    float f;
    std::memcpy(&f, &bits, sizeof(f));
    return f;
  }
  bool Exhausted() const { return pos_ >= size_; }

 private:
  const uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

/// Largest side of a fuzzed depth image [px]: small enough for thousands of plans per second.
constexpr int kMaxPlanSide = 48;

/// One planner call decoded from bytes.
struct PlanCase {
  PlanInput input;
  PlannerOptions options;
  /// Empty: every argument is valid by the documented contracts, so Plan must return a result.
  /// Otherwise one argument was made invalid on purpose and Plan must throw
  /// std::invalid_argument whose message contains this text (the field's name).
  std::string broken_field;
};

/// A depth value from one byte: special values (no reading, extremes) and a 0.3-0.8 m range.
inline float DepthFromByte(uint8_t b) {
  switch (b) {
    case 0:
      return 0.0f;
    case 1:
      return std::numeric_limits<float>::quiet_NaN();
    case 2:
      return std::numeric_limits<float>::infinity();
    case 3:
      return -std::numeric_limits<float>::infinity();
    case 4:
      return -0.5f;
    case 5:
      return std::numeric_limits<float>::denorm_min();
    case 6:
      return std::numeric_limits<float>::min();
    case 7:
      return std::numeric_limits<float>::max();
    case 8:
      return 1e-6f;
    case 9:
      return 1e6f;
    default:
      return 0.3f + 0.002f * static_cast<float>(b - 10);
  }
}

/// Decodes a small depth image, intrinsics, workspace, background and valid planner options;
/// with bit 6 of the flags, one of them is then made invalid (broken_field says which).
inline PlanCase DecodePlanCase(const uint8_t* data, std::size_t size) {
  ByteReader r(data, size);
  PlanCase c;
  const int width = 1 + r.Byte() % kMaxPlanSide;
  const int height = 1 + r.Byte() % kMaxPlanSide;
  const uint8_t flags = r.Byte();
  const uint8_t opt[8] = {r.Byte(), r.Byte(), r.Byte(), r.Byte(),
                          r.Byte(), r.Byte(), r.Byte(), r.Byte()};

  PlannerOptions& o = c.options;
  o.method = (flags & 3) == 1 ? Method::kPca : (flags & 3) == 2 ? Method::kRandom : Method::kDbp;
  o.seed = opt[7];
  o.filter.keep_fraction = (1.0 + opt[0]) / 256.0;
  o.filter.background_tolerance_m = 0.001 + 0.001 * (opt[7] % 20);
  o.dbscan.eps_px = 0.5 + 0.25 * (opt[1] % 64);
  o.dbscan.min_samples = 1 + (opt[1] >> 6) * 3 + opt[2] % 3;
  o.candidates.num_angles = 1 + opt[2] % 36;
  o.ddi.window = 3 + 2 * (opt[3] % 4);
  o.evaluator.gmm_mode = (opt[3] & 4) ? GmmMode::kWeighted1d : GmmMode::kPoints2d;
  o.evaluator.c_px = 1.0 + 2.0 * opt[4];
  o.evaluator.max_opening_m = 0.02 + 0.005 * (opt[5] % 40);
  o.evaluator.sample_step_px = 0.25 * (1 + (opt[5] >> 6));
  o.evaluator.gmm.max_iterations = 1 + opt[6] % 60;
  o.grasps_per_cluster = 1 + (opt[3] >> 3) % 3;
  o.modifier.max_opening_m = 0.02 + 0.005 * (opt[4] % 30);
  o.modifier.margin_m = 0.002 * (opt[6] >> 5);
  o.modifier.fixed_width_m = (opt[6] & 16) ? 0.5 * o.modifier.max_opening_m : 0.0;
  o.reach.k = 0.1 * (opt[7] % 21);
  o.reach.min_grip_depth_m = 0.01 * ((opt[7] >> 5) % 4);
  // The options the simulation's sweeps add (bits shared with the ones above).
  o.regions.top_band_m = (opt[1] & 1) ? 0.005 + 0.01 * (opt[2] % 8) : 0.0;
  o.evaluator.c_fraction = (opt[1] & 2) ? 0.1 + 0.1 * (opt[4] % 9) : 0.0;
  o.reach.max_grip_depth_m = (opt[7] & 16) ? o.reach.min_grip_depth_m + 0.01 * (opt[6] % 6) : 0.0;
  o.modifier.skip_too_wide = (opt[5] & 32) != 0;

  // Intrinsics: typical, small and large focal lengths; with bit 7, extreme ones.
  Intrinsics& k = c.input.intrinsics;
  const uint8_t kb = r.Byte();
  static const double kFocal[8] = {615.0, 1.0, 50.0, 5000.0, 1e-3, 1e5, 0.3, 2e3};
  static const double kExtremeFocal[4] = {1e-300, 1e300, 1e-12, 1e12};
  k.fx = (flags & 128) ? kExtremeFocal[kb & 3] : kFocal[kb & 7];
  k.fy = (kb & 8) ? k.fx : kFocal[(kb >> 4) & 7];
  k.cx = (width - 1) * (r.Byte() / 255.0) + ((kb & 64) ? 1e4 : 0.0);
  k.cy = (height - 1) * (r.Byte() / 255.0) - ((kb & 64) ? 1e4 : 0.0);
  if (kb & 128) {
    k.width = width;
    k.height = height;
  }

  // Pixels: one byte each (DepthFromByte), or with bit 2 raw float bit patterns. Past the end of
  // the input the rest repeats the last row's pattern shifted, so short inputs still give images.
  cv::Mat depth(height, width, CV_32FC1);
  const bool raw = flags & 4;
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      float d;
      if (r.Exhausted() && v > 0) {
        d = depth.at<float>(v - 1, (u + 1) % width);
      } else {
        d = raw ? r.Float() : DepthFromByte(r.Byte());
      }
      depth.at<float>(v, u) = d;
    }
  }
  c.input.depth_m = depth;

  if (flags & 8) {  // ROI
    const int x = r.Byte() % width, y = r.Byte() % height;
    const int w = 1 + r.Byte() % (width - x), h = 1 + r.Byte() % (height - y);
    c.input.workspace.roi = cv::Rect(x, y, w, h);
  }
  if (flags & 16) {  // mask: a modular pattern
    const int a = r.Byte(), b = r.Byte(), t = r.Byte() % 8;
    cv::Mat mask(height, width, CV_8UC1);
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) mask.at<uint8_t>(v, u) = (u * a + v * b) % 7 < t ? 255 : 0;
    }
    c.input.workspace.mask = mask;
  }
  if (flags & 32) {  // background: the depth shifted, or a constant, with holes
    const uint8_t bb = r.Byte();
    cv::Mat background(height, width, CV_32FC1);
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const float d = depth.at<float>(v, u);
        float value = (bb & 1) ? d + 0.005f * static_cast<float>(bb % 5) - 0.01f
                               : 0.3f + 0.002f * static_cast<float>(bb);
        if ((u + v) % (2 + bb % 7) == 0) value = std::numeric_limits<float>::quiet_NaN();
        background.at<float>(v, u) = value;
      }
    }
    c.input.background_m = background;
  }

  if (flags & 64) {  // break exactly one argument
    const uint8_t which = r.Byte() % 24;
    const double kNaN = std::numeric_limits<double>::quiet_NaN();
    switch (which) {
      case 0:
        o.filter.keep_fraction = 0.0;
        c.broken_field = "filter.keep_fraction";
        break;
      case 1:
        o.filter.keep_fraction = 1.5;
        c.broken_field = "filter.keep_fraction";
        break;
      case 2:
        o.filter.keep_fraction = kNaN;
        c.broken_field = "filter.keep_fraction";
        break;
      case 3:
        o.dbscan.eps_px = 0.0;
        c.broken_field = "dbscan.eps_px";
        break;
      case 4:
        o.dbscan.eps_px = -1.0;
        c.broken_field = "dbscan.eps_px";
        break;
      case 5:
        o.dbscan.min_samples = 0;
        c.broken_field = "dbscan.min_samples";
        break;
      case 6:
        o.candidates.num_angles = 0;
        c.broken_field = "candidates.num_angles";
        break;
      case 7:
        o.ddi.window = 4;
        c.broken_field = "ddi.window";
        break;
      case 8:
        o.ddi.window = 1;
        c.broken_field = "ddi.window";
        break;
      case 9:
        k.fx = 0.0;
        c.broken_field = "intrinsics.fx";
        break;
      case 10:
        k.fx = -615.0;
        c.broken_field = "intrinsics.fx";
        break;
      case 11:
        k.fy = kNaN;
        c.broken_field = "intrinsics.fy";
        break;
      case 12:
        k.cx = std::numeric_limits<double>::infinity();
        c.broken_field = "intrinsics.cx";
        break;
      case 13:
        c.input.workspace.roi = cv::Rect(width, 0, 1, 1);
        c.broken_field = "roi";
        break;
      case 14:
        c.input.workspace.roi = cv::Rect(0, 0, 0, height);
        c.broken_field = "roi";
        break;
      case 15:
        c.input.workspace.mask = cv::Mat(height + 1, width, CV_8UC1, cv::Scalar(255));
        c.broken_field = "mask";
        break;
      case 16:
        c.input.workspace.mask = cv::Mat(height, width, CV_16UC1, cv::Scalar(1));
        c.broken_field = "mask";
        break;
      case 17:
        c.input.background_m = cv::Mat(height, width + 1, CV_32FC1, cv::Scalar(1.0));
        c.broken_field = "background";
        break;
      case 18: {
        cv::Mat d64;
        depth.convertTo(d64, CV_64F);
        c.input.depth_m = d64;
        c.broken_field = "depth";
        break;
      }
      case 19:
        c.input.depth_m = cv::Mat();
        c.broken_field = "depth";
        break;
      case 20:
        k.width = width + 1;
        k.height = height;
        c.broken_field = "intrinsics";
        break;
      case 21:
        o.grasps_per_cluster = 0;
        c.broken_field = "grasps_per_cluster";
        break;
      case 22:
        o.reach.k = -1.0;
        c.broken_field = "reach.k";
        break;
      default:
        o.evaluator.c_px = 0.0;
        c.broken_field = "evaluator.c_px";
        break;
    }
  }
  return c;
}

/// The documented postconditions of a returned plan (planner.h, the robustness
/// property): either no_grasp with a reason, or ranked grasps that are finite, inside the image
/// and the ROI, no wider than the maximum opening, reaching at least as deep as the grasped
/// region's top, with a right-handed top-down frame.
inline void CheckPlanResult(const PlanInput& input, const PlannerOptions& options,
                            const PlanResult& result) {
  const int width = input.depth_m.cols, height = input.depth_m.rows;
  const PlanDiagnostics& d = result.diagnostics;
  if (result.status == PlanStatus::kNoGrasp) {
    DBP_FUZZ_REQUIRE(!result.message.empty(), "no_grasp without a reason");
    DBP_FUZZ_REQUIRE(result.grasps.empty(), "no_grasp with " << result.grasps.size() << " grasps");
  } else {
    DBP_FUZZ_REQUIRE(result.status == PlanStatus::kOk, "unknown status");
    DBP_FUZZ_REQUIRE(!result.grasps.empty(), "status ok without grasps");
  }
  DBP_FUZZ_REQUIRE(result.timing_ms.count("total") == 1, "no total timing");

  // Kept pixels: valid readings inside the workspace.
  DBP_FUZZ_REQUIRE(d.kept.pixels.size() == d.kept.depth_m.size(), "kept sizes differ");
  for (std::size_t i = 0; i < d.kept.pixels.size(); ++i) {
    const cv::Point& p = d.kept.pixels[i];
    DBP_FUZZ_REQUIRE(p.x >= 0 && p.y >= 0 && p.x < width && p.y < height,
                     "kept pixel outside the image");
    DBP_FUZZ_REQUIRE(input.workspace.Contains(p.x, p.y), "kept pixel outside the workspace");
    DBP_FUZZ_REQUIRE(IsValidDepth(d.kept.depth_m[i]), "kept pixel without a valid reading");
    DBP_FUZZ_REQUIRE(d.kept.depth_m[i] == input.depth_m.at<float>(p.y, p.x),
                     "kept depth differs from the image");
  }

  std::map<int, int> per_cluster;
  double previous_score = -std::numeric_limits<double>::infinity();
  const double max_opening = options.modifier.max_opening_m;
  for (std::size_t i = 0; i < result.grasps.size(); ++i) {
    const Grasp& g = result.grasps[i];
    std::ostringstream where;
    where << "grasp " << i << " (cluster " << g.cluster_id << ")";
    DBP_FUZZ_REQUIRE(std::isfinite(g.center_px.x) && std::isfinite(g.center_px.y) &&
                         std::isfinite(g.angle_deg) && std::isfinite(g.width_px) &&
                         std::isfinite(g.width_m) && std::isfinite(g.reach_depth_m) &&
                         g.p_CG.allFinite() && g.R_CG.allFinite() && std::isfinite(g.score),
                     where.str() << ": a non-finite field");
    // Inside the image and the ROI. The modifier centres the grasp on the midpoint of the
    // cluster pixels' projections onto the closing line; those pixels lie within sqrt(1/2) px of
    // the line (nearest-pixel sampling), so the centre lies within sqrt(1/2) px of the convex
    // ROI's pixel centres, i.e. inside its pixels' area grown by 0.21 px.
    const double slack = std::sqrt(0.5) + 1e-9;
    DBP_FUZZ_REQUIRE(g.center_px.x >= -slack && g.center_px.x <= width - 1 + slack &&
                         g.center_px.y >= -slack && g.center_px.y <= height - 1 + slack,
                     where.str() << ": centre (" << g.center_px.x << ", " << g.center_px.y
                                 << ") outside the " << width << "x" << height << " image");
    if (input.workspace.roi) {
      const cv::Rect& roi = *input.workspace.roi;
      const double du =
          std::max({0.0, roi.x - g.center_px.x, g.center_px.x - (roi.x + roi.width - 1)});
      const double dv =
          std::max({0.0, roi.y - g.center_px.y, g.center_px.y - (roi.y + roi.height - 1)});
      DBP_FUZZ_REQUIRE(std::hypot(du, dv) <= slack,
                       where.str() << ": centre (" << g.center_px.x << ", " << g.center_px.y
                                   << ") is " << std::hypot(du, dv) << " px outside the ROI ["
                                   << roi.x << ", " << roi.x + roi.width - 1 << "] x [" << roi.y
                                   << ", " << roi.y + roi.height - 1 << "]");
    }
    DBP_FUZZ_REQUIRE(
        g.width_m > 0.0 && g.width_m <= max_opening * (1.0 + 1e-9),
        where.str() << ": width " << g.width_m << " m, maximum opening " << max_opening << " m");
    DBP_FUZZ_REQUIRE(g.width_px > 0.0, where.str() << ": width " << g.width_px << " px");
    DBP_FUZZ_REQUIRE(g.angle_deg >= 0.0 && g.angle_deg < 180.0, where.str()
                                                                    << ": angle " << g.angle_deg);
    // The region it grasps, and the reach.
    DBP_FUZZ_REQUIRE(g.cluster_id >= 0 && g.cluster_id < static_cast<int>(d.regions.size()),
                     where.str() << ": no such region");
    const Region& region = d.regions[static_cast<std::size_t>(g.cluster_id)];
    DBP_FUZZ_REQUIRE(region.id == g.cluster_id, where.str() << ": regions out of order");
    // At or below the top; without reach.max_grip_depth_m also at or below the deepest kept
    // pixel (eq. 6), with it at most that far below the top.
    const double cap = options.reach.max_grip_depth_m;
    DBP_FUZZ_REQUIRE(g.reach_depth_m >= region.min_depth_m &&
                         (cap > 0.0 ? g.reach_depth_m <= region.min_depth_m + cap + 1e-12
                                    : g.reach_depth_m >= region.max_depth_m),
                     where.str() << ": reach " << g.reach_depth_m << " m, region's top "
                                 << region.min_depth_m << " m, its deepest kept pixel "
                                 << region.max_depth_m << " m, reach.max_grip_depth_m " << cap
                                 << " m");
    DBP_FUZZ_REQUIRE(++per_cluster[g.cluster_id] <= options.grasps_per_cluster,
                     where.str() << ": more grasps than grasps_per_cluster");
    // The frame: top-down, right-handed, orthonormal; the point on the approach ray.
    const Eigen::Matrix3d& R = g.R_CG;
    DBP_FUZZ_REQUIRE(
        (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-9 &&
            R.determinant() > 0.0,
        where.str() << ": R_CG is not a rotation");
    DBP_FUZZ_REQUIRE((R.col(2) - Eigen::Vector3d::UnitZ()).norm() < 1e-12,
                     where.str() << ": approach is not +z_C");
    DBP_FUZZ_REQUIRE(g.p_CG.z() == g.reach_depth_m, where.str() << ": p_CG.z != reach depth");
    const Eigen::Vector3d expected = BackProject(input.intrinsics, g.center_px, g.reach_depth_m);
    DBP_FUZZ_REQUIRE((g.p_CG - expected).norm() <= 1e-9 * std::max(1.0, expected.norm()),
                     where.str() << ": p_CG is not the back-projected centre");
    if (options.method == Method::kDbp) {
      DBP_FUZZ_REQUIRE(g.angle_index >= 0 && g.angle_index < options.candidates.num_angles,
                       where.str() << ": angle index " << g.angle_index);
      DBP_FUZZ_REQUIRE(g.score == g.terms.e && g.score >= 0.0, where.str()
                                                                   << ": score " << g.score);
    } else {
      DBP_FUZZ_REQUIRE(g.angle_index == -1, where.str() << ": baseline with an angle index");
    }
    DBP_FUZZ_REQUIRE(g.score >= previous_score, where.str() << ": not ranked by score");
    previous_score = g.score;
  }
}

/// The JSON form without the wall-clock timings (the only part allowed to differ between runs).
inline std::string JsonWithoutTiming(const PlanResult& result, Method method) {
  nlohmann::json doc = ToJson(result, method);
  doc.erase("timing_ms");
  return doc.dump();
}

/// Plans one case. Valid cases must give a result with every postcondition, the same JSON on a
/// second run, a JSON form that reads back, and an overlay of the image's size; broken cases
/// must throw std::invalid_argument naming the broken field. Returns the result (a default
/// PlanResult for a broken case).
inline PlanResult CheckPlanCase(const PlanCase& c) {
  if (!c.broken_field.empty()) {
    try {
      Plan(c.input, c.options);
    } catch (const std::invalid_argument& e) {
      DBP_FUZZ_REQUIRE(std::string(e.what()).find(c.broken_field) != std::string::npos,
                       "message does not name " << c.broken_field << ": " << e.what());
      return PlanResult();
    }
    DBP_FUZZ_REQUIRE(false, "Plan accepted an invalid " << c.broken_field);
  }
  PlanResult result;
  try {
    result = Plan(c.input, c.options);
  } catch (const std::invalid_argument& e) {
    DBP_FUZZ_REQUIRE(false, "Plan refused valid input: " << e.what());
  }
  CheckPlanResult(c.input, c.options, result);
  const PlanResult again = Plan(c.input, c.options);
  DBP_FUZZ_REQUIRE(
      JsonWithoutTiming(result, c.options.method) == JsonWithoutTiming(again, c.options.method),
      "two runs on the same input differ");
  const nlohmann::json doc = ToJson(result, c.options.method);
  const PlanResult back = PlanResultFromJson(nlohmann::json::parse(doc.dump()));
  DBP_FUZZ_REQUIRE(back.grasps.size() == result.grasps.size() && back.status == result.status,
                   "the JSON form does not read back");
  const cv::Mat overlay = DrawOverlay(c.input.depth_m, c.input.intrinsics, result);
  DBP_FUZZ_REQUIRE(overlay.size() == c.input.depth_m.size() && overlay.type() == CV_8UC3,
                   "overlay of the wrong size or type");
  return result;
}

inline void CheckPlanBytes(const uint8_t* data, std::size_t size) {
  (void)CheckPlanCase(DecodePlanCase(data, size));
}

}  // namespace dbp::fuzz
