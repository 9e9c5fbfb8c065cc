// The parts of the ANN baseline that need no LibTorch: input preparation, options, the model
// file format and its checks.
#include "dbp/ann.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include <nlohmann/json.hpp>

#include "ann_internal.h"
#include "dbp/io.h"

namespace dbp {
namespace {

constexpr char kMagic[] = "DBPANN1\n";  // 8 bytes, no terminator written
constexpr std::size_t kMagicBytes = 8;
// A dbp-ann-v1 file is about 260 kB; anything far larger is not one.
constexpr std::size_t kMaxModelBytes = std::size_t{64} << 20;

std::string ShapeText(const std::vector<int64_t>& shape) {
  std::ostringstream os;
  os << '[';
  for (std::size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
  os << ']';
  return os.str();
}

void PutU32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64(std::string& out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
uint64_t GetU(const std::string& in, std::size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= uint64_t{static_cast<unsigned char>(in[at + i])} << (8 * i);
  return v;
}

[[noreturn]] void Bad(const std::string& path, const std::string& what) {
  throw AnnModelError("ANN model " + path + ": " + what);
}

}  // namespace

uint64_t internal::Fnv1a64(const char* data, std::size_t size) {
  uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 1099511628211ull;
  }
  return h;
}

std::vector<AnnTensorInfo> AnnTensorLayout() {
  // Must match AnnNetImpl (ann_net.cpp checks it when a network is built).
  const auto conv = [](const std::string& name, int64_t out, int64_t in, int64_t k) {
    return std::vector<AnnTensorInfo>{{name + ".weight", {out, in, k, k}}, {name + ".bias", {out}}};
  };
  constexpr int64_t kCells = 2 * kAnnStride * kAnnStride;  // 32 input channels after folding
  std::vector<AnnTensorInfo> layout;
  for (const auto& part : {conv("e1", 16, kCells, 1), conv("e2", 32, 16, 3), conv("e3", 32, 32, 3),
                           conv("e4", 32, 32, 3), conv("e5", 32, 32, 3), conv("d1", 16, 64, 3),
                           conv("d2", 16, 32, 1), conv("head", 4, 16, 1)}) {
    layout.insert(layout.end(), part.begin(), part.end());
  }
  return layout;
}

void AnnOptions::Validate() const {
  const auto bad = [](const std::string& field, double v, const std::string& range) {
    std::ostringstream os;
    os << "ann." << field << " must be " << range << ", got " << v;
    throw std::invalid_argument(os.str());
  };
  if (!(min_quality >= 0.0 && min_quality < 1.0)) bad("min_quality", min_quality, "in [0, 1)");
  if (!(grip_depth_m > 0.0 && grip_depth_m <= 0.2)) bad("grip_depth_m", grip_depth_m, "in (0, 0.2] m");
  if (!(max_opening_m > 0.0 && max_opening_m <= 1.0)) {
    bad("max_opening_m", max_opening_m, "in (0, 1] m");
  }
  if (!(min_opening_m > 0.0 && min_opening_m <= max_opening_m)) {
    bad("min_opening_m", min_opening_m, "in (0, max_opening_m] m");
  }
  if (max_grasps < 1 || max_grasps > 1000) bad("max_grasps", max_grasps, "in [1, 1000]");
  if (!(separation_px >= 0.0 && separation_px <= 1e4)) {
    bad("separation_px", separation_px, "in [0, 1e4] px");
  }
}

AnnInput PrepareAnnInput(const cv::Mat& depth_m, const Workspace& workspace) {
  ValidateDepthImage(depth_m, "depth");
  workspace.Validate(depth_m.cols, depth_m.rows);
  const int w = depth_m.cols, h = depth_m.rows;
  const int pw = (w + kAnnPadMultiple - 1) / kAnnPadMultiple * kAnnPadMultiple;
  const int ph = (h + kAnnPadMultiple - 1) / kAnnPadMultiple * kAnnPadMultiple;
  AnnInput in;
  in.height = cv::Mat::zeros(ph, pw, CV_32FC1);
  in.valid = cv::Mat::zeros(ph, pw, CV_32FC1);
  // Validity first (the workspace test per pixel only where there is a ROI or a mask), then the
  // reference: the median of the valid readings on every kAnnStride-th row and column (a
  // sixteenth of them: the same value to within the spread of neighbouring pixels, a fraction
  // of the time).
  const bool limited = workspace.roi.has_value() || !workspace.mask.empty();
  std::vector<float> sample;
  sample.reserve(static_cast<std::size_t>(w / kAnnStride + 1) * (h / kAnnStride + 1));
  for (int v = 0; v < h; ++v) {
    const float* row = depth_m.ptr<float>(v);
    float* valid = in.valid.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      if (IsValidDepth(row[u]) && (!limited || workspace.Contains(u, v))) {
        valid[u] = 1.0f;
        ++in.num_valid;
        if (v % kAnnStride == 0 && u % kAnnStride == 0) sample.push_back(row[u]);
      }
    }
  }
  if (in.num_valid == 0) return in;
  if (sample.empty()) {  // valid readings, none on the sampling grid: take them all
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        if (in.valid.at<float>(v, u) > 0.0f) sample.push_back(depth_m.at<float>(v, u));
      }
    }
  }
  auto mid = sample.begin() + static_cast<std::ptrdiff_t>(sample.size() / 2);
  std::nth_element(sample.begin(), mid, sample.end());
  in.reference_depth_m = *mid;
  const float ref = *mid, scale = static_cast<float>(1.0 / kAnnHeightScaleM);
  for (int v = 0; v < h; ++v) {
    const float* row = depth_m.ptr<float>(v);
    const float* valid = in.valid.ptr<float>(v);
    float* height = in.height.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      if (valid[u] > 0.0f) height[u] = std::clamp((ref - row[u]) * scale, -2.0f, 2.0f);
    }
  }
  return in;
}

