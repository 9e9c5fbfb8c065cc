// The clutter-removal round: render -> plan -> trial -> remove the grasped object -> settle, until
// the container is empty, the planner finds nothing, too many failures in a row, or a maximum
// number of attempts. This is how the paper's experiments count success (Sec. 3: attempts until
// the bin is cleared, success rate = successful grasps / attempts).
//
// Frames and units as in world.h and trial.h: the planner's grasp is in the camera frame C and is
// converted to the world with the scene camera's X_WC (ToWorldGrasp).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dbp/planner.h"
#include "dbp/sim/failure_memory.h"
#include "dbp/sim/gripper.h"
#include "dbp/sim/noise.h"
#include "dbp/sim/trial.h"
#include "dbp/sim/world.h"

namespace dbp::sim {

struct Attempt;

struct RoundOptions {
  /// The planner (method dbp, pca or random, and every stage's options). Its `seed` is replaced
  /// per attempt by one derived from the round's seed (the Random baseline draws a new angle each
  /// attempt). Default: PlannerOptions() (the paper's bin parameters).
  PlannerOptions planner;
  /// The grasp trial. Its reach_xy_m is set to the container's interior by the round (unless the
  /// caller set it). Default: TrialOptions().
  TrialOptions trial;
  /// Depth noise applied to every rendered frame before planning (seeded per attempt from the
  /// round's seed). Default: none.
  NoiseOptions noise;
  /// Most grasp attempts, in [1, 100000]. Default 100: more than twice the 45 objects of the bin.
  int max_attempts = 100;
  /// Stop after this many failed attempts in a row, in [1, 100000]. Default 3 (the issue).
  int max_consecutive_failures = 3;
  /// Give the planner the empty container as its background (rendered once per round by the scene
  /// camera, without noise), so that pixels of the bare floor are never kept (planner option
  /// filter.background_tolerance_m). Not in the paper, whose bins were full: without it, the
  /// floor fills the top p % of the pixels once few objects are left. Default true.
  bool use_background = true;
  /// Rebuild the dynamics world (a fresh solver and broadphase, World::Rebuild) before every
  /// trial, so each trial depends only on the object poses and velocities, not on cached
  /// contacts (SIM-NOTES). Default true.
  bool rebuild_before_trial = true;
  /// Failure memory: after a failed attempt, its grasp point (p_CG) becomes a place the next
  /// plans keep away from (PlanInput::avoid, radius avoid_radius_m) until it is forgotten
  /// (`forget`: once the depth around it has changed, failure_memory.h). Without it a
  /// deterministic planner proposes the same failing grasp until the round gives up. Not in the
  /// paper. Default false.
  bool failure_memory = false;
  /// When a remembered place is forgotten. Default ForgetOptions(): at a success, if the depth
  /// within 5 cm of it has changed since its failed plan's frame.
  ForgetOptions forget;
  /// Radius of a remembered place [m], in (0, 1]. Default 0.02: a failed grasp's centre moves by
  /// a few millimetres when the scene settles again, and 20 mm keeps the planner off a 40 mm
  /// bottle it failed on without ruling out a neighbour.
  double avoid_radius_m = 0.02;
  /// If set, called after each attempt's trial (before the settle) with the attempt, the frame
  /// the planner saw (noise applied) and the planner's whole result, e.g. to save pictures.
  /// Called on the thread that runs the round. Default: none.
  std::function<void(const Attempt&, const Frame&, const PlanResult&)> on_attempt;
  /// If set, plans instead of dbp::Plan, with the same input and the options above (their seed
  /// set per attempt): a user's own planner in the same physics, without a process per attempt
  /// (external.h runs one as a command). It must return kOk with at least one grasp, or kNoGrasp,
  /// which ends the round. Default: none (dbp::Plan).
  std::function<PlanResult(const PlanInput&, const PlannerOptions&)> plan_function;
  /// The planner's name in the round's JSON and summary (e.g. "oracle" for a plan_function).
  /// Empty (default) = ToString(planner.method).
  std::string planner_label;

