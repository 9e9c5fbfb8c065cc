// Sweeps: the paper's Table 1 rebuilt in physics. One clutter-removal round (round.h) per seed and
// planner on the same scene (the seed fixes it), every attempt recorded, and a summary per
// scenario x method x variant: grasp success rate (GSR) with a 95 % Wilson score interval,
// declutter rate (DR), plan times and the failure taxonomy.
//
// Output directory of a sweep (`dbp-sim run`, docs/experiments.md):
//   attempts.jsonl  one AttemptRecord per line, by (scenario, method, variant, seed, attempt)
//   rounds.jsonl    one RoundRecord per line, by (scenario, method, variant, seed)
//   summary.json    Summarize(...) as JSON (SummaryToJson), with the wall times in "timing"
//   summary.md      the same as Markdown tables (SummaryToMarkdown)
//   gsr-<scenario>.png, failures-<scenario>.png   plots.h
//   run.json        the command, version, seeds, shard and every option (RunInfo)
// Wall-clock times appear only in fields named *_ms (records) and in the summary's timing section;
// everything else is a function of the options and seeds, and is byte-identical for any --jobs,
// and for a run split into shards and merged again.
//
// Units: times in milliseconds (_ms) or seconds (_s), lengths in metres (_m), pixels (_px),
// angles in degrees (_deg) or radians (_rad), rates as fractions in [0, 1].
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "dbp/evaluate.h"
#include "dbp/planner.h"
#include "dbp/sim/external.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"

namespace dbp::sim {

// ---------------------------------------------------------------------------------------------
// Command-line values

/// The simulation-only planner that reads the world's ground truth (oracle.h).
constexpr const char* kOracleMethod = "oracle";

/// A planner of a sweep: a built-in method, the ground-truth oracle or an external command.
struct MethodSpec {
  /// The cell's name, as recorded (records, summary, plots, frame file names): a library method
  /// ("dbp", "pca", ...), "oracle", an external planner's NAME (external:NAME=COMMAND), or, for
  /// an external planner without one, "external-<i>" once ResolveMethodSpecs numbered it (empty
  /// before).
  std::string name;
  /// As given ("external:NAME=COMMAND", "pca", ...).
  std::string text;
  bool external = false;
  bool oracle = false;           ///< the ground-truth oracle (oracle.h)
  Method method = Method::kDbp;  ///< the built-in method (unused for external and oracle)
  std::string command;           ///< the external COMMAND (unused for built-ins)
  /// Whether the external COMMAND reads {config} (so the GMM variant matters to it).
  bool uses_config = false;
};

/// The longest external planner NAME [bytes].
constexpr std::size_t kMaxExternalNameBytes = 32;

/// Parses a library method name (dbp::ParseMethod), "oracle", "external:COMMAND" or
/// "external:NAME=COMMAND" (external.h says what COMMAND must hold). NAME is what the cell is
/// called: a lower-case letter, then lower-case letters, digits, '.' and '-', at most
/// kMaxExternalNameBytes bytes, and neither a method name, "oracle", "external" nor
/// "external-<digits>" (the automatic names). Text after "external:" that does not start with
/// such a NAME and '=' is all COMMAND (so "external:OMP_NUM_THREADS=1 plan ..." is an unnamed
/// command). Throws std::invalid_argument naming `field` and the text otherwise.
MethodSpec ParseMethodSpec(const std::string& text, const std::string& field = "--method");

/// Parses every method (ParseMethodSpec) and names the unnamed external planners "external-1",
/// "external-2", ... in the order given. Throws std::invalid_argument naming `field` for an
/// invalid method, one given twice, or two cells with the same name.
std::vector<MethodSpec> ResolveMethodSpecs(const std::vector<std::string>& texts,
                                           const std::string& field = "--method");

/// Seeds first..last, both included.
struct SeedRange {
  uint64_t first = 0;
  uint64_t last = 0;
  /// Number of seeds (last - first + 1).
  uint64_t size() const { return last - first + 1; }
};
/// Parses "A-B" (decimal, A <= B, at most 10,000,000 seeds) or a single "A". Throws
/// std::invalid_argument naming `field` and the text otherwise.
SeedRange ParseSeedRange(const std::string& text, const std::string& field = "--seeds");

/// Part `index` (0-based) of `count` disjoint parts of a seed range.
struct Shard {
  int index = 0;  ///< in [0, count)
  int count = 1;  ///< in [1, 100000]
};
/// Parses "i/N" with 0 <= i < N <= 100000. Throws std::invalid_argument naming `field` and the
/// text otherwise.
Shard ParseShard(const std::string& text, const std::string& field = "--shard");
/// The seeds of `range` that belong to `shard`: seed s goes to shard (s - first) mod count.
/// Ascending. Throws std::invalid_argument for an invalid shard.
std::vector<uint64_t> ShardSeeds(const SeedRange& range, const Shard& shard);

// ---------------------------------------------------------------------------------------------
// Sweep options and records

/// Everything a sweep needs. Defaults: one seed of table-20 with dbp.
struct SweepOptions {
  /// Built-in scenario name or scenario YAML file (LoadScenario). Default "table-20".
  std::string scenario = "table-20";
  /// Planners (ParseMethodSpec), at least one, no repeats. Default {"dbp"}.
  std::vector<std::string> methods = {"dbp"};
  /// GMM variants to sweep for the methods the mixture affects (dbp, and external planners whose
  /// COMMAND reads {config}, which carries it): "points2d", "weighted1d". Empty (default) = the
  /// planner config's mode. pca, random, the oracle and external planners without {config} run
  /// once, with variant "-".
  std::vector<std::string> gmm_modes;
  /// Seeds. Default 1-1.
  SeedRange seeds{1, 1};
  /// Which part of the seeds to run. Default 0/1 (all).
  Shard shard;
  /// Worker threads, in [1, 256]; each runs its rounds in its own World. Default 1.
  int jobs = 1;
  /// Depth noise (ParseNoiseModels). Default "none".
  std::string noise = "none";
  /// Planner config YAML. Empty (default) = fixtures/planners/<scenario name>.yaml when it
  /// exists. Either is read over the scenario's `planner:` section (missing keys keep it).
  std::string config_path;
  /// RoundOptions::max_attempts, in [1, 100000]. Default 100.
  int max_attempts = 100;
  /// RoundOptions::max_consecutive_failures, in [1, 100000]. Default 3.
  int max_consecutive_failures = 3;
  /// RoundOptions::failure_memory and avoid_radius_m (in (0, 1] m). Defaults false and 0.02 m.
  bool failure_memory = false;
  double avoid_radius_m = 0.02;
  /// RoundOptions::forget's rule: "on-change" (default) or "on-success".
  std::string forget = "on-change";
  /// How external planners run.
  ExternalOptions external;
  /// The trial's descent policy (trial.h): "push" (default), "stop" or "abort".
  std::string descent = "push";
  /// The push's force guard [N] (TrialOptions::push_force_limit_n), in (0, 1e4]. Default 20 N.
  double push_force_limit_n = 20.0;
  /// TrialOptions::freeze_when_clear. Default true.
  bool freeze_when_clear = true;
  /// If non-empty, every attempt's frame is saved here as a PNG with the planner's result drawn
  /// over it (DrawOverlay), named FrameFileName(...). Created if missing. A frame that cannot be
  /// written is counted and reported (SweepResult::frames_failed) and the sweep goes on.
  /// Default empty (none).
  std::string frames_dir;
  /// The model of method ann (ann.h). Empty (default) = the shipped kDefaultAnnModel.
  std::string ann_model;

