// Sweep records: attempts.jsonl and rounds.jsonl lines, to and from JSON, and their order.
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

#include "experiment_internal.h"

namespace dbp::sim {
using namespace internal;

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
          {"populate_moving_ids", r.populate_moving_ids},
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
  // Records written before the field existed have none.
  if (j.contains("populate_moving_ids")) {
    r.populate_moving_ids = GetIntList(j, "populate_moving_ids", source);
  }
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

}  // namespace dbp::sim
