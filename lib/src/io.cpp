#include "dbp/io.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

namespace dbp {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw IoError(path + ": " + what);
}

// Shortest text that reads back to the same double ("nan", "inf" for the non-finite ones).
std::string Num(double value) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, r.ptr);
}

void CheckScale(double scale_m_per_unit) {
  if (!(scale_m_per_unit > 0.0) || !std::isfinite(scale_m_per_unit)) {
    throw std::invalid_argument("depth scale must be finite and > 0 [m per unit], got " +
                                Num(scale_m_per_unit));
  }
}

bool HostIsLittleEndian() {
  const uint16_t one = 1;
  unsigned char first = 0;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// Size of a regular, readable file. Refuses directories and special files (a FIFO or a device
// would block or never end).
std::uintmax_t CheckRegularFile(const std::string& path) {
  if (path.empty()) throw IoError("(empty path): no file name given");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found) Fail(path, "no such file");
  if (ec) Fail(path, "cannot access (" + ec.message() + ")");
  if (fs::is_directory(st)) Fail(path, "is a directory, expected a file");
  if (!fs::is_regular_file(st)) Fail(path, "not a regular file");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) Fail(path, "cannot read the file size (" + ec.message() + ")");
  return size;
}

std::ifstream OpenForReading(const std::string& path) {
  errno = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    Fail(path, std::string("cannot open for reading (") +
                   (errno != 0 ? std::strerror(errno) : "unknown error") + ")");
  }
  return in;
}

void ReadExactly(std::ifstream& in, const std::string& path, char* dst, std::size_t n) {
  in.read(dst, static_cast<std::streamsize>(n));
  if (static_cast<std::size_t>(in.gcount()) != n) {
    Fail(path, "read failed after " + std::to_string(in.gcount()) + " of " + std::to_string(n) +
                   " bytes");
  }
}

// ----------------------------------------------------------------------------------------- PNG

constexpr unsigned char kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
constexpr unsigned char kNpyMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};

bool StartsWith(const std::string& bytes, const unsigned char* magic, std::size_t n) {
  return bytes.size() >= n && std::memcmp(bytes.data(), magic, n) == 0;
}

uint32_t BigEndian32(const std::string& bytes, std::size_t offset) {
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data()) + offset;
  return (uint32_t{b[0]} << 24) | (uint32_t{b[1]} << 16) | (uint32_t{b[2]} << 8) | uint32_t{b[3]};
}

// Chunk type for a message: printable letters kept, anything else as '?'.
std::string ChunkType(const std::string& bytes, std::size_t offset) {
  std::string type = bytes.substr(offset, 4);
  for (char& c : type) {
    if (!std::isalpha(static_cast<unsigned char>(c))) c = '?';
  }
  return type;
}

struct PngHeader {
  uint32_t width = 0;
  uint32_t height = 0;
  int bit_depth = 0;
  int colour_type = 0;

  std::string Describe() const {
    std::string kind;
    switch (colour_type) {
      case 0:
        kind = "greyscale";
        break;
      case 2:
        kind = "RGB";
        break;
      case 3:
        kind = "palette";
        break;
      case 4:
        kind = "greyscale+alpha";
        break;
      case 6:
        kind = "RGBA";
        break;
      default:
        kind = "colour-type-" + std::to_string(colour_type);
        break;
    }
    return std::to_string(bit_depth) + "-bit " + kind + " PNG";
  }
};

