#include "dbp/sim/experiment.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>

#include <opencv2/imgcodecs.hpp>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/overlay.h"
#include "dbp/sim/oracle.h"
#include "dbp/sim/plots.h"

#ifndef DBP_SCENARIOS_DIR
#define DBP_SCENARIOS_DIR "fixtures/scenarios"
#endif

namespace dbp::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// Fixed-point text with `decimals` digits ("-" for NaN).
std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

std::string Percent(double fraction) {
  return std::isfinite(fraction) ? Fixed(100.0 * fraction, 1) + " %" : "-";
}

json Number(double v) { return std::isfinite(v) ? json(v) : json(); }
json Vec(const Eigen::Vector3d& v) {
  return json::array({Number(v.x()), Number(v.y()), Number(v.z())});
}

bool ParseU64(const std::string& text, uint64_t* value) {
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, *value);
  return !text.empty() && r.ec == std::errc() && r.ptr == end;
}

bool ParseInt(const std::string& text, int* value) {
  const char* end = text.data() + text.size();
  const auto r = std::from_chars(text.data(), end, *value);
  return !text.empty() && r.ec == std::errc() && r.ptr == end;
}

// FNV-1a, 64 bit: a fingerprint of the scenario file for merge's compatibility check.
std::string Fingerprint(const std::string& bytes) {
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

[[noreturn]] void Bad(const std::string& source, const std::string& field,
                      const std::string& what) {
  throw std::invalid_argument(source + ": " + field + ": " + what);
}

const json& Field(const json& j, const char* key, const std::string& source) {
  if (!j.is_object()) Bad(source, key, "the record is not a JSON object");
  const auto it = j.find(key);
  if (it == j.end()) Bad(source, key, "missing");
  return *it;
}

std::string GetString(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_string()) Bad(source, key, "expected a string, got " + v.dump());
  return v.get<std::string>();
}

int64_t GetInt(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_number_integer()) Bad(source, key, "expected an integer, got " + v.dump());
  if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) {
    Bad(source, key, "out of range: " + v.dump());
  }
  return v.get<int64_t>();
}

int GetInt32(const json& j, const char* key, const std::string& source) {
  const int64_t v = GetInt(j, key, source);
  if (v < 0 || v > std::numeric_limits<int>::max()) {
    Bad(source, key, "expected an integer in [0, 2^31), got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

uint64_t GetU64(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0)) {
    Bad(source, key, "expected a non-negative integer, got " + v.dump());
  }
  return v.get<uint64_t>();
}

// A number; null reads as `null_value` (non-finite numbers are written as null).
double GetDouble(const json& v, const std::string& field, const std::string& source,
                 double null_value = std::numeric_limits<double>::quiet_NaN()) {
  if (v.is_null()) return null_value;
  if (!v.is_number()) Bad(source, field, "expected a number, got " + v.dump());
  return v.get<double>();
}

double GetNumber(const json& j, const char* key, const std::string& source) {
  return GetDouble(Field(j, key, source), std::string(key), source);
}

bool GetBool(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_boolean()) Bad(source, key, "expected true or false, got " + v.dump());
  return v.get<bool>();
}

std::vector<int> GetIntList(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_array()) Bad(source, key, "expected a list of integers, got " + v.dump());
  std::vector<int> out;
  for (const json& e : v) {
    if (!e.is_number_integer()) Bad(source, key, "expected a list of integers, got " + v.dump());
    out.push_back(e.get<int>());
  }
  return out;
}

std::vector<std::string> GetStringList(const json& j, const char* key, const std::string& source) {
  const json& v = Field(j, key, source);
  if (!v.is_array()) Bad(source, key, "expected a list of strings, got " + v.dump());
  std::vector<std::string> out;
  for (const json& e : v) {
    if (!e.is_string()) Bad(source, key, "expected a list of strings, got " + v.dump());
    out.push_back(e.get<std::string>());
  }
  return out;
}

