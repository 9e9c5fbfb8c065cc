// The sweep loop: command-line values, options, preparing the cells and running the rounds.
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

#include "experiment_internal.h"

namespace dbp::sim {
using namespace internal;

// ---------------------------------------------------------------------------------------------
// Command-line values

namespace {

// The length of a NAME at the start of `text` that is followed by '=' (0 if there is none):
// a lower-case letter, then lower-case letters, digits, '.' and '-'.
std::size_t NameBeforeEquals(const std::string& text) {
  if (text.empty() || !(text[0] >= 'a' && text[0] <= 'z')) return 0;
  std::size_t i = 1;
  while (i < text.size() && ((text[i] >= 'a' && text[i] <= 'z') ||
                             (text[i] >= '0' && text[i] <= '9') || text[i] == '.' ||
                             text[i] == '-')) {
    ++i;
  }
  return i < text.size() && text[i] == '=' ? i : 0;
}

bool IsAutomaticName(const std::string& name) {
  static const std::string kPrefix = "external-";
  return name.compare(0, kPrefix.size(), kPrefix) == 0 && name.size() > kPrefix.size() &&
         name.find_first_not_of("0123456789", kPrefix.size()) == std::string::npos;
}

void ValidateExternalName(const std::string& name, const std::string& text,
                          const std::string& field) {
  if (name.size() > kMaxExternalNameBytes) {
    throw std::invalid_argument(field + ": the external planner's name '" + name + "' has " +
                                std::to_string(name.size()) + " bytes, at most " +
                                std::to_string(kMaxExternalNameBytes) + " are allowed");
  }
  bool is_method = true;
  try {
    ParseMethod(name, field);
  } catch (const std::invalid_argument&) {
    is_method = false;
  }
  if (is_method || name == kOracleMethod || name == "external" || IsAutomaticName(name)) {
    throw std::invalid_argument(field + ": '" + text + "': the name '" + name +
                                "' is taken (method names, oracle, external and external-<i> "
                                "are reserved); choose another");
  }
}

}  // namespace

MethodSpec ParseMethodSpec(const std::string& text, const std::string& field) {
  MethodSpec spec;
  spec.name = text;
  spec.text = text;
  static const std::string kExternal = "external:";
  if (text.compare(0, kExternal.size(), kExternal) == 0) {
    spec.external = true;
    spec.name.clear();
    spec.command = text.substr(kExternal.size());
    const std::size_t name_bytes = NameBeforeEquals(spec.command);
    if (name_bytes > 0) {
      spec.name = spec.command.substr(0, name_bytes);
      spec.command = spec.command.substr(name_bytes + 1);
      ValidateExternalName(spec.name, text, field);
    }
    ValidateExternalCommand(spec.command, field);
    spec.uses_config = spec.command.find("{config}") != std::string::npos;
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

std::vector<MethodSpec> ResolveMethodSpecs(const std::vector<std::string>& texts,
                                           const std::string& field) {
  std::vector<MethodSpec> specs;
  std::set<std::string> seen;
  int unnamed = 0;
  for (const std::string& text : texts) {
    if (!seen.insert(text).second) {
      throw std::invalid_argument(field + ": '" + text + "' given twice");
    }
    MethodSpec spec = ParseMethodSpec(text, field);
    if (spec.external && spec.name.empty()) spec.name = "external-" + std::to_string(++unnamed);
    specs.push_back(std::move(spec));
  }
  std::map<std::string, std::string> names;
  for (const MethodSpec& spec : specs) {
    const auto [it, fresh] = names.emplace(spec.name, spec.text);
    if (!fresh) {
      throw std::invalid_argument(field + ": two planners are named '" + spec.name + "': '" +
                                  it->second + "' and '" + spec.text + "'");
    }
  }
  return specs;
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
  ResolveMethodSpecs(methods, "--method");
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
  ValidateAvoidRadius(avoid_radius_m, "--avoid-radius:");
  ParseDescentContactPolicy(descent, "--descent");
  ParseForgetRule(forget, "--forget");
  if (!(std::isfinite(push_force_limit_n) && push_force_limit_n > 0.0 &&
        push_force_limit_n <= 1e4)) {
    std::ostringstream os;
    os << "--push-force-limit: must be in (0, 10000] N, got " << push_force_limit_n;
    throw std::invalid_argument(os.str());
  }
  external.Validate();
}

// ---------------------------------------------------------------------------------------------
// Preparing and running

std::string DefaultPlannerConfigPath(const Scenario& scenario) {
  const fs::path path =
      fs::path(DBP_SCENARIOS_DIR).parent_path() / "planners" / (scenario.name + ".yaml");
  std::error_code ec;
  return fs::is_regular_file(path, ec) ? path.string() : std::string();
}

PlannerOptions ScenarioPlannerOptions(const Scenario& scenario, const std::string& config_path,
                                      std::string* config_source) {
  PlannerOptions planner;
  if (!scenario.planner_yaml.empty()) {
    const std::string where =
        (scenario.source.empty() ? scenario.name : scenario.source) + " (planner section)";
    planner = ParsePlannerConfig(scenario.planner_yaml, where);
  }
  const std::string config =
      config_path.empty() ? DefaultPlannerConfigPath(scenario) : config_path;
  if (!config.empty()) planner = LoadPlannerConfig(config, planner);
  if (config_source) *config_source = config;
  return planner;
}

std::string DefaultAnnModelPath() { return std::string(DBP_MODELS_DIR) + "/ann-v1.dbpann"; }

std::shared_ptr<const AnnModel> LoadSweepAnnModel(const std::string& path) {
  return LoadAnnModel(path.empty() ? DefaultAnnModelPath() : path);
}

SweepPlan PrepareSweep(const SweepOptions& options) {
  options.Validate();
  SweepPlan plan;
  plan.options = options;
  plan.scenario = LoadScenario(options.scenario);
  if (!plan.scenario.source.empty()) plan.scenario_text = ReadFileBytes(plan.scenario.source);

  const PlannerOptions planner =
      ScenarioPlannerOptions(plan.scenario, options.config_path, &plan.config_source);
  plan.planner = planner;
  plan.noise.models = ParseNoiseModels(options.noise, "--noise");

  std::vector<std::string> modes = options.gmm_modes;
  if (modes.empty()) modes.push_back(ToString(planner.evaluator.gmm_mode));
  std::shared_ptr<const AnnModel> ann_model;  // loaded once, shared by every ann cell
  for (const MethodSpec& spec : ResolveMethodSpecs(options.methods, "--method")) {
    // The mixture matters to DBP-like methods and to external planners that read {config}.
    const bool has_mixture =
        spec.external ? spec.uses_config
                      : !spec.oracle && spec.method != Method::kPca &&
                            spec.method != Method::kRandom && spec.method != Method::kAnn;
    const bool ann = !spec.external && !spec.oracle && spec.method == Method::kAnn;
    if (ann && !ann_model) ann_model = LoadSweepAnnModel(options.ann_model);
    for (const std::string& mode : has_mixture ? modes : std::vector<std::string>{"-"}) {
      SweepPlan::Cell cell;
      cell.method = spec;
      cell.variant = mode;
      cell.round.planner = planner;
      if (!spec.external && !spec.oracle) cell.round.planner.method = spec.method;
      if (ann) cell.round.planner.ann.model = ann_model;
      if (has_mixture) cell.round.planner.evaluator.gmm_mode = ParseGmmMode(mode, "--gmm");
      cell.round.noise = plan.noise;
      cell.round.max_attempts = options.max_attempts;
      cell.round.max_consecutive_failures = options.max_consecutive_failures;
      cell.round.failure_memory = options.failure_memory;
      cell.round.avoid_radius_m = options.avoid_radius_m;
      cell.round.forget.rule = ParseForgetRule(options.forget, "--forget");
      if (spec.oracle) cell.round.planner_label = kOracleMethod;
      cell.round.trial.on_descent_contact = ParseDescentContactPolicy(options.descent, "--descent");
      cell.round.trial.push_force_limit_n = options.push_force_limit_n;
      cell.round.trial.freeze_when_clear = options.freeze_when_clear;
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

// The frames of a sweep: how many were written, how many failed and the first failures. Shared
// by the workers.
struct FrameLog {
  std::mutex mutex;
  int64_t written = 0;
  int64_t failed = 0;
  std::vector<std::string> errors;

  void Add(bool ok, const std::string& error) {
    std::lock_guard<std::mutex> lock(mutex);
    if (ok) {
      ++written;
      return;
    }
    ++failed;
    if (errors.size() < kMaxFrameErrors) errors.push_back(error);
  }
};

// Draws and writes one frame; never throws (a picture must not stop the sweep or lose records).
void WriteFrame(const std::string& path, const Frame& frame, const PlanResult& result,
                FrameLog* log) {
  std::string error;
  try {
    const cv::Mat image = DrawOverlay(frame.depth_m, frame.intrinsics, result);
    if (!cv::imwrite(path, image)) error = path + ": could not write the frame";
  } catch (const std::exception& e) {
    error = path + ": could not write the frame: " + e.what();
  }
  log->Add(error.empty(), error);
}

// One round of `cell` on the populated scene, in a World of its own restored from the snapshot
// (World::Restore gives bit-identical poses, and RunRound rebuilds the dynamics world before every
// trial anyway, so this is the round `dbp-sim trial` runs on a freshly populated world).
// `populate_share_ms` is this round's share of the populate time.
TaskOutput RunCell(const SweepPlan& plan, const SweepPlan::Cell& cell, uint64_t seed,
                   const PopulatedScene& populated, double populate_share_ms,
                   const GripperModel& gripper, FrameLog* frames) {
  const auto t0 = Clock::now();
  World world(populated.scene);
  world.Restore(populated.snapshot);
  const double restore_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const Scene& scene = populated.scene;
  const PopulateReport& populate = populated.report;
  const double populate_ms = populate_share_ms + restore_ms;

  RoundOptions round_options = cell.round;
  if (!plan.options.frames_dir.empty()) {
    const std::string dir = plan.options.frames_dir;
    const std::string scenario = plan.scenario.name, method = cell.method.name;
    const std::string variant = cell.variant;
    round_options.on_attempt = [=](const Attempt& a, const Frame& frame,
                                   const PlanResult& result) {
      const std::string name =
          FrameFileName(scenario, method, variant, seed, a.index, ToString(a.trial.outcome));
      WriteFrame((std::filesystem::path(dir) / name).string(), frame, result, frames);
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
  rr.populate_moving_ids = populate.settle.moving_ids;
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

std::string FrameFileName(const std::string& scenario, const std::string& method,
                          const std::string& variant, uint64_t seed, int attempt,
                          const std::string& outcome) {
  return FileNamePart(scenario, kMaxFrameNamePartBytes) + "_" +
         FileNamePart(method, kMaxFrameNamePartBytes) + "_" +
         FileNamePart(variant, kMaxFrameNamePartBytes) + "_s" + std::to_string(seed) + "_a" +
         std::to_string(attempt) + "_" + FileNamePart(outcome, 40) + ".png";
}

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
  FrameLog frames;
  const double slow_ms = kNearTimeoutFraction * plan.options.external.timeout_s * 1000.0;

  auto finished = [&](std::size_t index) {
    std::lock_guard<std::mutex> lock(mutex);
    ++state.rounds_done;
    state.attempts_done += static_cast<int64_t>(outputs[index].attempts.size());
    if (plan.cells[index % cells].method.external) {
      for (const AttemptRecord& a : outputs[index].attempts) {
        ++state.external_calls;
        if (a.plan_ms > slow_ms || a.outcome == ToString(PlannerFailure::kTimeout)) {
          ++state.external_slow_calls;
        }
        state.external_longest_ms = std::max(state.external_longest_ms, a.plan_ms);
      }
    }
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
                                     populated.populate_ms / cells, gripper, &frames);
            finished(index);
          }
        } else {
          // Seed-major order: the methods of one scene run close together.
          const uint64_t seed = plan.seeds[task / cells];
          const PopulatedScene populated = Populate(plan, seed);
          outputs[task] = RunCell(plan, plan.cells[task % cells], seed, populated,
                                  populated.populate_ms, gripper, &frames);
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
  result.frames_written = frames.written;
  result.frames_failed = frames.failed;
  result.frame_errors = frames.errors;
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace dbp::sim