// Checks the signature, the IHDR and that every chunk up to IEND is complete, all before any
// pixel is decoded: a huge declared size or a file cut short is refused with a clear message
// rather than left to the decoder (which prints a libpng error and returns nothing).
PngHeader CheckPng(const std::string& path, const std::string& bytes) {
  if (!StartsWith(bytes, kPngMagic, sizeof(kPngMagic))) {
    Fail(path, "not a PNG file (wrong magic bytes)");
  }
  if (bytes.size() < 8 + 12 + 13) Fail(path, "truncated PNG: no complete IHDR chunk");
  if (BigEndian32(bytes, 8) != 13 || bytes.compare(12, 4, "IHDR") != 0) {
    Fail(path, "corrupt PNG: the first chunk is not a 13-byte IHDR");
  }
  PngHeader h;
  h.width = BigEndian32(bytes, 16);
  h.height = BigEndian32(bytes, 20);
  h.bit_depth = static_cast<unsigned char>(bytes[24]);
  h.colour_type = static_cast<unsigned char>(bytes[25]);
  const std::string size = std::to_string(h.width) + "x" + std::to_string(h.height);
  if (h.width == 0 || h.height == 0) Fail(path, "PNG declares an empty image (" + size + ")");
  if (h.width > static_cast<uint32_t>(kMaxImageSide) ||
      h.height > static_cast<uint32_t>(kMaxImageSide)) {
    Fail(path, "PNG declares " + size + " px, more than the limit of " +
                   std::to_string(kMaxImageSide) + " px per side");
  }
  std::size_t offset = 8;
  while (true) {
    if (bytes.size() - offset < 12) {
      Fail(path, "truncated PNG: the file ends at byte " + std::to_string(bytes.size()) +
                     " before the IEND chunk");
    }
    const uint32_t length = BigEndian32(bytes, offset);
    const std::string type = ChunkType(bytes, offset + 4);
    if (length > 0x7fffffffu) {
      Fail(path, "corrupt PNG: chunk '" + type + "' at byte " + std::to_string(offset) +
                     " declares " + std::to_string(length) + " bytes");
    }
    if (bytes.size() - offset - 12 < length) {
      Fail(path, "truncated PNG: chunk '" + type + "' at byte " + std::to_string(offset) +
                     " needs " + std::to_string(length + 12) + " bytes, the file has " +
                     std::to_string(bytes.size() - offset) + " left");
    }
    offset += 12 + length;
    if (type == "IEND") break;
  }
  return h;
}

cv::Mat DecodePng(const std::string& path, const std::string& bytes, const PngHeader& header) {
  cv::Mat decoded;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1,
                         const_cast<char*>(bytes.data()));
    decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    Fail(path, std::string("cannot decode PNG: ") + e.what());
  }
  if (decoded.empty()) Fail(path, "cannot decode PNG (corrupt image data)");
  if (decoded.cols != static_cast<int>(header.width) ||
      decoded.rows != static_cast<int>(header.height)) {
    Fail(path, "decoded PNG is " + std::to_string(decoded.cols) + "x" +
                   std::to_string(decoded.rows) + ", its header says " +
                   std::to_string(header.width) + "x" + std::to_string(header.height));
  }
  return decoded;
}

cv::Mat DepthFromPngBytes(const std::string& path, const std::string& bytes, double scale) {
  const PngHeader header = CheckPng(path, bytes);
  if (header.bit_depth != 16 || header.colour_type != 0) {
    Fail(path, header.Describe() + ", expected 16-bit single-channel");
  }
  const cv::Mat decoded = DecodePng(path, bytes, header);
  if (decoded.type() != CV_16UC1) {
    Fail(path, "decoded PNG is " + cv::typeToString(decoded.type()) + ", expected CV_16UC1");
  }
  cv::Mat depth_m;
  decoded.convertTo(depth_m, CV_32F, scale);
  return depth_m;
}

// ----------------------------------------------------------------------------------------- NPY

// The header dictionary of an NPY file, e.g.
//   {'descr': '<f4', 'fortran_order': False, 'shape': (480, 640), }
// A Python literal; only the three keys numpy writes, with string, bool and int-tuple values.
struct NpyHeader {
  std::string descr;
  bool fortran_order = false;
  std::vector<uint64_t> shape;
};

