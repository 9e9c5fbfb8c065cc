#include "dbp/sim/round.h"

#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "dbp/sim/planner_gripper.h"

namespace dbp::sim {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// SplitMix64: decorrelates the per-attempt seeds derived from the round's seed.
uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t AttemptSeed(uint64_t round_seed, int attempt, uint64_t stream) {
  return Mix(Mix(round_seed ^ (stream * 0xD1B54A32D192ED03ull)) + static_cast<uint64_t>(attempt));
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

// Non-finite numbers become null (JSON has no inf/NaN).
nlohmann::json Number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

const char* PartKey(int part) {
  switch (part) {
    case kPalmUserIndex: return "palm";
    case kLeftFingerUserIndex: return "left_finger";
    case kRightFingerUserIndex: return "right_finger";
    default: return "gripper";
  }
}

}  // namespace

void RoundOptions::Validate() const {
  planner.Validate();
  trial.Validate();
  noise.Validate();
  if (max_attempts < 1 || max_attempts > 100000) {
    throw std::invalid_argument("round.max_attempts must be in [1, 100000], got " +
                                std::to_string(max_attempts));
  }
  ValidateAvoidRadius(avoid_radius_m, "round.avoid_radius_m");
  forget.Validate();
  if (max_consecutive_failures < 1 || max_consecutive_failures > 100000) {
    throw std::invalid_argument("round.max_consecutive_failures must be in [1, 100000], got " +
                                std::to_string(max_consecutive_failures));
  }
}

const char* ToString(RoundStop stop) {
  switch (stop) {
    case RoundStop::kEmpty: return "empty";
    case RoundStop::kNoGrasp: return "no_grasp";
    case RoundStop::kConsecutiveFailures: return "consecutive_failures";
    case RoundStop::kMaxAttempts: return "max_attempts";
  }
  return "unknown";
}

double RoundResult::SuccessRate() const {
  return attempts.empty() ? 0.0 : static_cast<double>(successes) / attempts.size();
}

GripperModel SceneGripper(const Scene& scene) {
  return LoadGripperUrdf(scene.gripper_urdf.empty() ? DefaultGripperUrdfPath()
                                                    : scene.gripper_urdf);
}

RoundResult RunRound(World& world, const GripperModel& gripper, const RoundOptions& options,
                     uint64_t seed) {
  options.Validate();
  RoundResult result;
  result.method = options.planner.method;
  result.planner_label =
      options.planner_label.empty() ? ToString(options.planner.method) : options.planner_label;
  result.seed = seed;
  result.objects_at_start = static_cast<int>(world.PresentIds().size());

  TrialOptions trial_options = options.trial;
  if (!trial_options.reach_xy_m) {
    const Eigen::AlignedBox3d interior = world.ContainerInterior();
    trial_options.reach_xy_m =
        Eigen::AlignedBox2d(interior.min().head<2>(), interior.max().head<2>());
  }
  const bool noisy = !options.noise.models.empty() &&
                     !(options.noise.models.size() == 1 &&
                       options.noise.models[0] == NoiseModel::kNone);

  cv::Mat background_m;
  if (options.use_background) {
    Scene empty = world.scene();
    empty.objects.clear();
    World bare(std::move(empty));
    background_m = bare.Render().depth_m;
  }

  int failures_in_a_row = 0;
  FailureMemory memory(options.failure_memory, options.avoid_radius_m, options.forget);
  for (int index = 0;; ++index) {
    const std::vector<int> present = world.PresentIds();
    if (present.empty()) {
      result.stop = RoundStop::kEmpty;
      result.message = "the container is empty";
      break;
    }
    if (index >= options.max_attempts) {
      result.stop = RoundStop::kMaxAttempts;
      result.message = "reached " + std::to_string(options.max_attempts) + " attempts";
      break;
    }

    Attempt attempt;
    attempt.index = index;
    attempt.objects_before = static_cast<int>(present.size());

    auto t0 = Clock::now();
    Frame frame = world.Render();
    if (noisy) frame.depth_m = ApplyNoise(frame.depth_m, options.noise, AttemptSeed(seed, index, 1));
    attempt.render_ms = MsSince(t0);

    PlanInput input;
    input.depth_m = frame.depth_m;
    input.intrinsics = frame.intrinsics;
    input.workspace.mask = frame.mask;
    input.background_m = background_m;
    memory.See(frame.depth_m);
    input.avoid = memory.places();
    PlannerOptions planner = options.planner;
    if (planner.method == Method::kDbpPlus) {  // DBP+ checks the URDF gripper against the depth
      planner.footprint =
          WorldFootprint(gripper, planner.footprint, world.ContainerInterior(), frame.X_WC);
    }
    planner.seed = AttemptSeed(seed, index, 2);
    t0 = Clock::now();
    const PlanResult plan =
        options.plan_function ? options.plan_function(input, planner) : Plan(input, planner);
    attempt.plan_ms = MsSince(t0);
    if (plan.status != PlanStatus::kOk || plan.grasps.empty()) {
      result.stop = RoundStop::kNoGrasp;
      result.message = "the planner found no grasp: " + plan.message;
      break;
    }
    attempt.grasp = plan.grasps.front();
    attempt.world_grasp = ToWorldGrasp(attempt.grasp, frame.X_WC);
    const int u = static_cast<int>(std::lround(attempt.grasp.center_px.x));
    const int v = static_cast<int>(std::lround(attempt.grasp.center_px.y));
    if (u >= 0 && v >= 0 && u < frame.ids.cols && v < frame.ids.rows) {
      attempt.target_id = frame.ids.at<uint16_t>(v, u);
    }

    if (options.rebuild_before_trial) world.Rebuild();
    t0 = Clock::now();
    attempt.trial = RunTrial(world.dynamics_world(), gripper, attempt.world_grasp, trial_options);
    attempt.trial_ms = MsSince(t0);
    if (options.on_attempt) options.on_attempt(attempt, frame, plan);

    if (attempt.trial.outcome == TrialOutcome::kSuccess) {
      for (int id : attempt.trial.held_ids) {
        world.RemoveObject(id);
        attempt.removed_ids.push_back(id);
      }
      ++result.successes;
      failures_in_a_row = 0;
    } else {
      ++failures_in_a_row;
    }
    memory.Record(attempt.trial.outcome == TrialOutcome::kSuccess, attempt.grasp.p_CG,
                  frame.depth_m, frame.intrinsics);
    t0 = Clock::now();
    const SettleReport settle = world.Settle();
    attempt.settle_ms = MsSince(t0);
    attempt.settle_steps = settle.steps;
    for (int id : settle.removed_ids) attempt.removed_ids.push_back(id);
    result.attempts.push_back(std::move(attempt));

    if (failures_in_a_row >= options.max_consecutive_failures) {
      result.stop = RoundStop::kConsecutiveFailures;
      result.message = std::to_string(failures_in_a_row) + " failed attempts in a row";
      break;
    }
  }
  result.objects_left = static_cast<int>(world.PresentIds().size());
  return result;
}

nlohmann::json ToJson(const TrialResult& t) {
  nlohmann::json contacts = nlohmann::json::array();
  for (const GripperContact& c : t.contacts) {
    contacts.push_back({{"part", PartKey(c.part)},
                        {"other", c.other},
                        {"distance_m", Number(c.distance_m)},
                        {"p_W", Vec(c.p_W)}});
  }
  return {{"outcome", ToString(t.outcome)},
          {"reason", t.reason},
          {"held_ids", t.held_ids},
          {"descent_blocked", t.descent_blocked},
          {"start_z_m", Number(t.start_z_m)},
          {"target_z_m", Number(t.target_z_m)},
          {"stop_z_m", Number(t.stop_z_m)},
          {"gap_after_close_m", Number(t.gap_after_close_m)},
          {"gap_at_end_m", Number(t.gap_at_end_m)},
          {"descent_checks", t.descent_checks},
          {"steps", t.steps},
          {"wall_time_ms", Number(t.wall_time_ms)},
          {"contacts", contacts}};
}

nlohmann::json ToJson(const RoundResult& r) {
  nlohmann::json attempts = nlohmann::json::array();
  for (const Attempt& a : r.attempts) {
    attempts.push_back(
        {{"index", a.index},
         {"objects_before", a.objects_before},
         {"target_id", a.target_id},
         {"removed_ids", a.removed_ids},
         {"grasp",
          {{"center_px", {a.grasp.center_px.x, a.grasp.center_px.y}},
           {"angle_deg", Number(a.grasp.angle_deg)},
           {"width_m", Number(a.grasp.width_m)},
           {"reach_depth_m", Number(a.grasp.reach_depth_m)},
           {"score", Number(a.grasp.score)},
           {"p_CG", Vec(a.grasp.p_CG)}}},
         {"world_grasp",
          {{"p_WG", Vec(a.world_grasp.p_WG)},
           {"yaw_rad", Number(a.world_grasp.yaw_rad)},
           {"width_m", Number(a.world_grasp.width_m)}}},
         {"trial", ToJson(a.trial)},
         {"timing_ms",
          {{"render", a.render_ms}, {"plan", a.plan_ms}, {"trial", a.trial_ms},
           {"settle", a.settle_ms}}},
         {"settle_steps", a.settle_steps}});
  }
  return {{"method", r.planner_label.empty() ? ToString(r.method) : r.planner_label},
          {"seed", r.seed},
          {"stop", ToString(r.stop)},
          {"message", r.message},
          {"objects_at_start", r.objects_at_start},
          {"objects_left", r.objects_left},
          {"successes", r.successes},
          {"attempt_count", r.attempts.size()},
          {"success_rate", r.SuccessRate()},
          {"attempts", attempts}};
}

std::string Summary(const RoundResult& r) {
  std::ostringstream s;
  for (const Attempt& a : r.attempts) {
    s << "#" << a.index << " " << ToString(a.trial.outcome);
    if (a.target_id > 0) s << " (aimed at object " << a.target_id << ")";
    s << ": " << a.trial.reason << "\n";
  }
  s.setf(std::ios::fixed);
  s.precision(1);
  s << (r.planner_label.empty() ? ToString(r.method) : r.planner_label.c_str()) << ": "
    << r.successes << "/" << r.attempts.size() << " successful ("
    << 100.0 * r.SuccessRate() << " %), " << r.objects_left << " of " << r.objects_at_start
    << " objects left; stopped: " << r.message << "\n";
  return s.str();
}

}  // namespace dbp::sim