Eigen::Vector3d GetVec3(const json& j, const char* key, const std::string& source,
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

RoundKey KeyOf(const RoundRecord& r) { return {r.scenario, r.method, r.variant, r.seed}; }
RoundKey KeyOf(const AttemptRecord& a) { return {a.scenario, a.method, a.variant, a.seed}; }

std::string Describe(const RoundKey& k) {
  return std::get<0>(k) + " / " + std::get<1>(k) + " / " + std::get<2>(k) + " / seed " +
         std::to_string(std::get<3>(k));
}

// Known outcomes first, in this order, then any others alphabetically.
const std::vector<std::string>& CanonicalOutcomes() {
  static const std::vector<std::string> order = {
      "success",         "collision_on_descent", "empty_grasp",
      "slipped",         "out_of_reach",         "initial_collision",
      "planner_timeout", "planner_error",        "planner_bad_output"};
  return order;
}

std::vector<std::string> OrderedKeys(const std::set<std::string>& present,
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
std::string Cell(const std::string& text) {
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

std::string ReadTextFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw IoError(path.string() + ": " +
                  (fs::exists(path, ec) ? "not a regular file" : "no such file"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path.string() + ": cannot be read");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

json ParseJsonText(const std::string& text, const std::string& source) {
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

}  // namespace

// ---------------------------------------------------------------------------------------------
// Command-line values

MethodSpec ParseMethodSpec(const std::string& text, const std::string& field) {
  MethodSpec spec;
  spec.name = text;
  static const std::string kExternal = "external:";
  if (text.compare(0, kExternal.size(), kExternal) == 0) {
    spec.external = true;
    spec.command = text.substr(kExternal.size());
    ValidateExternalCommand(spec.command, field);
    return spec;
  }
  if (text == kOracleMethod) {
    spec.oracle = true;
    return spec;
  }
  try {
    spec.method = ParseMethod(text, field);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(e.what()) + " (dbp-sim also takes " + kOracleMethod +
                                " or external:'COMMAND')");
  }
  return spec;
}

SeedRange ParseSeedRange(const std::string& text, const std::string& field) {
  const std::string usage =
      field + ": expected A-B (first and last seed, decimal, A <= B) or A, got '" + text + "'";
  SeedRange r;
  const std::size_t dash = text.find('-');
  if (dash == std::string::npos) {
    if (!ParseU64(text, &r.first)) throw std::invalid_argument(usage);
    r.last = r.first;
    return r;
  }
  if (!ParseU64(text.substr(0, dash), &r.first) || !ParseU64(text.substr(dash + 1), &r.last)) {
    throw std::invalid_argument(usage);
  }
  if (r.first > r.last) {
    throw std::invalid_argument(field + ": the first seed " + std::to_string(r.first) +
                                " is larger than the last " + std::to_string(r.last) + " in '" +
                                text + "'");
  }
  if (r.last - r.first >= 10000000ull) {
    throw std::invalid_argument(field + ": at most 10,000,000 seeds, got '" + text + "'");
  }
  return r;
}

Shard ParseShard(const std::string& text, const std::string& field) {
  Shard s;
  const std::size_t slash = text.find('/');
  if (slash == std::string::npos || !ParseInt(text.substr(0, slash), &s.index) ||
      !ParseInt(text.substr(slash + 1), &s.count)) {
    throw std::invalid_argument(field + ": expected i/N (part i of N, 0 <= i < N), got '" + text +
                                "'");
  }
  if (s.count < 1 || s.count > 100000) {
    throw std::invalid_argument(field + ": N must be in [1, 100000], got '" + text + "'");
  }
  if (s.index < 0 || s.index >= s.count) {
    throw std::invalid_argument(field + ": i must be in [0, N) = [0, " + std::to_string(s.count) +
                                "), got '" + text + "' (parts are numbered from 0)");
  }
  return s;
}

std::vector<uint64_t> ShardSeeds(const SeedRange& range, const Shard& shard) {
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
    throw std::invalid_argument("shard: expected 0 <= index < count, got " +
                                std::to_string(shard.index) + "/" + std::to_string(shard.count));
  }
  if (range.first > range.last) {
    throw std::invalid_argument("seeds: first " + std::to_string(range.first) + " > last " +
                                std::to_string(range.last));
  }
  std::vector<uint64_t> out;
  const uint64_t n = static_cast<uint64_t>(shard.count);
  for (uint64_t offset = static_cast<uint64_t>(shard.index); offset <= range.last - range.first;
       offset += n) {
    out.push_back(range.first + offset);
    if (range.last - range.first - offset < n) break;  // the next step would pass `last`
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Options

void SweepOptions::Validate() const {
  if (scenario.empty()) throw std::invalid_argument("--scenario: must not be empty");
  if (methods.empty()) throw std::invalid_argument("--method: give at least one planner");
  std::set<std::string> seen;
  for (const std::string& m : methods) {
    ParseMethodSpec(m, "--method");
    if (!seen.insert(m).second) throw std::invalid_argument("--method: '" + m + "' given twice");
  }
  std::set<std::string> modes;
  for (const std::string& g : gmm_modes) {
    ParseGmmMode(g, "--gmm");
    if (!modes.insert(g).second) throw std::invalid_argument("--gmm: '" + g + "' given twice");
  }
  if (seeds.first > seeds.last) {
    throw std::invalid_argument("--seeds: the first seed " + std::to_string(seeds.first) +
                                " is larger than the last " + std::to_string(seeds.last));
  }
  if (seeds.last - seeds.first >= 10000000ull) {
    throw std::invalid_argument("--seeds: at most 10,000,000 seeds, got " +
                                std::to_string(seeds.first) + "-" + std::to_string(seeds.last));
  }
  if (shard.count < 1 || shard.count > 100000 || shard.index < 0 || shard.index >= shard.count) {
    throw std::invalid_argument("--shard: expected i/N with 0 <= i < N <= 100000, got " +
                                std::to_string(shard.index) + "/" + std::to_string(shard.count));
  }
  if (jobs < 1 || jobs > 256) {
    throw std::invalid_argument("--jobs: must be in [1, 256], got " + std::to_string(jobs));
  }
  ParseNoiseModels(noise, "--noise");
  if (max_attempts < 1 || max_attempts > 100000) {
    throw std::invalid_argument("--max-attempts: must be in [1, 100000], got " +
                                std::to_string(max_attempts));
  }
  if (max_consecutive_failures < 1 || max_consecutive_failures > 100000) {
    throw std::invalid_argument("--max-failures: must be in [1, 100000], got " +
                                std::to_string(max_consecutive_failures));
  }
  if (!(avoid_radius_m > 0.0 && avoid_radius_m <= 1.0)) {
    std::ostringstream os;
    os << "--avoid-radius: must be in (0, 1] m, got " << avoid_radius_m;
    throw std::invalid_argument(os.str());
  }
  ParseDescentContactPolicy(descent, "--descent");
  if (!(std::isfinite(push_force_limit_n) && push_force_limit_n > 0.0 &&
        push_force_limit_n <= 1e4)) {
    std::ostringstream os;
    os << "--push-force-limit: must be in (0, 10000] N, got " << push_force_limit_n;
    throw std::invalid_argument(os.str());
  }
  external.Validate();
}

// ---------------------------------------------------------------------------------------------
// Records

json ToJson(const AttemptRecord& r) {
  json j = {{"scenario", r.scenario},
            {"method", r.method},
            {"variant", r.variant},
            {"seed", r.seed},
            {"attempt", r.attempt},
            {"outcome", r.outcome},
            {"reason", r.reason},
            {"objects_before", r.objects_before},
            {"target_id", r.target_id},
            {"target_type", r.target_type},
            {"held_ids", r.held_ids},
            {"held_types", r.held_types},
            {"fell_out_ids", r.fell_out_ids},
            {"trial_steps", r.trial_steps},
            {"settle_steps", r.settle_steps},
            {"render_ms", Number(r.render_ms)},
            {"plan_ms", Number(r.plan_ms)},
            {"trial_ms", Number(r.trial_ms)},
            {"settle_ms", Number(r.settle_ms)}};
  if (r.has_grasp) {
    const Grasp& g = r.grasp;
    json rotation = json::array();
    for (int i = 0; i < 3; ++i) {
      rotation.push_back(
          json::array({Number(g.R_CG(i, 0)), Number(g.R_CG(i, 1)), Number(g.R_CG(i, 2))}));
    }
    j["grasp"] = {{"cluster_id", g.cluster_id},
                  {"angle_index", g.angle_index},
                  {"center_px", json::array({Number(g.center_px.x), Number(g.center_px.y)})},
                  {"angle_deg", Number(g.angle_deg)},
                  {"width_px", Number(g.width_px)},
                  {"width_m", Number(g.width_m)},
                  {"reach_depth_m", Number(g.reach_depth_m)},
                  {"score", Number(g.score)},
                  {"p_CG_m", Vec(g.p_CG)},
                  {"R_CG", rotation}};
    j["world_grasp"] = {{"p_WG_m", Vec(r.world_grasp.p_WG)},
                        {"yaw_rad", Number(r.world_grasp.yaw_rad)},
                        {"width_m", Number(r.world_grasp.width_m)}};
  } else {
    j["grasp"] = nullptr;
    j["world_grasp"] = nullptr;
  }
  return j;
}

json ToJson(const RoundRecord& r) {
  return {{"scenario", r.scenario},
          {"method", r.method},
          {"variant", r.variant},
          {"seed", r.seed},
          {"stop", r.stop},
          {"message", r.message},
          {"dropped", r.dropped},
          {"fell_out_populate", r.fell_out_populate},
          {"populate_settled", r.populate_settled},
          {"placed", r.placed},
          {"attempts", r.attempts},
          {"successes", r.successes},
          {"removed", r.removed},
          {"fell_out", r.fell_out},
          {"left", r.left},
          {"populate_ms", Number(r.populate_ms)}};
}

AttemptRecord AttemptRecordFromJson(const json& j, const std::string& source) {
  AttemptRecord r;
  r.scenario = GetString(j, "scenario", source);
  r.method = GetString(j, "method", source);
  r.variant = GetString(j, "variant", source);
  r.seed = GetU64(j, "seed", source);
  r.attempt = GetInt32(j, "attempt", source);
  r.outcome = GetString(j, "outcome", source);
  if (r.outcome.empty()) Bad(source, "outcome", "must not be empty");
  r.reason = GetString(j, "reason", source);
  r.objects_before = GetInt32(j, "objects_before", source);
  r.target_id = GetInt32(j, "target_id", source);
  r.target_type = GetString(j, "target_type", source);
  r.held_ids = GetIntList(j, "held_ids", source);
  r.held_types = GetStringList(j, "held_types", source);
  if (r.held_types.size() != r.held_ids.size()) {
    Bad(source, "held_types",
        "has " + std::to_string(r.held_types.size()) + " entries but held_ids " +
            std::to_string(r.held_ids.size()));
  }
  r.fell_out_ids = GetIntList(j, "fell_out_ids", source);
  r.trial_steps = GetInt32(j, "trial_steps", source);
  r.settle_steps = GetInt32(j, "settle_steps", source);
  r.render_ms = GetNumber(j, "render_ms", source);
  r.plan_ms = GetNumber(j, "plan_ms", source);
  r.trial_ms = GetNumber(j, "trial_ms", source);
  r.settle_ms = GetNumber(j, "settle_ms", source);
  const json& g = Field(j, "grasp", source);
  const json& w = Field(j, "world_grasp", source);
  r.has_grasp = !g.is_null();
  if (r.has_grasp) {
    if (!g.is_object()) Bad(source, "grasp", "expected an object or null, got " + g.dump());
    if (!w.is_object()) Bad(source, "world_grasp", "expected an object, got " + w.dump());
    Grasp& q = r.grasp;
    q.cluster_id = static_cast<int>(GetInt(g, "cluster_id", source));
    q.angle_index = static_cast<int>(GetInt(g, "angle_index", source));
    const json& c = Field(g, "center_px", source);
    if (!c.is_array() || c.size() != 2)
      Bad(source, "grasp.center_px", "expected [u, v], got " + c.dump());
    q.center_px = cv::Point2d(GetDouble(c[0], "grasp.center_px", source),
                              GetDouble(c[1], "grasp.center_px", source));
    q.angle_deg = GetNumber(g, "angle_deg", source);
    q.width_px = GetNumber(g, "width_px", source);
    q.width_m = GetNumber(g, "width_m", source);
    q.reach_depth_m = GetNumber(g, "reach_depth_m", source);
    q.score = GetDouble(Field(g, "score", source), "grasp.score", source,
                        std::numeric_limits<double>::infinity());
    q.p_CG = GetVec3(g, "p_CG_m", source, "grasp.");
    const json& rot = Field(g, "R_CG", source);
    if (!rot.is_array() || rot.size() != 3)
      Bad(source, "grasp.R_CG", "expected 3 rows, got " + rot.dump());
    for (int i = 0; i < 3; ++i) {
      if (!rot[i].is_array() || rot[i].size() != 3) {
        Bad(source, "grasp.R_CG", "expected 3 rows of 3 numbers, got " + rot.dump());
      }
      for (int k = 0; k < 3; ++k) q.R_CG(i, k) = GetDouble(rot[i][k], "grasp.R_CG", source);
    }
    r.world_grasp.p_WG = GetVec3(w, "p_WG_m", source, "world_grasp.");
    r.world_grasp.yaw_rad = GetNumber(w, "yaw_rad", source);
    r.world_grasp.width_m = GetNumber(w, "width_m", source);
  }
  return r;
}

RoundRecord RoundRecordFromJson(const json& j, const std::string& source) {
  RoundRecord r;
  r.scenario = GetString(j, "scenario", source);
  r.method = GetString(j, "method", source);
  r.variant = GetString(j, "variant", source);
  r.seed = GetU64(j, "seed", source);
  r.stop = GetString(j, "stop", source);
  r.message = GetString(j, "message", source);
  r.dropped = GetInt32(j, "dropped", source);
  r.fell_out_populate = GetInt32(j, "fell_out_populate", source);
  r.populate_settled = GetBool(j, "populate_settled", source);
  r.placed = GetInt32(j, "placed", source);
  r.attempts = GetInt32(j, "attempts", source);
  r.successes = GetInt32(j, "successes", source);
  r.removed = GetInt32(j, "removed", source);
  r.fell_out = GetInt32(j, "fell_out", source);
  r.left = GetInt32(j, "left", source);
  r.populate_ms = GetNumber(j, "populate_ms", source);
  if (r.placed != r.removed + r.fell_out + r.left) {
    Bad(source, "placed",
        std::to_string(r.placed) +
            " is not removed + fell_out + left = " + std::to_string(r.removed) + " + " +
            std::to_string(r.fell_out) + " + " + std::to_string(r.left));
  }
  if (r.successes > r.attempts) {
    Bad(source, "successes",
        std::to_string(r.successes) + " exceeds attempts " + std::to_string(r.attempts));
  }
  return r;
}

void SortRecords(std::vector<AttemptRecord>* attempts, std::vector<RoundRecord>* rounds) {
  if (attempts) {
    std::stable_sort(attempts->begin(), attempts->end(),
                     [](const AttemptRecord& a, const AttemptRecord& b) {
                       return std::tie(a.scenario, a.method, a.variant, a.seed, a.attempt) <
                              std::tie(b.scenario, b.method, b.variant, b.seed, b.attempt);
                     });
  }
  if (rounds) {
    std::stable_sort(
        rounds->begin(), rounds->end(),
        [](const RoundRecord& a, const RoundRecord& b) { return KeyOf(a) < KeyOf(b); });
  }
}

// ---------------------------------------------------------------------------------------------
// Summary

Interval WilsonInterval(int64_t successes, int64_t trials, double z) {
  if (trials < 0 || successes < 0 || successes > trials) {
    throw std::invalid_argument("WilsonInterval: expected 0 <= successes <= trials, got " +
                                std::to_string(successes) + " of " + std::to_string(trials));
  }
  if (!(z > 0.0) || !std::isfinite(z)) {
    throw std::invalid_argument("WilsonInterval: z must be finite and > 0, got " + Num(z));
  }
  if (trials == 0) return {0.0, 1.0};
  const double n = static_cast<double>(trials);
  const double p = static_cast<double>(successes) / n;
  const double z2 = z * z;
  const double denominator = 1.0 + z2 / n;
  const double centre = (p + z2 / (2.0 * n)) / denominator;
  const double half = z * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denominator;
  Interval out{std::max(0.0, centre - half), std::min(1.0, centre + half)};
  // The exact ends: 0 successes give low = 0, all successes high = 1 (rounding apart).
  if (successes == 0) out.low = 0.0;
  if (successes == trials) out.high = 1.0;
  return out;
}

double NearestRankQuantile(std::vector<double> values, double p) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (!(p >= 0.0 && p <= 1.0)) {
    throw std::invalid_argument("NearestRankQuantile: p must be in [0, 1], got " + Num(p));
  }
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(p * static_cast<double>(values.size()));
  const std::size_t index = rank < 1.0 ? 0 : static_cast<std::size_t>(rank) - 1;
  return values[std::min(index, values.size() - 1)];
}

SweepSummary Summarize(const std::vector<AttemptRecord>& attempts,
                       const std::vector<RoundRecord>& rounds) {
  struct Acc {
    CellSummary cell;
    std::vector<double> plan_ms;
    std::vector<double> render_ms, trial_ms, settle_ms, populate_ms;
  };
  std::map<CellKey, Acc> cells;
  std::map<RoundKey, std::pair<int, int>> counted;  // attempts, successes seen per round
  std::map<RoundKey, const RoundRecord*> by_key;
  for (const RoundRecord& r : rounds) {
    const RoundKey key = KeyOf(r);
    if (!by_key.emplace(key, &r).second) {
      throw std::invalid_argument("rounds: " + Describe(key) + " appears twice");
    }
    Acc& acc = cells[{r.scenario, r.method, r.variant}];
    CellSummary& c = acc.cell;
    c.scenario = r.scenario;
    c.method = r.method;
    c.variant = r.variant;
    ++c.rounds;
    c.placed += r.placed;
    c.removed += r.removed;
    c.fell_out += r.fell_out;
    c.left += r.left;
    ++c.stops[r.stop];
    acc.populate_ms.push_back(r.populate_ms);
    counted[key] = {0, 0};
  }
  std::set<std::tuple<std::string, std::string, std::string, uint64_t, int>> seen_attempts;
  for (const AttemptRecord& a : attempts) {
    const RoundKey key = KeyOf(a);
    const auto it = counted.find(key);
    if (it == counted.end()) {
      throw std::invalid_argument("attempts: attempt " + std::to_string(a.attempt) + " of " +
                                  Describe(key) + " has no round record");
    }
    if (!seen_attempts.emplace(a.scenario, a.method, a.variant, a.seed, a.attempt).second) {
      throw std::invalid_argument("attempts: attempt " + std::to_string(a.attempt) + " of " +
                                  Describe(key) + " appears twice");
    }
    ++it->second.first;
    if (a.success()) ++it->second.second;
    Acc& acc = cells[{a.scenario, a.method, a.variant}];
    CellSummary& c = acc.cell;
    ++c.attempts;
    if (a.success()) ++c.successes;
    ++c.outcomes[a.outcome];
    acc.plan_ms.push_back(a.plan_ms);
    acc.render_ms.push_back(a.render_ms);
    acc.trial_ms.push_back(a.trial_ms);
    acc.settle_ms.push_back(a.settle_ms);
  }
  for (const auto& [key, count] : counted) {
    const RoundRecord& r = *by_key.at(key);
    if (count.first != r.attempts || count.second != r.successes) {
      throw std::invalid_argument(
          "rounds: " + Describe(key) + " lists " + std::to_string(r.attempts) + " attempts and " +
          std::to_string(r.successes) + " successes, the attempt records " +
          std::to_string(count.first) + " and " + std::to_string(count.second));
    }
  }

  auto sum = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += std::isfinite(x) ? x : 0.0;
    return s;
  };
  auto mean = [&](const std::vector<double>& v) {
    return v.empty() ? std::numeric_limits<double>::quiet_NaN() : sum(v) / v.size();
  };
  SweepSummary summary;
  for (auto& [key, acc] : cells) {
    CellSummary& c = acc.cell;
    c.gsr = c.attempts > 0 ? static_cast<double>(c.successes) / c.attempts
                           : std::numeric_limits<double>::quiet_NaN();
    c.gsr_ci95 = WilsonInterval(c.successes, c.attempts);
    c.dr = c.placed > 0 ? static_cast<double>(c.removed) / c.placed
                        : std::numeric_limits<double>::quiet_NaN();
    c.plan_ms_mean = mean(acc.plan_ms);
    c.plan_ms_p95 = NearestRankQuantile(acc.plan_ms, 0.95);
    c.render_ms_mean = mean(acc.render_ms);
    c.trial_ms_mean = mean(acc.trial_ms);
    c.settle_ms_mean = mean(acc.settle_ms);
    c.populate_ms_mean = mean(acc.populate_ms);
    c.populate_ms_total = sum(acc.populate_ms);
    c.render_ms_total = sum(acc.render_ms);
    c.plan_ms_total = sum(acc.plan_ms);
    c.trial_ms_total = sum(acc.trial_ms);
    c.settle_ms_total = sum(acc.settle_ms);
    summary.cells.push_back(std::move(c));
  }
  return summary;
}

json SummaryToJson(const SweepSummary& summary) {
  json cells = json::array();
  json timing = json::object();
  for (const CellSummary& c : summary.cells) {
    cells.push_back({{"scenario", c.scenario},
                     {"method", c.method},
                     {"variant", c.variant},
                     {"rounds", c.rounds},
                     {"attempts", c.attempts},
                     {"successes", c.successes},
                     {"gsr", Number(c.gsr)},
                     {"gsr_ci95", json::array({c.gsr_ci95.low, c.gsr_ci95.high})},
                     {"placed", c.placed},
                     {"removed", c.removed},
                     {"fell_out", c.fell_out},
                     {"left", c.left},
                     {"dr", Number(c.dr)},
                     {"outcomes", c.outcomes},
                     {"stops", c.stops}});
    timing[c.scenario + "/" + c.method + "/" + c.variant] = {
        {"plan_ms_mean", Number(c.plan_ms_mean)},
        {"plan_ms_p95", Number(c.plan_ms_p95)},
        {"render_ms_mean", Number(c.render_ms_mean)},
        {"trial_ms_mean", Number(c.trial_ms_mean)},
        {"settle_ms_mean", Number(c.settle_ms_mean)},
        {"populate_ms_mean", Number(c.populate_ms_mean)},
        {"total_ms",
         {{"populate", c.populate_ms_total},
          {"render", c.render_ms_total},
          {"plan", c.plan_ms_total},
          {"trial", c.trial_ms_total},
          {"settle", c.settle_ms_total}}}};
  }
  return {{"cells", cells}, {"timing", timing}};
}

std::string SummaryToMarkdown(const SweepSummary& summary) {
  std::ostringstream s;
  s << "# Sweep summary\n\n";
  if (summary.cells.empty()) {
    s << "No rounds.\n\n" << kTimingHeading << "\n\nNo attempts.\n";
    return s.str();
  }
  s << "| scenario | method | variant | rounds | attempts | successes | GSR | GSR 95 % CI | "
       "placed | removed | fell out | left | DR |\n"
       "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const CellSummary& c : summary.cells) {
    s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " | "
      << c.rounds << " | " << c.attempts << " | " << c.successes << " | " << Percent(c.gsr) << " | "
      << Fixed(100.0 * c.gsr_ci95.low, 1) << "–" << Fixed(100.0 * c.gsr_ci95.high, 1) << " % | "
      << c.placed << " | " << c.removed << " | " << c.fell_out << " | " << c.left << " | "
      << Percent(c.dr) << " |\n";
  }
  s << "\nGSR = successful grasps / attempts, with the 95 % Wilson score interval; DR = objects "
       "removed by grasps / objects placed (in the container when the round began). Variant: the "
       "GMM mode of DBP (evaluator.gmm_mode), \"-\" for methods without a mixture.\n\n";

  std::set<std::string> outcome_names, stop_names;
  for (const CellSummary& c : summary.cells) {
    for (const auto& o : c.outcomes) outcome_names.insert(o.first);
    for (const auto& o : c.stops) stop_names.insert(o.first);
  }
  auto table = [&](const std::string& title, const std::vector<std::string>& columns,
                   auto counts_of) {
    s << "## " << title << "\n\n| scenario | method | variant |";
    for (const std::string& k : columns) s << " " << Cell(k) << " |";
    s << "\n|---|---|---|";
    for (std::size_t i = 0; i < columns.size(); ++i) s << "---:|";
    s << "\n";
    for (const CellSummary& c : summary.cells) {
      const std::map<std::string, int64_t>& counts = counts_of(c);
      s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " |";
      for (const std::string& k : columns) {
        const auto it = counts.find(k);
        s << " " << (it == counts.end() ? 0 : it->second) << " |";
      }
      s << "\n";
    }
    s << "\n";
  };
  if (!outcome_names.empty()) {
    table("Failure taxonomy (attempts per outcome)",
          OrderedKeys(outcome_names, CanonicalOutcomes()),
          [](const CellSummary& c) -> const std::map<std::string, int64_t>& { return c.outcomes; });
  }
  table("Round ends (rounds per stop reason)",
        OrderedKeys(stop_names, {"empty", "no_grasp", "consecutive_failures", "max_attempts"}),
        [](const CellSummary& c) -> const std::map<std::string, int64_t>& { return c.stops; });

  s << kTimingHeading << "\n\n"
    << "Wall-clock times in milliseconds (they vary between runs and machines). Plan: the "
       "planner call (for external planners, the whole call: files, process, answer); p95 by "
       "the nearest-rank rule. Populate: dropping and settling the scene, per round.\n\n"
    << "| scenario | method | variant | plan mean | plan p95 | render mean | trial mean | "
       "settle mean | populate mean |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n";
  for (const CellSummary& c : summary.cells) {
    s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " | "
      << Fixed(c.plan_ms_mean, 1) << " | " << Fixed(c.plan_ms_p95, 1) << " | "
      << Fixed(c.render_ms_mean, 1) << " | " << Fixed(c.trial_ms_mean, 1) << " | "
      << Fixed(c.settle_ms_mean, 1) << " | " << Fixed(c.populate_ms_mean, 1) << " |\n";
  }
  return s.str();
}

// ---------------------------------------------------------------------------------------------
// Preparing and running

std::string DefaultPlannerConfigPath(const Scenario& scenario) {
  const fs::path path =
      fs::path(DBP_SCENARIOS_DIR).parent_path() / "planners" / (scenario.name + ".yaml");
  std::error_code ec;
  return fs::is_regular_file(path, ec) ? path.string() : std::string();
}

SweepPlan PrepareSweep(const SweepOptions& options) {
  options.Validate();
  SweepPlan plan;
  plan.options = options;
  plan.scenario = LoadScenario(options.scenario);
  if (!plan.scenario.source.empty()) plan.scenario_text = ReadFileBytes(plan.scenario.source);

  PlannerOptions planner;
  if (!plan.scenario.planner_yaml.empty()) {
    const std::string where =
        (plan.scenario.source.empty() ? plan.scenario.name : plan.scenario.source) +
        " (planner section)";
    planner = ParsePlannerConfig(plan.scenario.planner_yaml, where);
  }
  std::string config = options.config_path;
  if (config.empty()) config = DefaultPlannerConfigPath(plan.scenario);
  if (!config.empty()) planner = LoadPlannerConfig(config, planner);
  plan.config_source = config;
  plan.planner = planner;
  plan.noise.models = ParseNoiseModels(options.noise, "--noise");

  std::vector<std::string> modes = options.gmm_modes;
  if (modes.empty()) modes.push_back(ToString(planner.evaluator.gmm_mode));
  for (const std::string& text : options.methods) {
    const MethodSpec spec = ParseMethodSpec(text, "--method");
    // The mixture matters to DBP-like methods and to external planners (whose {config} has it).
    const bool has_mixture =
        spec.external ||
        (!spec.oracle && spec.method != Method::kPca && spec.method != Method::kRandom);
    for (const std::string& mode : has_mixture ? modes : std::vector<std::string>{"-"}) {
      SweepPlan::Cell cell;
      cell.method = spec;
      cell.variant = mode;
      cell.round.planner = planner;
      if (!spec.external && !spec.oracle) cell.round.planner.method = spec.method;
      if (has_mixture) cell.round.planner.evaluator.gmm_mode = ParseGmmMode(mode, "--gmm");
      cell.round.noise = plan.noise;
      cell.round.max_attempts = options.max_attempts;
      cell.round.max_consecutive_failures = options.max_consecutive_failures;
      cell.round.failure_memory = options.failure_memory;
      cell.round.avoid_radius_m = options.avoid_radius_m;
      if (spec.oracle) cell.round.planner_label = kOracleMethod;
      cell.round.trial.on_descent_contact = ParseDescentContactPolicy(options.descent, "--descent");
      cell.round.trial.push_force_limit_n = options.push_force_limit_n;
      cell.round.Validate();
      plan.cells.push_back(std::move(cell));
    }
  }
  std::sort(plan.cells.begin(), plan.cells.end(),
            [](const SweepPlan::Cell& a, const SweepPlan::Cell& b) {
              return std::tie(a.method.name, a.variant) < std::tie(b.method.name, b.variant);
            });
  plan.seeds = ShardSeeds(options.seeds, options.shard);
  return plan;
}

namespace {

struct TaskOutput {
  std::vector<AttemptRecord> attempts;
  RoundRecord round;
};

std::string TypeName(const Scene& scene, int id) {
  if (id < 1 || id > static_cast<int>(scene.objects.size())) return "";
  return scene.objects[id - 1].name;
}

// A seed's scene after dropping and settling, shared by every planner of that seed.
struct PopulatedScene {
  Scene scene;
  WorldSnapshot snapshot;
  PopulateReport report;
  double populate_ms = 0.0;
};

PopulatedScene Populate(const SweepPlan& plan, uint64_t seed) {
  PopulatedScene p;
  p.scene = BuildScene(plan.scenario, seed);
  World world(p.scene);
  const auto t0 = Clock::now();
  p.report = world.Populate(seed);
  p.snapshot = world.Snapshot();
  p.populate_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return p;
}

// `text` with every character but letters, digits, '-' and '.' replaced by '_'.
std::string FileNamePart(const std::string& text) {
  std::string out = text;
  for (char& ch : out) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '-' || ch == '.';
    if (!ok) ch = '_';
  }
  return out.empty() ? "_" : out;
}

// One round of `cell` on the populated scene, in a World of its own restored from the snapshot
// (World::Restore gives bit-identical poses, and RunRound rebuilds the dynamics world before every
// trial anyway, so this is the round `dbp-sim trial` runs on a freshly populated world).
// `populate_share_ms` is this round's share of the populate time.
TaskOutput RunCell(const SweepPlan& plan, const SweepPlan::Cell& cell, uint64_t seed,
                   const PopulatedScene& populated, double populate_share_ms,
                   const GripperModel& gripper) {
  const auto t0 = Clock::now();
  World world(populated.scene);
  world.Restore(populated.snapshot);
  const double restore_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const Scene& scene = populated.scene;
  const PopulateReport& populate = populated.report;
  const double populate_ms = populate_share_ms + restore_ms;

  RoundOptions round_options = cell.round;
  if (!plan.options.frames_dir.empty()) {
    const std::string stem =
        FileNamePart(plan.scenario.name) + "_" + FileNamePart(cell.method.name) + "_" +
        FileNamePart(cell.variant) + "_s" + std::to_string(seed) + "_a";
    const std::string dir = plan.options.frames_dir;
    round_options.on_attempt = [stem, dir](const Attempt& a, const Frame& frame,
                                           const PlanResult& result) {
      const std::string path = (std::filesystem::path(dir) /
                                (stem + std::to_string(a.index) + "_" +
                                 ToString(a.trial.outcome) + ".png"))
                                   .string();
      const cv::Mat image = DrawOverlay(frame.depth_m, frame.intrinsics, result);
      if (!cv::imwrite(path, image)) throw IoError(path + ": could not write the frame");
    };
  }
  if (cell.method.oracle) {
    round_options.plan_function =
        OraclePlanFunction(world, gripper, OracleOptionsFor(round_options.trial));
  }
  RoundResult round;
  std::vector<ExternalPlanResult> calls;
  if (cell.method.external) {
    ExternalRoundResult r = RunExternalRound(world, gripper, round_options, cell.method.command,
                                             plan.options.external, seed);
    round = std::move(r.round);
    calls = std::move(r.calls);
  } else {
    round = RunRound(world, gripper, round_options, seed);
  }

  TaskOutput out;
  RoundRecord& rr = out.round;
  rr.scenario = plan.scenario.name;
  rr.method = cell.method.name;
  rr.variant = cell.variant;
  rr.seed = seed;
  rr.stop = ToString(round.stop);
  rr.message = round.message;
  rr.dropped = static_cast<int>(scene.objects.size());
  rr.fell_out_populate = static_cast<int>(populate.settle.removed_ids.size());
  rr.populate_settled = populate.settle.settled;
  rr.placed = round.objects_at_start;
  rr.attempts = static_cast<int>(round.attempts.size());
  rr.successes = round.successes;
  rr.left = round.objects_left;
  rr.populate_ms = populate_ms;
  for (std::size_t i = 0; i < round.attempts.size(); ++i) {
    const Attempt& a = round.attempts[i];
    AttemptRecord r;
    r.scenario = rr.scenario;
    r.method = rr.method;
    r.variant = rr.variant;
    r.seed = seed;
    r.attempt = a.index;
    r.objects_before = a.objects_before;
    const bool planner_failed = i < calls.size() && calls[i].failure != PlannerFailure::kNone;
    if (planner_failed) {
      r.outcome = ToString(calls[i].failure);
      r.reason = calls[i].reason;
    } else {
      r.outcome = ToString(a.trial.outcome);
      r.reason = a.trial.reason;
      r.has_grasp = true;
      r.grasp = a.grasp;
      r.world_grasp = a.world_grasp;
      r.target_id = a.target_id;
      r.target_type = TypeName(scene, a.target_id);
      if (a.trial.outcome == TrialOutcome::kSuccess) r.held_ids = a.trial.held_ids;
      for (int id : r.held_ids) r.held_types.push_back(TypeName(scene, id));
      for (int id : a.removed_ids) {
        if (std::find(r.held_ids.begin(), r.held_ids.end(), id) == r.held_ids.end()) {
          r.fell_out_ids.push_back(id);
        }
      }
      r.trial_steps = a.trial.steps;
      r.settle_steps = a.settle_steps;
    }
    r.render_ms = a.render_ms;
    r.plan_ms = a.plan_ms;
    r.trial_ms = a.trial_ms;
    r.settle_ms = a.settle_ms;
    rr.removed += static_cast<int>(r.held_ids.size());
    rr.fell_out += static_cast<int>(r.fell_out_ids.size());
    out.attempts.push_back(std::move(r));
  }
  if (rr.placed != rr.removed + rr.fell_out + rr.left) {
    throw std::logic_error("sweep: " + rr.scenario + " / " + rr.method + " / seed " +
                           std::to_string(seed) + ": placed " + std::to_string(rr.placed) +
                           " != removed " + std::to_string(rr.removed) + " + fell out " +
                           std::to_string(rr.fell_out) + " + left " + std::to_string(rr.left));
  }
  return out;
}

}  // namespace