  /// Throws std::invalid_argument naming the field ("round.<field>", or the planner's/trial's own
  /// field names) and the bad value.
  void Validate() const;
};

/// Why a round ended.
enum class RoundStop {
  kEmpty,                ///< no object left in the container
  kNoGrasp,              ///< the planner found nothing to grasp
  kConsecutiveFailures,  ///< max_consecutive_failures failed attempts in a row
  kMaxAttempts,          ///< max_attempts reached
};
/// "empty", "no_grasp", "consecutive_failures", "max_attempts".
const char* ToString(RoundStop stop);

/// One attempt of a round.
struct Attempt {
  int index = 0;                 ///< 0-based
  Grasp grasp;                   ///< the planner's best grasp (camera frame)
  WorldGrasp world_grasp;        ///< the same in the world
  /// The object under the grasp centre in the id image (0 = none: container or a gap).
  int target_id = 0;
  TrialResult trial;
  /// Objects taken out after the attempt: the held ones (success), then any that left the
  /// container while settling.
  std::vector<int> removed_ids;
  int objects_before = 0;        ///< objects present when the frame was rendered
  double render_ms = 0.0;        ///< wall-clock times [ms] (not deterministic)
  double plan_ms = 0.0;
  double trial_ms = 0.0;
  double settle_ms = 0.0;
  int settle_steps = 0;          ///< physics steps of the settle after the attempt
};

/// A whole round.
struct RoundResult {
  RoundStop stop = RoundStop::kEmpty;
  std::string message;           ///< why it stopped (the planner's message for kNoGrasp)
  Method method = Method::kDbp;
  std::string planner_label;     ///< RoundOptions::planner_label, or ToString(method)
  uint64_t seed = 0;
  std::vector<Attempt> attempts;
  int objects_at_start = 0;      ///< objects present when the round began
  int objects_left = 0;          ///< objects present when it ended
  int successes = 0;
  /// successes / attempts (0 when there was no attempt).
  double SuccessRate() const;
};

/// The gripper of a scene: Scene::gripper_urdf, or the bundled one when empty.
GripperModel SceneGripper(const Scene& scene);

/// Runs a clutter-removal round on `world` (already populated and settled) with the scene's
/// camera. `seed` fixes the noise and the Random baseline. Deterministic: the same world state,
/// options and seed give the same attempts and outcomes (timings apart). Throws
/// std::invalid_argument for invalid options.
RoundResult RunRound(World& world, const GripperModel& gripper, const RoundOptions& options,
                     uint64_t seed);

/// The JSON form of a trial result:
/// {"outcome", "reason", "held_ids", "descent_blocked", "start_z_m", "target_z_m", "stop_z_m",
///  "gap_after_close_m", "gap_at_end_m", "descent_checks", "steps", "wall_time_ms",
///  "contacts": [{"part": "palm"|"left_finger"|"right_finger", "other", "distance_m", "p_W"}]}
nlohmann::json ToJson(const TrialResult& trial);
/// The JSON form of a round (what `dbp-sim trial --json` writes):
/// {"method", "seed", "stop", "message", "objects_at_start", "objects_left", "successes",
///  "attempt_count", "success_rate",
///  "attempts": [{"index", "objects_before", "target_id", "removed_ids",
///                "grasp": {"center_px", "angle_deg", "width_m", "reach_depth_m", "score",
///                          "p_CG"}, "world_grasp": {"p_WG", "yaw_rad", "width_m"},
///                "trial": {...}, "timing_ms": {"render", "plan", "trial", "settle"},
///                "settle_steps"}]}
nlohmann::json ToJson(const RoundResult& round);

/// One line per attempt ("#3 success: lifted object 12 ...") and a closing summary line.
std::string Summary(const RoundResult& round);

}  // namespace dbp::sim