std::string ShapeText(const std::vector<uint64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

class NpyDictParser {
 public:
  NpyDictParser(const std::string& path, const std::string& text) : path_(path), text_(text) {}

  NpyHeader Parse() {
    NpyHeader header;
    bool have_descr = false, have_order = false, have_shape = false;
    SkipSpace();
    Expect('{');
    while (true) {
      SkipSpace();
      if (Peek() == '}') {
        ++pos_;
        break;
      }
      const std::string key = ParseString();
      SkipSpace();
      Expect(':');
      SkipSpace();
      if (key == "descr") {
        if (have_descr) Error("duplicate key 'descr'");
        if (Peek() == '[') Error("structured dtypes (a list of fields) are not supported");
        header.descr = ParseString();
        have_descr = true;
      } else if (key == "fortran_order") {
        if (have_order) Error("duplicate key 'fortran_order'");
        header.fortran_order = ParseBool();
        have_order = true;
      } else if (key == "shape") {
        if (have_shape) Error("duplicate key 'shape'");
        header.shape = ParseTuple();
        have_shape = true;
      } else {
        Error("unknown key '" + key + "'");
      }
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != '}') {
        Error("expected ',' or '}'");
      }
    }
    SkipSpace();
    if (pos_ != text_.size()) Error("unexpected text after '}'");
    if (!have_descr) Error("missing key 'descr'");
    if (!have_order) Error("missing key 'fortran_order'");
    if (!have_shape) Error("missing key 'shape'");
    return header;
  }

 private:
  [[noreturn]] void Error(const std::string& what) const {
    std::string shown = text_.substr(0, 120);
    for (char& c : shown) {
      if (!std::isprint(static_cast<unsigned char>(c))) c = ' ';
    }
    Fail(path_, "malformed NPY header: " + what + " at character " + std::to_string(pos_) +
                    " of \"" + shown + "\"");
  }
  char Peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void SkipSpace() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  void Expect(char c) {
    if (Peek() != c) Error(std::string("expected '") + c + "'");
    ++pos_;
  }
  std::string ParseString() {
    const char quote = Peek();
    if (quote != '\'' && quote != '"') Error("expected a quoted string");
    const std::size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string::npos) Error("unterminated string");
    std::string s = text_.substr(pos_ + 1, end - pos_ - 1);
    if (s.find('\\') != std::string::npos) Error("escapes in strings are not supported");
    pos_ = end + 1;
    return s;
  }
  bool ParseBool() {
    if (text_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (text_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    Error("expected True or False");
  }
  std::vector<uint64_t> ParseTuple() {
    Expect('(');
    std::vector<uint64_t> values;
    while (true) {
      SkipSpace();
      if (Peek() == ')') {
        ++pos_;
        return values;
      }
      if (Peek() == '-') Error("negative dimension");
      uint64_t value = 0;
      const char* first = text_.data() + pos_;
      const char* last = text_.data() + text_.size();
      const auto r = std::from_chars(first, last, value);
      if (r.ec == std::errc::result_out_of_range) Error("dimension too large");
      if (r.ec != std::errc() || r.ptr == first) Error("expected a non-negative integer");
      pos_ += static_cast<std::size_t>(r.ptr - first);
      if (Peek() == 'L') ++pos_;  // Python 2 long literal
      values.push_back(value);
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != ')') {
        Error("expected ',' or ')'");
      }
    }
  }

  const std::string& path_;
  const std::string& text_;
  std::size_t pos_ = 0;
};

