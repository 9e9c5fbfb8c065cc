// External planners: any grasp planner that runs as a command, tried in the same physics as the
// built-in methods (`dbp-sim run --method external:'COMMAND'`, or external:NAME=COMMAND to name
// the cell; experiment.h).
//
// For every attempt the sim writes the attempt's inputs into a fresh temporary directory, runs
// COMMAND through /bin/sh with the placeholders below replaced by those files' paths (each path
// shell-quoted), waits for it with a time-out, and reads the planner's answer back from {out}.
// The shell runs in the working directory of the process that runs the sweep (dbp-sim's), not in
// the temporary directory: relative paths in COMMAND are relative to where dbp-sim was started.
// Placeholders:
//
//   {depth}           depth as a 16-bit PNG in millimetres (0 = no reading); rounding to 1 mm
//   {depth_npy}       depth as an NPY float32 (H, W) array in metres, exactly the rendered values
//   {intrinsics}      intrinsics JSON {fx, fy, cx, cy, width, height} (pixels)
//   {mask}            workspace mask, 8-bit PNG, 255 = inside
//   {background}      the empty container's depth, 16-bit PNG in millimetres
//   {background_npy}  the same as NPY float32 in metres
//   {config}          the sweep's planner options as YAML (dbp::ToYaml), for `dbp plan --config`
//   {seed}            the attempt's planner seed (a decimal integer, not a path)
//   {avoid}           the places to avoid (failure memory, RoundOptions::failure_memory) as JSON
//                     {"frame": "camera", "places": [{"p_C_m": [x, y, z], "radius_m": r}]}
//                     (dbp/io.h LoadAvoidPlaces; `dbp plan --avoid FILE` reads it); an empty
//                     list when there are none
//   {out}             where the planner must write its JSON answer
//
// Only the files whose placeholders appear in COMMAND are written. COMMAND must contain {out} and
// one of {depth} or {depth_npy}. Other text in braces is left as it is.
//
// The answer (docs/experiments.md, docs/plan-answer.schema.json): the schema `dbp plan --json`
// writes, read by dbp::PlanResultFromJson (dbp/json.h says which fields are required), and
// consistent (CheckPlannerAnswer below: angle_deg against rotation, position_m against center_px
// and reach_depth_m). Exit status 0 with a JSON document in {out}, or exit status 3 (`dbp plan`'s
// "no grasp") with a document whose status is "no_grasp". A document whose status is "no_grasp"
// (or that lists no grasp) ends the round like a built-in planner finding nothing. Anything else
// is that attempt's failure, with the reason: the time-out (the whole process group is killed),
// another exit status or a signal, a missing, oversized, malformed or inconsistent {out}, a
// flood of output on stdout or stderr (killed at ExternalOptions::max_output_bytes), or a grasp
// the trial cannot take (see ToWorldGrasp in trial.h).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "dbp/sim/round.h"

namespace dbp::sim {

/// How external planners are run.
struct ExternalOptions {
  /// Longest time one planner call may take [s], in (0, 86400]. Default 120 s: four times a
  /// classic planner of about 20 s per call (whose 95th percentile was 31 s), and ample for one
  /// that loads a network per call (dbp plan takes about 20-50 ms). Calls that take more than
  /// kNearTimeoutFraction of it are counted (SweepProgress) so that a sweep can warn early.
  double timeout_s = 120.0;
  /// Largest file the planner may write as {out}, stdout or stderr [bytes], in [1024, 2^40].
  /// A planner that writes more is killed (with its process group) and the attempt is
  /// planner_bad_output. Default 64 MiB (an answer is a few kB).
  int64_t max_output_bytes = int64_t{64} << 20;
  /// Folder the per-attempt temporary directories are made in. Empty (default) = $TMPDIR, or
  /// /tmp when that is unset.
  std::string work_dir;
  /// Keep each attempt's directory (inputs, the answer, the command's stdout and stderr) instead
  /// of deleting it. Default false.
  bool keep_files = false;