SweepResult RunSweep(const SweepPlan& plan, const ProgressCallback& progress) {
  const auto start = Clock::now();
  SweepResult result;
  const std::size_t rounds = plan.seeds.size() * plan.cells.size();
  if (rounds == 0) return result;
  if (!plan.options.frames_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(plan.options.frames_dir, ec);
    if (ec || !std::filesystem::is_directory(plan.options.frames_dir)) {
      throw IoError(plan.options.frames_dir + ": cannot create the frames directory: " +
                    ec.message());
    }
  }
  // One gripper model for every worker: plain data, only read.
  const GripperModel gripper = SceneGripper(BuildScene(plan.scenario, plan.seeds.front()));

  // With at least as many seeds as workers, a task is a seed: populate it once, then run every
  // cell on a copy. With fewer, a task is a (seed, cell) pair that populates its own copy, so
  // that every worker has work. Both give the same records.
  const std::size_t cells = plan.cells.size();
  const bool per_seed = plan.seeds.size() >= static_cast<std::size_t>(plan.options.jobs);
  const std::size_t tasks = per_seed ? plan.seeds.size() : rounds;

  std::vector<TaskOutput> outputs(rounds);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::exception_ptr error;
  SweepProgress state;
  state.rounds_total = static_cast<int>(rounds);

  auto finished = [&](std::size_t index) {
    std::lock_guard<std::mutex> lock(mutex);
    ++state.rounds_done;
    state.attempts_done += static_cast<int64_t>(outputs[index].attempts.size());
    state.elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
    if (progress) progress(state);
  };
  auto worker = [&]() {
    while (!stop.load()) {
      const std::size_t task = next.fetch_add(1);
      if (task >= tasks) return;
      try {
        if (per_seed) {
          const uint64_t seed = plan.seeds[task];
          const PopulatedScene populated = Populate(plan, seed);
          for (std::size_t c = 0; c < cells && !stop.load(); ++c) {
            const std::size_t index = task * cells + c;
            outputs[index] = RunCell(plan, plan.cells[c], seed, populated,
                                     populated.populate_ms / cells, gripper);
            finished(index);
          }
        } else {
          // Seed-major order: the methods of one scene run close together.
          const uint64_t seed = plan.seeds[task / cells];
          const PopulatedScene populated = Populate(plan, seed);
          outputs[task] = RunCell(plan, plan.cells[task % cells], seed, populated,
                                  populated.populate_ms, gripper);
          finished(task);
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        stop.store(true);
        return;
      }
    }
  };
  const int threads = static_cast<int>(std::min<std::size_t>(plan.options.jobs, tasks));
  if (threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(worker);
    for (std::thread& t : pool) t.join();
  }
  if (error) std::rethrow_exception(error);

  for (TaskOutput& o : outputs) {
    result.rounds.push_back(std::move(o.round));
    for (AttemptRecord& a : o.attempts) result.attempts.push_back(std::move(a));
  }
  SortRecords(&result.attempts, &result.rounds);
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

namespace {

json RoundSettings(const SweepOptions& o) {
  return {{"max_attempts", o.max_attempts},
          {"max_consecutive_failures", o.max_consecutive_failures},
          {"failure_memory", o.failure_memory},
          {"avoid_radius_m", o.avoid_radius_m}};
}

// What merge compares between runs of the same scenario.
json Settings(const SweepPlan& plan, const std::string& version) {
  return {{"scenario", plan.scenario.name},
          {"version", version},
          {"scenario_hash", Fingerprint(plan.scenario_text)},
          {"planner_yaml", ToYaml(plan.planner)},
          {"noise", plan.options.noise},
          {"round", RoundSettings(plan.options)},
          {"trial",
           {{"descent", plan.options.descent},
            {"push_force_limit_n", plan.options.push_force_limit_n}}},
          {"external", {{"timeout_s", plan.options.external.timeout_s}}}};
}

}  // namespace

json RunInfo(const SweepPlan& plan, const SweepResult& result, const std::string& command,
             const std::string& version) {
  json methods = json::array(), variants = json::array();
  for (const std::string& m : plan.options.methods) methods.push_back(m);
  for (const SweepPlan::Cell& c : plan.cells) {
    variants.push_back({{"method", c.method.name}, {"variant", c.variant}});
  }
  const std::size_t attempts = result.attempts.size();
  return {{"tool", "dbp-sim run"},
          {"version", version},
          {"command", command},
          {"scenario", plan.scenario.name},
          {"scenario_source", plan.scenario.source},
          {"scenario_hash", Fingerprint(plan.scenario_text)},
          {"seeds", {{"first", plan.options.seeds.first}, {"last", plan.options.seeds.last}}},
          {"shard", {{"index", plan.options.shard.index}, {"count", plan.options.shard.count}}},
          {"seed_list", plan.seeds},
          {"methods", methods},
          {"gmm_modes", plan.options.gmm_modes},
          {"variants", variants},
          {"noise", plan.options.noise},
          {"config_source", plan.config_source},
          {"planner_yaml", ToYaml(plan.planner)},
          {"round", RoundSettings(plan.options)},
          {"trial",
           {{"descent", plan.options.descent},
            {"push_force_limit_n", plan.options.push_force_limit_n}}},
          {"external", {{"timeout_s", plan.options.external.timeout_s}}},
          {"jobs", plan.options.jobs},
          {"wall_time_s", result.wall_time_s},
          {"rounds", result.rounds.size()},
          {"attempts", attempts},
          {"attempts_per_s", Number(result.wall_time_s > 0 ? attempts / result.wall_time_s : 0.0)},
          {"settings", json::array({Settings(plan, version)})}};
}

void WriteSweepOutputs(const std::string& dir, const std::vector<AttemptRecord>& attempts_in,
                       const std::vector<RoundRecord>& rounds_in, const json& run_info) {
  std::vector<AttemptRecord> attempts = attempts_in;
  std::vector<RoundRecord> rounds = rounds_in;
  SortRecords(&attempts, &rounds);
  const SweepSummary summary = Summarize(attempts, rounds);

  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) {
    throw IoError(dir + ": cannot create the output directory" +
                  (ec ? " (" + ec.message() + ")" : std::string(" (a file is in the way)")));
  }
  const fs::path d(dir);
  std::string lines;
  for (const AttemptRecord& a : attempts) lines += ToJson(a).dump() + "\n";
  WriteFileBytes((d / "attempts.jsonl").string(), lines);
  lines.clear();
  for (const RoundRecord& r : rounds) lines += ToJson(r).dump() + "\n";
  WriteFileBytes((d / "rounds.jsonl").string(), lines);
  WriteFileBytes((d / "summary.json").string(), SummaryToJson(summary).dump(2) + "\n");
  WriteFileBytes((d / "summary.md").string(), SummaryToMarkdown(summary));
  WritePlots(dir, summary);
  WriteFileBytes((d / "run.json").string(), run_info.dump(2) + "\n");
}

SweepDir ReadSweepDir(const std::string& dir) {
  const fs::path d(dir);
  std::error_code ec;
  if (!fs::is_directory(d, ec)) throw IoError(dir + ": not a directory (expected a sweep's --out)");
  SweepDir out;
  out.path = dir;
  const fs::path run_path = d / "run.json";
  out.run = ParseJsonText(ReadTextFile(run_path), run_path.string());
  if (!out.run.is_object())
    throw std::invalid_argument(run_path.string() + ": expected a JSON object");
  out.attempts = ReadJsonLines<AttemptRecord>(d / "attempts.jsonl", AttemptRecordFromJson);
  out.rounds = ReadJsonLines<RoundRecord>(d / "rounds.jsonl", RoundRecordFromJson);
  return out;
}

SweepResult MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                        const std::string& command, const std::string& version) {
  if (dirs.empty()) throw std::invalid_argument("merge: give at least one sweep directory");
  // Settings per scenario, and which directory they came from.
  std::map<std::string, std::pair<json, std::string>> settings;
  std::map<RoundKey, std::string> owner;
  SweepResult merged;
  json merged_from = json::array();
  for (const std::string& dir : dirs) {
    SweepDir in = ReadSweepDir(dir);
    const std::string run_path = (fs::path(dir) / "run.json").string();
    const auto list = in.run.find("settings");
    if (list == in.run.end() || !list->is_array()) {
      throw std::invalid_argument(run_path + ": settings: missing (not a dbp-sim run directory?)");
    }
    for (const json& s : *list) {
      if (!s.is_object() || !s.contains("scenario") || !s["scenario"].is_string()) {
        throw std::invalid_argument(run_path + ": settings: each entry needs a scenario name");
      }
      const std::string scenario = s["scenario"].get<std::string>();
      const auto it = settings.find(scenario);
      if (it == settings.end()) {
        settings.emplace(scenario, std::make_pair(s, dir));
        continue;
      }
      for (const auto& [key, value] : it->second.first.items()) {
        const auto other = s.find(key);
        if (other == s.end() || *other != value) {
          throw std::invalid_argument("merge: " + dir + " and " + it->second.second + " ran " +
                                      scenario + " with different settings: " + key + " is " +
                                      (other == s.end() ? std::string("missing") : other->dump()) +
                                      " in " + dir + " but " + value.dump() + " in " +
                                      it->second.second);
        }
      }
    }
    for (const RoundRecord& r : in.rounds) {
      const auto [it, fresh] = owner.emplace(KeyOf(r), dir);
      if (!fresh) {
        throw std::invalid_argument("merge: the round " + Describe(KeyOf(r)) + " is in both " +
                                    it->second + " and " + dir);
      }
      if (settings.find(r.scenario) == settings.end()) {
        throw std::invalid_argument(run_path + ": settings: no entry for scenario " + r.scenario +
                                    " of its rounds");
      }
    }
    for (AttemptRecord& a : in.attempts) merged.attempts.push_back(std::move(a));
    for (RoundRecord& r : in.rounds) merged.rounds.push_back(std::move(r));
    merged_from.push_back({{"dir", dir}, {"run", in.run}});
  }
  SortRecords(&merged.attempts, &merged.rounds);
  Summarize(merged.attempts, merged.rounds);  // checks that every attempt has its round

  json all_settings = json::array();
  for (const auto& entry : settings) all_settings.push_back(entry.second.first);
  const json run = {{"tool", "dbp-sim merge"},
                    {"version", version},
                    {"command", command},
                    {"rounds", merged.rounds.size()},
                    {"attempts", merged.attempts.size()},
                    {"settings", all_settings},
                    {"merged_from", merged_from}};
  WriteSweepOutputs(out_dir, merged.attempts, merged.rounds, run);
  return merged;
}

}  // namespace dbp::sim