cv::Mat DepthFromNpyFile(const std::string& path, double scale) {
  const std::uintmax_t file_size = CheckRegularFile(path);
  if (file_size == 0) Fail(path, "empty file");
  std::ifstream in = OpenForReading(path);

  // Preamble: magic, version, header length (2 bytes in v1, 4 in v2/v3; little-endian).
  std::string preamble(static_cast<std::size_t>(std::min<std::uintmax_t>(file_size, 12)), '\0');
  ReadExactly(in, path, preamble.data(), preamble.size());
  if (!StartsWith(preamble, kNpyMagic, sizeof(kNpyMagic))) {
    Fail(path, "not an NPY file (wrong magic bytes)");
  }
  if (preamble.size() < 10) Fail(path, "truncated NPY: the file ends inside its preamble");
  const int major = static_cast<unsigned char>(preamble[6]);
  const int minor = static_cast<unsigned char>(preamble[7]);
  if (major < 1 || major > 3) {
    Fail(path, "NPY format version " + std::to_string(major) + "." + std::to_string(minor) +
                   " is not supported (expected 1.x, 2.x or 3.x)");
  }
  const auto* p = reinterpret_cast<const unsigned char*>(preamble.data());
  uint64_t header_length = 0;
  std::size_t header_start = 0;
  if (major == 1) {
    header_length = uint64_t{p[8]} | (uint64_t{p[9]} << 8);
    header_start = 10;
  } else {
    if (preamble.size() < 12) Fail(path, "truncated NPY: the file ends inside its preamble");
    header_length =
        uint64_t{p[8]} | (uint64_t{p[9]} << 8) | (uint64_t{p[10]} << 16) | (uint64_t{p[11]} << 24);
    header_start = 12;
  }
  constexpr uint64_t kMaxHeader = 1 << 20;
  if (header_length > kMaxHeader) {
    Fail(path, "NPY header declares " + std::to_string(header_length) +
                   " bytes, more than the limit of " + std::to_string(kMaxHeader));
  }
  if (header_start + header_length > file_size) {
    Fail(path, "truncated NPY: the header needs " + std::to_string(header_length) +
                   " bytes, the file has " + std::to_string(file_size - header_start) + " left");
  }
  std::string header_text = preamble.substr(header_start);
  const std::size_t already = header_text.size();
  header_text.resize(static_cast<std::size_t>(header_length));
  if (header_length > already) {
    ReadExactly(in, path, header_text.data() + already,
                static_cast<std::size_t>(header_length - already));
  }
  const NpyHeader header = NpyDictParser(path, header_text).Parse();

  // dtype: byte order, kind and size.
  const std::string& d = header.descr;
  const bool known_order =
      d.size() == 3 && (d[0] == '<' || d[0] == '>' || d[0] == '|' || d[0] == '=');
  const std::string type = known_order ? d.substr(1) : "";
  int cv_depth = -1;
  std::size_t item_size = 0;
  if (type == "f4") {
    cv_depth = CV_32F;
    item_size = 4;
  } else if (type == "f8") {
    cv_depth = CV_64F;
    item_size = 8;
  } else if (type == "u2") {
    cv_depth = CV_16U;
    item_size = 2;
  } else {
    Fail(path, "NPY dtype '" + d +
                   "' is not supported, expected float32, float64 or uint16 ('<f4', '>f4', "
                   "'<f8', '>f8', '<u2', '>u2')");
  }
  const bool file_little = d[0] == '<' || ((d[0] == '|' || d[0] == '=') && HostIsLittleEndian());
  const bool swap = file_little != HostIsLittleEndian();

  // Shape (H, W) or (H, W, 1), each side within the limit, before anything is allocated.
  const std::vector<uint64_t>& s = header.shape;
  if (!(s.size() == 2 || (s.size() == 3 && s[2] == 1))) {
    Fail(path, "NPY shape " + ShapeText(s) + " is not supported, expected (H, W) or (H, W, 1)");
  }
  if (s[0] == 0 || s[1] == 0) Fail(path, "NPY shape " + ShapeText(s) + " has no pixels");
  if (s[0] > static_cast<uint64_t>(kMaxImageSide) || s[1] > static_cast<uint64_t>(kMaxImageSide)) {
    Fail(path, "NPY shape " + ShapeText(s) + " exceeds the limit of " +
                   std::to_string(kMaxImageSide) + " px per side");
  }
  const int rows = static_cast<int>(s[0]), cols = static_cast<int>(s[1]);
  const uint64_t data_needed = s[0] * s[1] * item_size;
  const uint64_t data_present = file_size - header_start - header_length;
  if (data_present < data_needed) {
    Fail(path, "truncated NPY: shape " + ShapeText(s) + " of '" + d + "' needs " +
                   std::to_string(data_needed) + " data bytes, the file has " +
                   std::to_string(data_present));
  }
  if (data_present > data_needed) {
    Fail(path, "NPY has " + std::to_string(data_present - data_needed) +
                   " bytes after the data of shape " + ShapeText(s) + " of '" + d + "'");
  }

  // Fortran order stores the transpose in row-major terms.
  cv::Mat raw = header.fortran_order ? cv::Mat(cols, rows, CV_MAKETYPE(cv_depth, 1))
                                     : cv::Mat(rows, cols, CV_MAKETYPE(cv_depth, 1));
  ReadExactly(in, path, reinterpret_cast<char*>(raw.data), static_cast<std::size_t>(data_needed));
  if (swap) {
    for (std::size_t i = 0; i < data_needed; i += item_size) {
      std::reverse(raw.data + i, raw.data + i + item_size);
    }
  }
  if (header.fortran_order) raw = raw.t();
  cv::Mat depth_m;
  raw.convertTo(depth_m, CV_32F, cv_depth == CV_16U ? scale : 1.0);
  return depth_m;
}

