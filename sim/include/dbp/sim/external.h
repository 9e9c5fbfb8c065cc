// External planners: any grasp planner that runs as a command, tried in the same physics as the
// built-in methods (`dbp-sim run --method external:'COMMAND'`).
//
// For every attempt the sim writes the attempt's inputs into a fresh temporary directory, runs
// COMMAND through /bin/sh with the placeholders below replaced by those files' paths (each path
// shell-quoted), waits for it with a time-out, and reads the planner's answer back from {out} in
// the schema `dbp plan --json` writes (dbp/json.h, PlanResultFromJson). Placeholders:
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
// The answer: exit status 0 with a JSON document in {out}, or exit status 3 (`dbp plan`'s "no
// grasp") with a document whose status is "no_grasp". A document whose status is "no_grasp" (or
// that lists no grasp) ends the round like a built-in planner finding nothing. Anything else is
// that attempt's failure, with the reason: the time-out (the whole process group is killed),
// another exit status or a signal, a missing or malformed {out}, or a grasp the trial cannot take
// (see ToWorldGrasp in trial.h).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "dbp/planner.h"
#include "dbp/sim/round.h"

namespace dbp::sim {

/// How external planners are run.
struct ExternalOptions {
  /// Longest time one planner call may take [s], in (0, 86400]. Default 30 s: a generous bound
  /// for a planner that loads a network per call (dbp plan takes about 20-50 ms).
  double timeout_s = 30.0;
  /// Folder the per-attempt temporary directories are made in. Empty (default) = $TMPDIR, or
  /// /tmp when that is unset.
  std::string work_dir;
  /// Keep each attempt's directory (inputs, the answer, the command's stdout and stderr) instead
  /// of deleting it. Default false.
  bool keep_files = false;

  /// Throws std::invalid_argument naming the field ("external.<field>") and the bad value.
  void Validate() const;
};

/// Why an external planner call failed.
enum class PlannerFailure {
  kNone,       ///< it answered (with a grasp, or with "no grasp")
  kTimeout,    ///< it ran longer than ExternalOptions::timeout_s and was killed
  kExit,       ///< it exited with a status other than 0 (or 3 with "no grasp"), or by a signal
  kBadOutput,  ///< {out} was missing or malformed, or its best grasp is not a top-down grasp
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

/// RunRound (round.h) with `command` instead of dbp::Plan: the same rendering, noise, per-attempt
/// seeds ({seed} is the seed RunRound gives the built-in planner), background, rebuild, trial,
/// removal and settling, so that `dbp plan` run this way (on {depth_npy} and {background_npy})
/// gives the attempts `--method dbp` gives. `options.planner` is written to {config}
/// (method and all). Throws as RunRound and RunExternalPlanner do.
ExternalRoundResult RunExternalRound(World& world, const GripperModel& gripper,
                                     const RoundOptions& options, const std::string& command,
                                     const ExternalOptions& external, uint64_t seed);

}  // namespace dbp::sim