std::string internal::AnnModelBytes(const std::vector<float>& weights, const std::string& info_json) {
  nlohmann::json header;
  header["architecture"] = kAnnArchitecture;
  header["tensors"] = nlohmann::json::array();
  for (const AnnTensorInfo& t : AnnTensorLayout()) {
    header["tensors"].push_back({{"name", t.name}, {"shape", t.shape}});
  }
  header["info"] = nlohmann::json::parse(info_json);
  const std::string text = header.dump();
  std::string out(kMagic, kMagicBytes);
  PutU32(out, static_cast<uint32_t>(text.size()));
  out += text;
  for (float f : weights) {
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    PutU32(out, bits);
  }
  PutU64(out, Fnv1a64(out.data(), out.size()));
  return out;
}

internal::AnnModelFile internal::ReadAnnModelFile(const std::string& path) {
  std::string bytes;
  try {
    bytes = ReadFileBytes(path, kMaxModelBytes);
  } catch (const IoError& e) {
    throw AnnModelError(std::string("ANN model: ") + e.what() +
                        " (expected a dbp-ann-v1 model file, e.g. fixtures/models/ann-v1.dbpann)");
  }
  const std::size_t n = bytes.size();
  const std::size_t magic_seen = std::min(n, kMagicBytes);
  if (bytes.compare(0, magic_seen, kMagic, magic_seen) != 0) {
    Bad(path, "not a DBP ANN model file (it does not start with \"DBPANN1\"; a torch::save "
              "archive or another file?)");
  }
  if (n < kMagicBytes + 4) {
    Bad(path, "truncated: " + std::to_string(n) + " bytes, shorter than the 12-byte preamble");
  }
  const std::size_t header_len = GetU(bytes, kMagicBytes, 4);
  if (header_len > n - kMagicBytes - 4) {
    Bad(path, "truncated: the header declares " + std::to_string(header_len) + " bytes, the file "
              "holds " + std::to_string(n - kMagicBytes - 4) + " after the preamble");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes.substr(kMagicBytes + 4, header_len));
  } catch (const nlohmann::json::exception& e) {
    Bad(path, std::string("the header is not valid JSON (") + e.what() + ")");
  }
  if (!header.is_object() || !header.contains("architecture") ||
      !header["architecture"].is_string() || !header.contains("tensors") ||
      !header["tensors"].is_array()) {
    Bad(path, "the header lacks \"architecture\" (a string) or \"tensors\" (an array)");
  }
  const std::string arch = header["architecture"].get<std::string>();
  if (arch != kAnnArchitecture) {
    Bad(path, "architecture '" + arch + "', expected '" + kAnnArchitecture + "'");
  }
  const std::vector<AnnTensorInfo> layout = AnnTensorLayout();
  const nlohmann::json& tensors = header["tensors"];
  std::size_t expected_values = 0;
  for (std::size_t i = 0; i < std::max(layout.size(), tensors.size()); ++i) {
    if (i >= tensors.size()) {
      Bad(path, "tensor '" + layout[i].name + "' of shape " + ShapeText(layout[i].shape) +
                    " is missing (the file has " + std::to_string(tensors.size()) + " tensors, " +
                    kAnnArchitecture + " has " + std::to_string(layout.size()) + ")");
    }
    const nlohmann::json& t = tensors[i];
    if (!t.is_object() || !t.contains("name") || !t["name"].is_string() || !t.contains("shape") ||
        !t["shape"].is_array()) {
      Bad(path, "tensors[" + std::to_string(i) + "] lacks \"name\" or \"shape\"");
    }
    const std::string name = t["name"].get<std::string>();
    std::vector<int64_t> shape;
    for (const nlohmann::json& d : t["shape"]) {
      if (!d.is_number_integer()) Bad(path, "tensor '" + name + "' has a non-integer dimension");
      shape.push_back(d.get<int64_t>());
    }
    if (i >= layout.size()) {
      Bad(path, "extra tensor '" + name + "' (" + kAnnArchitecture + " has " +
                    std::to_string(layout.size()) + " tensors)");
    }
    if (name != layout[i].name) {
      Bad(path, "tensor " + std::to_string(i) + " is '" + name + "', expected '" +
                    layout[i].name + "'");
    }
    if (shape != layout[i].shape) {
      Bad(path, "tensor '" + name + "' has shape " + ShapeText(shape) + ", " + kAnnArchitecture +
                    " expects " + ShapeText(layout[i].shape));
    }
    std::size_t count = 1;
    for (int64_t d : shape) count *= static_cast<std::size_t>(d);
    expected_values += count;
  }
  const std::size_t data_at = kMagicBytes + 4 + header_len;
  const std::size_t expected_bytes = expected_values * 4 + 8;
  if (n - data_at < expected_bytes) {
    Bad(path, "truncated: " + std::to_string(expected_values) + " weights and the checksum need " +
                  std::to_string(expected_bytes) + " bytes after the header, the file holds " +
                  std::to_string(n - data_at));
  }
  if (n - data_at > expected_bytes) {
    Bad(path, std::to_string(n - data_at - expected_bytes) +
                  " unexpected bytes after the checksum");
  }
  const uint64_t stored = GetU(bytes, n - 8, 8);
  if (stored != Fnv1a64(bytes.data(), n - 8)) {
    Bad(path, "checksum mismatch: the file is damaged");
  }
  AnnModelFile file;
  file.info_json = header.contains("info") ? header["info"].dump() : "{}";
  file.weights.resize(expected_values);
  for (std::size_t i = 0; i < expected_values; ++i) {
    const uint32_t bits = static_cast<uint32_t>(GetU(bytes, data_at + 4 * i, 4));
    std::memcpy(&file.weights[i], &bits, 4);
    if (!std::isfinite(file.weights[i])) {
      Bad(path, "weight " + std::to_string(i) + " is not finite");
    }
  }
  return file;
}

std::string ReadAnnModelInfo(const std::string& path) {
  return internal::ReadAnnModelFile(path).info_json;
}

void SaveAnnModel(const std::string& path, const AnnModel& model, const std::string& info_json) {
  nlohmann::json info;
  try {
    info = nlohmann::json::parse(info_json);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("SaveAnnModel: info is not JSON (") + e.what() + ")");
  }
  if (!info.is_object()) throw std::invalid_argument("SaveAnnModel: info must be a JSON object");
  WriteFileBytes(path, internal::AnnModelBytes(model.Weights(), info_json));
}

}  // namespace dbp