// ----------------------------------------------------------------------------------- intrinsics

constexpr double kStructureTolerance = 1e-6;

Intrinsics IntrinsicsFromText(const std::string& path, const std::string& text) {
  std::vector<double> k;
  std::istringstream tokens(text);
  std::string token;
  while (tokens >> token) {
    const char* first = token.data();
    const char* last = token.data() + token.size();
    if (first + 1 < last && *first == '+' && first[1] != '-') ++first;
    double value = 0.0;
    const auto r = std::from_chars(first, last, value);
    if (r.ec != std::errc() || r.ptr != last) {
      Fail(path, "token " + std::to_string(k.size() + 1) + " '" + token.substr(0, 40) +
                     "' is not a number (expected the 9 numbers of a 3x3 K)");
    }
    k.push_back(value);
    if (k.size() > 9) break;
  }
  if (k.size() != 9) {
    Fail(path, "expected 9 numbers (a 3x3 K: fx 0 cx / 0 fy cy / 0 0 1), got " +
                   (k.size() > 9 ? std::string("more") : std::to_string(k.size())));
  }
  auto name = [](int i) {
    static const char* const kNames[9] = {"K[0][0] (fx)", "K[0][1] (skew)", "K[0][2] (cx)",
                                          "K[1][0]",      "K[1][1] (fy)",   "K[1][2] (cy)",
                                          "K[2][0]",      "K[2][1]",        "K[2][2]"};
    return std::string(kNames[i]);
  };
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(k[i]))
      Fail(path, name(i) + " = " + Num(k[i]) + ", expected a finite number");
  }
  if (!(k[0] > 0.0)) Fail(path, name(0) + " = " + Num(k[0]) + ", expected > 0");
  if (!(k[4] > 0.0)) Fail(path, name(4) + " = " + Num(k[4]) + ", expected > 0");
  if (std::abs(k[1]) > kStructureTolerance) {
    Fail(path, name(1) + " = " + Num(k[1]) + ", expected 0 (skewed pixels are not supported)");
  }
  if (std::abs(k[3]) > kStructureTolerance) {
    Fail(path, name(3) + " = " + Num(k[3]) + ", expected 0");
  }
  if (std::abs(k[6]) > kStructureTolerance || std::abs(k[7]) > kStructureTolerance ||
      std::abs(k[8] - 1.0) > kStructureTolerance) {
    Fail(path, "bottom row of K is " + Num(k[6]) + " " + Num(k[7]) + " " + Num(k[8]) +
                   ", expected 0 0 1");
  }
  Intrinsics intrinsics;
  intrinsics.fx = k[0];
  intrinsics.cx = k[2];
  intrinsics.fy = k[4];
  intrinsics.cy = k[5];
  return intrinsics;
}

// Deepest nesting an intrinsics document may have. The flat object needs 1; the bound keeps
// nlohmann::json's recursive copy and dump() from overflowing the stack on a document nested
// 10^5 deep (which fits in the 1 MiB the file may have).
constexpr int kMaxJsonDepth = 16;