  /// Throws std::invalid_argument naming the field ("--methods", "--jobs", ...) and the value.
  void Validate() const;
};

/// The longest scenario, method or variant part of a frame's file name [bytes].
constexpr std::size_t kMaxFrameNamePartBytes = 48;

/// The file name of an attempt's frame: <scenario>_<method>_<variant>_s<seed>_a<attempt>_
/// <outcome>.png, each text part made safe and bounded by FileNamePart (scenario, method and
/// variant to kMaxFrameNamePartBytes, the outcome to 40 bytes), so the name is always shorter
/// than 255 bytes.
std::string FrameFileName(const std::string& scenario, const std::string& method,
                          const std::string& variant, uint64_t seed, int attempt,
                          const std::string& outcome);

/// One attempt of one round (a line of attempts.jsonl).
struct AttemptRecord {
  std::string scenario;
  std::string method;   ///< MethodSpec::name
  std::string variant;  ///< GMM mode ("points2d", "weighted1d") or "-" (no mixture)
  uint64_t seed = 0;
  int attempt = 0;  ///< 0-based index in the round
  /// A trial outcome (trial.h: "success", "collision_on_descent", ...) or an external planner's
  /// failure ("planner_timeout", "planner_error", "planner_bad_output").
  std::string outcome;
  std::string reason;      ///< one sentence
  int objects_before = 0;  ///< objects in the container when the frame was rendered
  /// The object under the grasp centre in the id image (0 = none) and its type name ("" if 0).
  int target_id = 0;
  std::string target_type;
  /// The grasped (lifted) objects and their types; non-empty iff outcome is "success".
  std::vector<int> held_ids;
  std::vector<std::string> held_types;
  /// Objects that left the container while the scene settled after this attempt.
  std::vector<int> fell_out_ids;
  /// False when the planner call failed (no grasp to record).
  bool has_grasp = false;
  Grasp grasp;  ///< camera frame (center_px, angle_deg, widths, reach, p_CG, R_CG, score)
  WorldGrasp world_grasp;  ///< world frame (p_WG, yaw_rad, width_m)
  int trial_steps = 0;     ///< physics steps of the trial
  int settle_steps = 0;    ///< physics steps of the settle after it
  double render_ms = 0.0;  ///< wall-clock times [ms] (not deterministic)
  double plan_ms = 0.0;    ///< the planner (for external planners: the whole call)
  double trial_ms = 0.0;
  double settle_ms = 0.0;

