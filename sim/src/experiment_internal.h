// Helpers shared by the sweep's source files (experiment.cpp, records.cpp, summary.cpp,
// sweep_files.cpp): number formatting, JSON field readers that name the source and the field,
// record keys, and reading JSON-lines files. Not installed; not part of the API.
#pragma once

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "dbp/io.h"
#include "dbp/sim/experiment.h"

namespace dbp::sim::internal {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

inline std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Fixed-point text with `decimals` digits ("-" for NaN).
inline std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

inline std::string Percent(double fraction) {
  return std::isfinite(fraction) ? Fixed(100.0 * fraction, 1) + " %" : "-";
}

inline json Number(double v) { return std::isfinite(v) ? json(v) : json(); }
inline json Vec(const Eigen::Vector3d& v) {
  return json::array({Number(v.x()), Number(v.y()), Number(v.z())});
}

inline bool ParseU64(const std::string& text, uint64_t* value) {
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, *value);
  return !text.empty() && r.ec == std::errc() && r.ptr == end;
}

inline bool ParseInt(const std::string& text, int* value) {
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, *value);
  return !text.empty() && r.ec == std::errc() && r.ptr == end;
}

// FNV-1a, 64 bit: a fingerprint of the scenario file for merge's compatibility check.
inline std::string Fingerprint(const std::string& bytes) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// ---- reading JSON fields, every error naming the source and the field ----

[[noreturn]] inline void Bad(const std::string& source, const std::string& field,
                      const std::string& what) {
  throw std::invalid_argument(source + ": " + field + ": " + what);
}

inline const json& Field(const json& j, const char* key, const std::string& source) {
  if (!j.is_object()) Bad(source, key, "the record is not a JSON object");
  const auto it = j.find(key);
  if (it == j.end()) Bad(source, key, "missing");
  return *it;
}

inline std::string GetString(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_string()) Bad(source, key, "expected a string, got " + v.dump());
  return v.get<std::string>();
}

inline int64_t GetInt(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_number_integer()) Bad(source, key, "expected an integer, got " + v.dump());
  if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) {
    Bad(source, key, "out of range: " + v.dump());
  }
  return v.get<int64_t>();
}

inline int GetInt32(const json& j, const char* key, const std::string& source) {
  const int64_t v = GetInt(j, key, source);
  if (v < 0 || v > std::numeric_limits<int>::max()) {
    Bad(source, key, "expected an integer in [0, 2^31), got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

inline uint64_t GetU64(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0)) {
    Bad(source, key, "expected a non-negative integer, got " + v.dump());
  }
  return v.get<uint64_t>();
}

// A number; null reads as `null_value` (non-finite numbers are written as null).
inline double GetDouble(const json& v, const std::string& field, const std::string& source,
                 double null_value = std::numeric_limits<double>::quiet_NaN()) {
  if (v.is_null()) return null_value;
  if (!v.is_number()) Bad(source, field, "expected a number, got " + v.dump());
  return v.get<double>();
}

inline double GetNumber(const json& j, const char* key, const std::string& source) {
  return GetDouble(Field(j, key, source), std::string(key), source);
}

inline bool GetBool(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_boolean()) Bad(source, key, "expected true or false, got " + v.dump());
  return v.get<bool>();
}

inline std::vector<int> GetIntList(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_array()) Bad(source, key, "expected a list of integers, got " + v.dump());
  std::vector<int> out;
  for (const json& e : v) {
    if (!e.is_number_integer()) Bad(source, key, "expected a list of integers, got " + v.dump());
    out.push_back(e.get<int>());
  }
  return out;
}

inline std::vector<std::string> GetStringList(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_array()) Bad(source, key, "expected a list of strings, got " + v.dump());
  std::vector<std::string> out;
  for (const json& e : v) {
    if (!e.is_string()) Bad(source, key, "expected a list of strings, got " + v.dump());
    out.push_back(e.get<std::string>());
  }
  return out;
}

inline Eigen::Vector3d GetVec3(const json& j, const char* key, const std::string& source,
                        const std::string& prefix) {
  const json& v = Field(j, key, source);
  const std::string field = prefix + key;
  if (!v.is_array() || v.size() != 3) Bad(source, field, "expected [x, y, z], got " + v.dump());
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) out[i] = GetDouble(v[i], field, source);
  return out;
}

// ---- record keys ----

using CellKey = std::tuple<std::string, std::string, std::string>;
using RoundKey = std::tuple<std::string, std::string, std::string, uint64_t>;

inline RoundKey KeyOf(const RoundRecord& r) { return {r.scenario, r.method, r.variant, r.seed}; }
inline RoundKey KeyOf(const AttemptRecord& a) { return {a.scenario, a.method, a.variant, a.seed}; }

inline std::string Describe(const RoundKey& k) {
  return std::get<0>(k) + " / " + std::get<1>(k) + " / " + std::get<2>(k) + " / seed " +
         std::to_string(std::get<3>(k));
}

// Known outcomes first, in this order, then any others alphabetically.
inline const std::vector<std::string>& CanonicalOutcomes() {
  static const std::vector<std::string> order = {
      "success",         "collision_on_descent", "empty_grasp",
      "slipped",         "out_of_reach",         "initial_collision",
      "planner_timeout", "planner_error",        "planner_bad_output"};
  return order;
}

inline std::vector<std::string> OrderedKeys(const std::set<std::string>& present,
                                     const std::vector<std::string>& canonical) {
  std::vector<std::string> out;
  for (const std::string& k : canonical) {
    if (present.count(k)) out.push_back(k);
  }
  for (const std::string& k : present) {
    if (std::find(canonical.begin(), canonical.end(), k) == canonical.end()) out.push_back(k);
  }
  return out;
}

// Markdown table cells must not contain '|' or line breaks.
inline std::string Cell(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '|') {
      out += "\\|";
    } else if (c == '\n' || c == '\r') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

inline std::string ReadTextFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw IoError(path.string() + ": " +
                  (fs::exists(path, ec) ? "not a regular file" : "no such file"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot be read");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

inline json ParseJsonText(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    throw std::invalid_argument(source + ": not valid JSON: " + e.what());
  }
}

template <typename Record, typename Parse>
std::vector<Record> ReadJsonLines(const fs::path& path, Parse parse) {
  const std::string text = ReadTextFile(path);
  std::vector<Record> out;
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string source = path.string() + ":" + std::to_string(number);
    out.push_back(parse(ParseJsonText(line, source), source));
  }
  return out;
}


}  // namespace dbp::sim::internal