Intrinsics IntrinsicsFromJson(const std::string& path, const std::string& text) {
  nlohmann::json doc;
  try {
    doc =
        nlohmann::json::parse(text, [&](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
          if (depth > kMaxJsonDepth) {
            Fail(path, "JSON nests deeper than " + std::to_string(kMaxJsonDepth) +
                           " levels (expected a flat object {fx, fy, cx, cy[, width, height]})");
          }
          return true;
        });
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("invalid JSON: ") + e.what());
  }
  if (!doc.is_object()) {
    Fail(path, std::string("expected a JSON object {fx, fy, cx, cy[, width, height]}, got ") +
                   doc.type_name());
  }
  auto number = [&](const char* key) -> double {
    const auto it = doc.find(key);
    if (it == doc.end()) Fail(path, std::string("missing key '") + key + "'");
    if (!it->is_number()) {
      Fail(path, std::string(key) + ": expected a number, got " + it->dump().substr(0, 40));
    }
    const double value = it->get<double>();
    if (!std::isfinite(value))
      Fail(path, std::string(key) + " = " + Num(value) + ", expected a finite number");
    return value;
  };
  auto size = [&](const char* key) -> int {
    const auto it = doc.find(key);
    if (it == doc.end()) return 0;
    const bool ok =
        it->is_number_unsigned() || (it->is_number_integer() && it->get<int64_t>() >= 0);
    if (!ok || it->get<uint64_t>() > static_cast<uint64_t>(kMaxImageSide)) {
      Fail(path, std::string(key) + ": expected an integer in [0, " +
                     std::to_string(kMaxImageSide) + "] (0 = not given), got " +
                     it->dump().substr(0, 40));
    }
    return static_cast<int>(it->get<uint64_t>());
  };
  for (const auto& item : doc.items()) {
    static const char* const kKeys[] = {"fx", "fy", "cx", "cy", "width", "height"};
    if (std::find_if(std::begin(kKeys), std::end(kKeys),
                     [&](const char* k) { return item.key() == k; }) == std::end(kKeys)) {
      Fail(path, "unknown key '" + item.key() + "' (expected fx, fy, cx, cy, width, height)");
    }
  }
  Intrinsics intrinsics;
  intrinsics.fx = number("fx");
  intrinsics.fy = number("fy");
  intrinsics.cx = number("cx");
  intrinsics.cy = number("cy");
  intrinsics.width = size("width");
  intrinsics.height = size("height");
  if (!(intrinsics.fx > 0.0)) Fail(path, "fx = " + Num(intrinsics.fx) + ", expected > 0");
  if (!(intrinsics.fy > 0.0)) Fail(path, "fy = " + Num(intrinsics.fy) + ", expected > 0");
  return intrinsics;
}

std::vector<uchar> EncodePng(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> buffer;
  try {
    if (!cv::imencode(".png", image, buffer)) Fail(path, "PNG encoding failed");
  } catch (const cv::Exception& e) {
    Fail(path, std::string("PNG encoding failed: ") + e.what());
  }
  return buffer;
}

}  // namespace

std::string ReadFileBytes(const std::string& path, std::size_t max_bytes) {
  const std::uintmax_t size = CheckRegularFile(path);
  if (size == 0) Fail(path, "empty file");
  if (size > max_bytes) {
    Fail(path, "file is " + std::to_string(size) + " bytes, more than the limit of " +
                   std::to_string(max_bytes));
  }
  std::ifstream in = OpenForReading(path);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  ReadExactly(in, path, bytes.data(), bytes.size());
  return bytes;
}

void WriteFileBytes(const std::string& path, const std::string& bytes) {
  if (path.empty()) throw IoError("(empty path): no file name given");
  std::error_code ec;
  if (fs::is_directory(path, ec)) Fail(path, "is a directory, cannot write a file there");
  errno = 0;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    Fail(path, std::string("cannot open for writing (") +
                   (errno != 0 ? std::strerror(errno) : "unknown error") + ")");
  }
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.flush();
  if (!out) Fail(path, "write failed");
}

cv::Mat LoadDepthPng(const std::string& path, double scale_m_per_unit) {
  CheckScale(scale_m_per_unit);
  return DepthFromPngBytes(path, ReadFileBytes(path), scale_m_per_unit);
}

cv::Mat LoadDepthNpy(const std::string& path, double scale_m_per_unit) {
  CheckScale(scale_m_per_unit);
  return DepthFromNpyFile(path, scale_m_per_unit);
}