  bool success() const { return outcome == "success"; }
};

/// One round (a line of rounds.jsonl). Invariant: placed = removed + fell_out + left.
struct RoundRecord {
  std::string scenario;
  std::string method;
  std::string variant;
  uint64_t seed = 0;
  std::string stop;              ///< ToString(RoundStop): "empty", "no_grasp", ...
  std::string message;           ///< why it stopped
  int dropped = 0;               ///< objects of the scene (all dropped)
  int fell_out_populate = 0;     ///< left the container while dropping and settling
  bool populate_settled = true;  ///< the scene settled before the round (not timed out)
  /// When it did not: the objects still moving at the time-out (SettleReport::moving_ids).
  std::vector<int> populate_moving_ids;
  int placed = 0;                ///< in the container when the round began (DR's denominator)
  int attempts = 0;
  int successes = 0;
  int removed = 0;   ///< taken out by successful grasps (DR's numerator)
  int fell_out = 0;  ///< left the container during the round
  int left = 0;      ///< still in the container at the end
  /// Wall-clock time of setting up the scene [ms]: this round's share of dropping and settling
  /// it (shared by every planner of the seed that ran in the same worker) plus restoring it.
  double populate_ms = 0.0;
};

/// The JSON forms (one line each in the .jsonl files); non-finite numbers are null.
nlohmann::json ToJson(const AttemptRecord& record);
nlohmann::json ToJson(const RoundRecord& record);
/// Read them back. Throws std::invalid_argument naming `source` (e.g. "attempts.jsonl:12") and
/// the field for a missing or mistyped field.
AttemptRecord AttemptRecordFromJson(const nlohmann::json& j, const std::string& source);
RoundRecord RoundRecordFromJson(const nlohmann::json& j, const std::string& source);

/// Orders records by (scenario, method, variant, seed[, attempt]).
void SortRecords(std::vector<AttemptRecord>* attempts, std::vector<RoundRecord>* rounds);

// ---------------------------------------------------------------------------------------------
// Summary

/// A confidence interval for a proportion, [low, high] within [0, 1].
struct Interval {
  double low = 0.0;
  double high = 1.0;
};
/// z of the two-sided 95 % normal interval: Phi^-1(0.975).
constexpr double kZ95 = 1.959963984540054;
/// The Wilson score interval (E. B. Wilson 1927; method 3 of R. G. Newcombe 1998) of `successes`
/// out of `trials` at normal quantile z (> 0): centre (p + z^2/2n) / (1 + z^2/n), half-width
/// z sqrt(p(1-p)/n + z^2/4n^2) / (1 + z^2/n). trials = 0 gives [0, 1]. Throws
/// std::invalid_argument unless 0 <= successes <= trials and z is finite and > 0.
Interval WilsonInterval(int64_t successes, int64_t trials, double z = kZ95);

/// The p-th quantile (p in [0, 1]) by the nearest-rank rule: the ceil(p n)-th smallest value
/// (the smallest for p = 0). NaN for no values.
double NearestRankQuantile(std::vector<double> values, double p);

/// One cell of the table: a scenario x method x variant.
struct CellSummary {
  std::string scenario;
  std::string method;
  std::string variant;
  int rounds = 0;
  int64_t attempts = 0;
  int64_t successes = 0;
  double gsr = 0.0;    ///< successes / attempts; NaN without attempts
  Interval gsr_ci95;   ///< Wilson, z = kZ95
  int64_t placed = 0;  ///< sum over rounds
  int64_t removed = 0;
  int64_t fell_out = 0;
  int64_t left = 0;
  double dr = 0.0;  ///< removed / placed; NaN when nothing was placed
  /// Attempts per outcome (success included).
  std::map<std::string, int64_t> outcomes;
  /// Rounds per stop reason.
  std::map<std::string, int64_t> stops;
  /// Rounds whose scene did not settle before the round: seed and the objects still moving.
  std::vector<std::pair<uint64_t, std::vector<int>>> unsettled;
  /// Wall-clock statistics [ms] (not deterministic): plan time mean and p95 (nearest rank),
  /// render, trial and settle means per attempt, populate mean per round.
  double plan_ms_mean = 0.0;
  double plan_ms_p95 = 0.0;
  double render_ms_mean = 0.0;
  double trial_ms_mean = 0.0;
  double settle_ms_mean = 0.0;
  double populate_ms_mean = 0.0;
  /// Wall-clock totals over the cell [ms]: where the time went.
  double populate_ms_total = 0.0;
  double render_ms_total = 0.0;
  double plan_ms_total = 0.0;
  double trial_ms_total = 0.0;
  double settle_ms_total = 0.0;
};

/// The summary of a set of records: one cell per (scenario, method, variant) that has a round, in
/// that order.
struct SweepSummary {
  std::vector<CellSummary> cells;
};

/// Computes the summary. Every attempt must belong to a round (std::invalid_argument naming the
/// attempt otherwise), and each round's attempts and successes must match its attempt records.
SweepSummary Summarize(const std::vector<AttemptRecord>& attempts,
                       const std::vector<RoundRecord>& rounds);

/// {"cells": [{"scenario", "method", "variant", "rounds", "attempts", "successes", "gsr",
///             "gsr_ci95": [low, high], "placed", "removed", "fell_out", "left", "dr",
///             "outcomes": {...}, "stops": {...}}],
///  "timing": {"<scenario>/<method>/<variant>": {"plan_ms_mean", "plan_ms_p95",
///             "render_ms_mean", "trial_ms_mean", "settle_ms_mean", "populate_ms_mean",
///             "total_ms": {"populate", "render", "plan", "trial", "settle"}}}}
/// Everything outside "timing" is deterministic.
nlohmann::json SummaryToJson(const SweepSummary& summary);
/// Markdown: the main table, the failure taxonomy, the round ends, then a last section headed
/// kTimingHeading with the wall times (the only part that varies between runs).
std::string SummaryToMarkdown(const SweepSummary& summary);
/// The heading of the timing section of SummaryToMarkdown.
constexpr const char* kTimingHeading = "## Wall-clock times";

// ---------------------------------------------------------------------------------------------
// Running

/// A sweep resolved from its options: the scenario, the planner options and the cells.
struct SweepPlan {
  Scenario scenario;
  std::string scenario_text;  ///< the scenario file's bytes (for the compatibility hash)
  std::string config_source;  ///< the planner config file used, or "" (the scenario's section)
  PlannerOptions planner;     ///< the base planner options (before method and variant)
  NoiseOptions noise;
  struct Cell {
    MethodSpec method;
    std::string variant;  ///< "points2d", "weighted1d" or "-"
    RoundOptions round;   ///< complete options of this cell's rounds
  };
  std::vector<Cell> cells;      ///< sorted by (method name, variant)
  std::vector<uint64_t> seeds;  ///< this shard's seeds, ascending
  SweepOptions options;
};

/// The planner file of a scenario: fixtures/planners/<scenario name>.yaml if it exists, else
/// empty. `dbp-sim run` and `dbp-sim trial` read it over the scenario's planner section when no
/// --config is given.
std::string DefaultPlannerConfigPath(const Scenario& scenario);

/// The planner options of a scenario as sweeps and `dbp-sim trial` read them: the defaults, the
/// scenario's `planner:` section, then `config_path` or, when it is empty,
/// DefaultPlannerConfigPath(scenario). `config_source` (if given) receives the file read ("" for
/// none). Throws std::invalid_argument or dbp::IoError naming the file and field.
PlannerOptions ScenarioPlannerOptions(const Scenario& scenario, const std::string& config_path,
                                      std::string* config_source = nullptr);

/// The ANN model shipped with the project (fixtures/models/, docs/ann.md).
std::string DefaultAnnModelPath();

/// Loads the model of method ann: `path`, or DefaultAnnModelPath() when it is empty. Throws
/// std::invalid_argument (dbp::AnnModelError) naming the file, or saying that the build has no
/// ANN.
std::shared_ptr<const AnnModel> LoadSweepAnnModel(const std::string& path);

/// Validates the options, loads the scenario and the planner config and lists the cells. Throws
/// std::invalid_argument (or dbp::IoError for an unreadable config file) naming the field or file.
SweepPlan PrepareSweep(const SweepOptions& options);

/// Progress of a running sweep, for a progress display.
struct SweepProgress {
  int rounds_done = 0;
  int rounds_total = 0;
  int64_t attempts_done = 0;
  double elapsed_s = 0.0;  ///< since the sweep started [s]
  /// External planner calls so far, and how many of them took longer than
  /// kNearTimeoutFraction of the time-out (or timed out); the longest call [ms].
  int64_t external_calls = 0;
  int64_t external_slow_calls = 0;
  double external_longest_ms = 0.0;
};
/// Called after every round, from the worker that finished it (calls are serialised).
using ProgressCallback = std::function<void(const SweepProgress&)>;

/// Records of a sweep, sorted (SortRecords), and where the time went.
struct SweepResult {
  std::vector<AttemptRecord> attempts;
  std::vector<RoundRecord> rounds;
  double wall_time_s = 0.0;  ///< the whole sweep [s]
  /// Frames (SweepOptions::frames_dir) written and failed, and the first few failures' messages
  /// (at most kMaxFrameErrors, each naming the file).
  int64_t frames_written = 0;
  int64_t frames_failed = 0;
  std::vector<std::string> frame_errors;
  /// Output files that could not be written (MergeSweeps: WriteSweepOutputs' list).
  std::vector<std::string> output_problems;
};
/// The most frame failures SweepResult::frame_errors lists.
constexpr std::size_t kMaxFrameErrors = 10;

/// Runs every (seed, cell) round with `plan.options.jobs` worker threads. Each seed's scene is
/// built, dropped and settled once (BuildScene, Populate(seed)) and every cell's round runs in a
/// World of its own restored from that state (bit-identical poses), with RunRound (or
/// RunExternalRound) and the seed, so every method sees the same scene and a record equals what
/// `dbp-sim trial` gives for that seed. Bullet worlds are never shared between threads, and
/// dbp::sim keeps no global physics state (no Bullet callbacks such as gContactAddedCallback).
/// Results do not depend on the number of jobs. The first exception of any worker stops the
/// sweep and is rethrown.
SweepResult RunSweep(const SweepPlan& plan, const ProgressCallback& progress = nullptr);

/// The run's description written to run.json: {"tool", "version", "command", "scenario",
/// "scenario_hash", "seeds": {"first", "last"}, "shard": {"index", "count"}, "seed_list",
/// "methods", "gmm_modes", "variants", "noise", "config_source", "planner_yaml",
/// "round": {"max_attempts", "max_consecutive_failures"}, "external": {"timeout_s",
/// "max_output_bytes", "commands": {NAME: COMMAND}}, "frames": {"dir", "written", "failed",
/// "errors"}, "jobs", "wall_time_s", "attempts", "attempts_per_s", "settings"}. The external
/// cells' commands are also in "settings" (as "external_commands"), which merge compares.
nlohmann::json RunInfo(const SweepPlan& plan, const SweepResult& result, const std::string& command,
                       const std::string& version);

/// Writes attempts.jsonl, rounds.jsonl, summary.json, summary.md, run.json and then the plots
/// into `dir` (created if missing). Throws dbp::IoError naming the file if a record, summary or
/// run.json cannot be written; a plot that cannot be written is not fatal: the returned list
/// names each such file and why (empty when every file was written).
std::vector<std::string> WriteSweepOutputs(const std::string& dir, const std::vector<AttemptRecord>& attempts,
                       const std::vector<RoundRecord>& rounds, const nlohmann::json& run_info);

/// The records and run description of one sweep directory.
struct SweepDir {
  std::string path;
  std::vector<AttemptRecord> attempts;
  std::vector<RoundRecord> rounds;
  nlohmann::json run;  ///< run.json
};
/// Reads attempts.jsonl, rounds.jsonl and run.json of `dir`. Throws dbp::IoError for a missing
/// or unreadable file, std::invalid_argument naming file:line and the field for malformed content.
SweepDir ReadSweepDir(const std::string& dir);

/// Merges sweep directories into `out_dir`: checks that runs of the same scenario used the same
/// settings (version, scenario file, planner config, noise, round and external options; the
/// message names both directories and the field), that an external cell name stands for the same
/// command in every run, that no (scenario, method, variant, seed) round appears twice, then writes the union like WriteSweepOutputs with a run.json listing the
/// merged runs. Returns the merged records. Throws std::invalid_argument for incompatible or
/// overlapping inputs.
SweepResult MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                        const std::string& command, const std::string& version);

}  // namespace dbp::sim