  /// Throws std::invalid_argument naming the field ("external.<field>") and the bad value.
  void Validate() const;
};

/// A call that takes longer than this fraction of ExternalOptions::timeout_s is "close to the
/// time-out" (SweepProgress::external_slow_calls; dbp-sim run warns after the first).
constexpr double kNearTimeoutFraction = 0.5;

/// Why an external planner call failed.
enum class PlannerFailure {
  kNone,       ///< it answered (with a grasp, or with "no grasp")
  kTimeout,    ///< it ran longer than ExternalOptions::timeout_s and was killed
  kExit,       ///< it exited with a status other than 0 (or 3 with "no grasp"), or by a signal
  kBadOutput,  ///< {out} was missing, oversized, malformed or inconsistent, the planner flooded
               ///< stdout or stderr, or its best grasp is not a top-down grasp
};
/// "none", "planner_timeout", "planner_error", "planner_bad_output": the last three are the
/// attempt outcomes a sweep records for such failures.
const char* ToString(PlannerFailure failure);

/// Checks an external COMMAND: non-empty, with {out} and {depth} or {depth_npy}. Throws
/// std::invalid_argument naming `field` and the command otherwise.
void ValidateExternalCommand(const std::string& command, const std::string& field = "--method");

/// Replaces every known placeholder "{name}" of `command` by its value in `values` (used as
/// given: the caller quotes paths). Placeholders missing from `values` and unknown names are left
/// as they are.
std::string SubstitutePlaceholders(const std::string& command,
                                   const std::map<std::string, std::string>& values);

/// Quotes `text` for /bin/sh ('...' with embedded quotes escaped).
std::string ShellQuote(const std::string& text);

/// Tolerances of the consistency checks of an answer (GraspConsistencyProblems).
/// The closing direction of `rotation` (R_CG's first column x_G, on the image plane) against
/// `angle_deg`, both taken as lines (modulo 180 degrees) [deg]. A rotation written with the
/// gripper's axes as rows (R_GC instead of R_CG) mirrors the angle and fails it unless the angle
/// is 0 or 90 degrees, where the two are the same line.
constexpr double kAnswerAngleToleranceDeg = 1.0;
/// `position_m` against `center_px` back-projected through the intrinsics at `reach_depth_m`
/// (dbp::BackProject): across the optical axis [m] ...
constexpr double kAnswerLateralToleranceM = 0.002;
/// ... and along it: position_m's z against reach_depth_m [m].
constexpr double kAnswerDepthToleranceM = 0.001;

/// The consistency problems of one grasp of an answer, each naming the fields, the difference
/// and the tolerance ("grasps[0].angle_deg: 157.5 but rotation's closing axis x_G (its first
/// column) is at 22.5 degrees: 45 degrees apart, tolerance 1 ..."); empty if it is consistent.
/// `path` prefixes the field names ("grasps[0]"). Also reports a reach_depth_m or width_m that
/// is not > 0 and a closing axis with no component in the image plane.
std::vector<std::string> GraspConsistencyProblems(const Grasp& grasp, const Intrinsics& intrinsics,
                                                  const std::string& path);

/// Reads an external planner's answer and lists every problem at once: the schema problems
/// (dbp::PlanResultFromJson's collecting form, each naming the field and what was expected),
/// then, if there are none, every grasp's consistency problems. Returns what could be read; the
/// answer is valid iff nothing was appended to `problems`.
PlanResult CheckPlannerAnswer(const nlohmann::json& document, const Intrinsics& intrinsics,
                              std::vector<std::string>* problems);

/// One external planner call's inputs.
struct ExternalPlanInput {
  cv::Mat depth_m;  ///< CV_32FC1 [m], 0 = no reading
  Intrinsics intrinsics;
  cv::Mat mask;             ///< CV_8UC1 0/255, same size (may be empty: no {mask} then)
  cv::Mat background_m;     ///< CV_32FC1 [m] or empty (no {background} then)
  std::string config_yaml;  ///< the text {config} points to (may be empty)
  uint64_t seed = 0;        ///< {seed}
  std::vector<AvoidPlace> avoid;  ///< {avoid}
};

/// What one call gave.
struct ExternalPlanResult {
  PlannerFailure failure = PlannerFailure::kNone;
  /// The failure's reason (exit status and the tail of stderr, the time-out, the JSON error), or
  /// empty.
  std::string reason;
  /// The answer (status kNoGrasp with the planner's message when it found nothing). Only
  /// meaningful when failure is kNone.
  PlanResult plan;
  double wall_ms = 0.0;  ///< the whole call: writing the inputs, the command, reading {out} [ms]
  /// For a malformed or inconsistent answer, each problem (CheckPlannerAnswer); `reason` quotes
  /// the first few.
  std::vector<std::string> problems;
  /// The command as run: COMMAND with the placeholders replaced.
  std::string shell_command;
};

/// Runs `command` once on `input`. Never throws for what the command does (every failure becomes
/// a PlannerFailure); throws std::invalid_argument for an invalid command or options and
/// std::runtime_error when the temporary directory or an input file cannot be made.
ExternalPlanResult RunExternalPlanner(const std::string& command, const ExternalPlanInput& input,
                                      const ExternalOptions& options);

/// A round with an external planner: RoundResult as RunRound (round.h) gives it, plus per attempt
/// how the planner call went.
struct ExternalRoundResult {
  RoundResult round;
  /// Parallel to round.attempts. An attempt whose planner call failed has no trial (its
  /// `trial` is default-constructed, trial_ms and settle_ms are 0) and counts as a failed attempt
  /// towards max_consecutive_failures.
  std::vector<ExternalPlanResult> calls;
};

/// The empty container's depth [m] as RunExternalRound (and RunRound) renders it once per round:
/// the scene without its objects, without noise. Empty when options.use_background is false.
cv::Mat RenderBackground(const World& world, const RoundOptions& options);

/// The frame attempt `index` of a round with `seed` plans on: world.Render() with the round's
/// noise (options.noise) seeded as RunRound seeds it for that attempt.
Frame RenderAttemptFrame(World& world, const RoundOptions& options, uint64_t seed, int index);

/// The planner seed RunRound gives attempt `index` of a round with `seed` ({seed}).
uint64_t AttemptPlannerSeed(uint64_t seed, int index);

/// Everything RunExternalRound gives the planner at the round's first attempt on `world` as it is
/// (after World::Populate): the frame, the background, the config, the seed, no avoid places.
/// `dbp-sim render` and `dbp-sim check-external` write and run exactly this. When `frame` is
/// given it receives the whole frame (ids, camera pose).
ExternalPlanInput FirstAttemptInput(World& world, const RoundOptions& options, uint64_t seed,
                                    Frame* frame = nullptr);

/// RunRound (round.h) with `command` instead of dbp::Plan: the same rendering, noise, per-attempt
/// seeds ({seed} is the seed RunRound gives the built-in planner), background, rebuild, trial,
/// removal and settling, so that `dbp plan` run this way (on {depth_npy} and {background_npy})
/// gives the attempts `--method dbp` gives. `options.planner` is written to {config}
/// (method and all). Throws as RunRound and RunExternalPlanner do.
ExternalRoundResult RunExternalRound(World& world, const GripperModel& gripper,
                                     const RoundOptions& options, const std::string& command,
                                     const ExternalOptions& external, uint64_t seed);

}  // namespace dbp::sim