cv::Mat LoadDepth(const std::string& path, double scale_m_per_unit) {
  CheckScale(scale_m_per_unit);
  const std::uintmax_t size = CheckRegularFile(path);
  if (size == 0) Fail(path, "empty file");
  std::ifstream in = OpenForReading(path);
  std::string head(static_cast<std::size_t>(std::min<std::uintmax_t>(size, 8)), '\0');
  ReadExactly(in, path, head.data(), head.size());
  if (StartsWith(head, kPngMagic, sizeof(kPngMagic))) {
    return DepthFromPngBytes(path, ReadFileBytes(path), scale_m_per_unit);
  }
  if (StartsWith(head, kNpyMagic, sizeof(kNpyMagic)))
    return DepthFromNpyFile(path, scale_m_per_unit);
  std::ostringstream os;
  os << "not a PNG or NPY file (starts with bytes";
  for (unsigned char c : head) {
    os << ' ' << std::hex << (c < 16 ? "0" : "") << static_cast<int>(c);
  }
  os << ")";
  Fail(path, os.str());
}

cv::Mat LoadMask(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  const PngHeader header = CheckPng(path, bytes);
  if (header.colour_type != 0 ||
      (header.bit_depth != 1 && header.bit_depth != 2 && header.bit_depth != 4 &&
       header.bit_depth != 8 && header.bit_depth != 16)) {
    Fail(path, header.Describe() + ", expected a single-channel (greyscale) mask");
  }
  const cv::Mat decoded = DecodePng(path, bytes, header);
  if (decoded.channels() != 1) {
    Fail(path, "decoded mask is " + cv::typeToString(decoded.type()) + ", expected one channel");
  }
  cv::Mat mask;
  cv::compare(decoded, cv::Scalar(0), mask, cv::CMP_NE);
  return mask;
}

Intrinsics LoadIntrinsics(const std::string& path) {
  const std::string text = ReadFileBytes(path, std::size_t{1} << 20);
  const std::size_t first = text.find_first_not_of(" \t\r\n\f\v");
  if (first == std::string::npos) Fail(path, "no data (only whitespace)");
  Intrinsics intrinsics =
      text[first] == '{' ? IntrinsicsFromJson(path, text) : IntrinsicsFromText(path, text);
  try {
    intrinsics.Validate();
  } catch (const std::invalid_argument& e) {
    Fail(path, e.what());
  }
  return intrinsics;
}

std::vector<AvoidPlace> LoadAvoidPlaces(const std::string& path) {
  const std::string text = ReadFileBytes(path, std::size_t{1} << 24);
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text, [&](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
      if (depth > kMaxJsonDepth) {
        Fail(path, "JSON nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      }
      return true;
    });
  } catch (const nlohmann::json::exception& e) {
    Fail(path, std::string("invalid JSON: ") + e.what());
  }
  if (!doc.is_object()) {
    Fail(path, std::string("expected a JSON object {\"frame\", \"places\"}, got ") + doc.type_name());
  }
  if (doc.contains("frame") && doc["frame"] != "camera") {
    Fail(path, "frame: expected \"camera\", got " + doc["frame"].dump().substr(0, 40));
  }
  const auto it = doc.find("places");
  if (it == doc.end()) Fail(path, "missing key 'places'");
  if (!it->is_array()) Fail(path, "places: expected an array, got " + std::string(it->type_name()));
  std::vector<AvoidPlace> out;
  for (std::size_t i = 0; i < it->size(); ++i) {
    const nlohmann::json& p = (*it)[i];
    const std::string field = "places[" + std::to_string(i) + "]";
    if (!p.is_object()) Fail(path, field + ": expected an object {p_C_m, radius_m}");
    const auto pc = p.find("p_C_m");
    if (pc == p.end() || !pc->is_array() || pc->size() != 3 ||
        !std::all_of(pc->begin(), pc->end(), [](const nlohmann::json& v) { return v.is_number(); })) {
      Fail(path, field + ".p_C_m: expected 3 numbers [x, y, z] in metres");
    }
    const auto r = p.find("radius_m");
    if (r == p.end() || !r->is_number()) Fail(path, field + ".radius_m: expected a number");
    AvoidPlace a;
    a.p_C = Eigen::Vector3d((*pc)[0].get<double>(), (*pc)[1].get<double>(), (*pc)[2].get<double>());
    a.radius_m = r->get<double>();
    out.push_back(a);
  }
  try {
    ValidateAvoidPlaces(out);
  } catch (const std::invalid_argument& e) {
    std::string what = e.what();
    if (what.compare(0, 6, "avoid[") == 0) what = "places" + what.substr(5);
    Fail(path, what);
  }
  return out;
}

void SaveAvoidPlaces(const std::string& path, const std::vector<AvoidPlace>& places) {
  ValidateAvoidPlaces(places);
  nlohmann::ordered_json doc;
  doc["frame"] = "camera";
  doc["places"] = nlohmann::ordered_json::array();
  for (const AvoidPlace& a : places) {
    nlohmann::ordered_json p;
    p["p_C_m"] = {a.p_C.x(), a.p_C.y(), a.p_C.z()};
    p["radius_m"] = a.radius_m;
    doc["places"].push_back(p);
  }
  WriteFileBytes(path, doc.dump(2) + "\n");
}

void SaveIntrinsicsJson(const std::string& path, const Intrinsics& intrinsics) {
  intrinsics.Validate();
  nlohmann::ordered_json doc;
  doc["fx"] = intrinsics.fx;
  doc["fy"] = intrinsics.fy;
  doc["cx"] = intrinsics.cx;
  doc["cy"] = intrinsics.cy;
  doc["width"] = intrinsics.width;
  doc["height"] = intrinsics.height;
  WriteFileBytes(path, doc.dump(2) + "\n");
}

void SaveDepthPng(const std::string& path, const cv::Mat& depth_m, double scale_m_per_unit) {
  ValidateDepthImage(depth_m, "SaveDepthPng: depth");
  CheckScale(scale_m_per_unit);
  cv::Mat units(depth_m.size(), CV_16UC1);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* in = depth_m.ptr<float>(v);
    uint16_t* out = units.ptr<uint16_t>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const double q = IsValidDepth(in[u]) ? std::round(in[u] / scale_m_per_unit) : 0.0;
      out[u] = q >= 1.0 && q <= 65535.0 ? static_cast<uint16_t>(q) : 0;
    }
  }
  const std::vector<uchar> png = EncodePng(path, units);
  WriteFileBytes(path, std::string(png.begin(), png.end()));
}

void SaveNpy(const std::string& path, const cv::Mat& image_f32) {
  ValidateDepthImage(image_f32, "SaveNpy: image");
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" +
                       std::to_string(image_f32.rows) + ", " + std::to_string(image_f32.cols) +
                       "), }";
  // Pad with spaces so that the data starts at a multiple of 64 bytes, ending in '\n' (as numpy).
  const std::size_t total = (10 + header.size() + 1 + 63) / 64 * 64;
  header.append(total - 10 - header.size() - 1, ' ');
  header.push_back('\n');
  std::string bytes(reinterpret_cast<const char*>(kNpyMagic), sizeof(kNpyMagic));
  bytes.push_back('\x01');
  bytes.push_back('\x00');
  bytes.push_back(static_cast<char>(header.size() & 0xff));
  bytes.push_back(static_cast<char>((header.size() >> 8) & 0xff));
  bytes += header;
  const std::size_t row_bytes = static_cast<std::size_t>(image_f32.cols) * 4;
  const bool swap = !HostIsLittleEndian();
  for (int v = 0; v < image_f32.rows; ++v) {
    const std::size_t start = bytes.size();
    bytes.append(reinterpret_cast<const char*>(image_f32.ptr<float>(v)), row_bytes);
    if (swap) {
      for (std::size_t i = start; i < bytes.size(); i += 4) {
        std::reverse(bytes.begin() + static_cast<std::ptrdiff_t>(i),
                     bytes.begin() + static_cast<std::ptrdiff_t>(i + 4));
      }
    }
  }
  WriteFileBytes(path, bytes);
}

void SavePng(const std::string& path, const cv::Mat& image) {
  const int depth = image.depth(), channels = image.channels();
  if (image.empty() || (depth != CV_8U && depth != CV_16U) || (channels != 1 && channels != 3)) {
    throw std::invalid_argument(
        "SavePng: " + path + ": image must be non-empty, 8- or 16-bit with 1 or 3 channels, got " +
        (image.empty() ? std::string("an empty image") : cv::typeToString(image.type())));
  }
  const std::vector<uchar> png = EncodePng(path, image);
  WriteFileBytes(path, std::string(png.begin(), png.end()));
}

}  // namespace dbp
