#include "run_command.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "dbp/io.h"
#include "dbp/sim/experiment.h"
#include "descent_options.h"
#include "guarded.h"

#ifndef DBP_VERSION
#define DBP_VERSION "unknown"
#endif

namespace dbp::sim::cli {
namespace {

struct RunArgs {
  std::string scenario;
  std::vector<std::string> methods;
  std::string seeds;
  int jobs = 1;
  std::string noise = "none";
  std::string config;
  std::string shard = "0/1";
  std::vector<std::string> gmm;
  int max_attempts = SweepOptions().max_attempts;
  int max_failures = SweepOptions().max_consecutive_failures;
  double external_timeout_s = ExternalOptions().timeout_s;
  std::string external_dir;
  bool keep_external = false;
  std::string frames;
  std::string ann_model;
  bool failure_memory = false;
  double avoid_radius_m = SweepOptions().avoid_radius_m;
  std::string forget = SweepOptions().forget;
  std::string descent = SweepOptions().descent;
  double push_force_limit_n = SweepOptions().push_force_limit_n;
  bool freeze_when_clear = SweepOptions().freeze_when_clear;
  std::string progress = "auto";
  std::string out;
};

struct MergeArgs {
  std::vector<std::string> dirs;
  std::string out;
};

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof(buf), "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%lds", t);
  }
  return buf;
}

// Progress on stderr: a bar redrawn in place on a terminal, a plain line every `interval_s`
// otherwise (logs of batch jobs), and a last line when the sweep ends.
class ProgressPrinter {
 public:
  ProgressPrinter(bool bar, bool enabled, double interval_s)
      : bar_(bar), enabled_(enabled), interval_s_(interval_s) {}

  void Update(const SweepProgress& p) {
    if (!enabled_) return;
    const bool last = p.rounds_done == p.rounds_total;
    const double since = p.elapsed_s - last_print_s_;
    if (bar_ ? (since < 0.2 && !last) : (since < interval_s_ && !last)) return;
    last_print_s_ = p.elapsed_s;
    const double rate = p.elapsed_s > 0 ? p.attempts_done / p.elapsed_s : 0.0;
    const double eta =
        p.rounds_done > 0 ? p.elapsed_s / p.rounds_done * (p.rounds_total - p.rounds_done) : NAN;
    // Rounds end early (an emptied bin, failures in a row): expect as many attempts per round
    // as so far.
    const std::string expected =
        p.rounds_done > 0
            ? std::to_string(static_cast<long long>(std::llround(
                  static_cast<double>(p.attempts_done) / p.rounds_done * p.rounds_total)))
            : "?";
    char stats[192];
    std::snprintf(stats, sizeof(stats), "%d/%d rounds, %lld/~%s attempts, %.1f attempts/s, ETA %s",
                  p.rounds_done, p.rounds_total, static_cast<long long>(p.attempts_done),
                  expected.c_str(), rate, Duration(eta).c_str());
    if (bar_) {
      constexpr int kWidth = 28;
      const int filled = p.rounds_total > 0 ? kWidth * p.rounds_done / p.rounds_total : kWidth;
      std::cerr << "\r[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] "
                << stats << "\033[K" << (last ? "\n" : "") << std::flush;
    } else {
      std::cerr << "dbp-sim run: " << stats << '\n' << std::flush;
    }
  }

 private:
  bool bar_;
  bool enabled_;
  double interval_s_;
  double last_print_s_ = 0.0;
};

int RunSweepCommand(const RunArgs& args, const std::string& command_line) {
  SweepOptions options;
  options.scenario = args.scenario;
  options.methods = args.methods;
  options.gmm_modes = args.gmm;
  options.seeds = ParseSeedRange(args.seeds, "--seeds");
  options.shard = ParseShard(args.shard, "--shard");
  options.jobs = args.jobs;
  options.noise = args.noise;
  options.config_path = args.config;
  options.max_attempts = args.max_attempts;
  options.max_consecutive_failures = args.max_failures;
  options.external.timeout_s = args.external_timeout_s;
  options.external.work_dir = args.external_dir;
  options.external.keep_files = args.keep_external;
  options.frames_dir = args.frames;
  options.ann_model = args.ann_model;
  // Each job plans on its own thread: LibTorch's intra-op threads would only compete with the
  // other jobs (and method ann's plan time is measured on one core, docs/ann.md).
  dbp::SetAnnThreads(1);
  options.failure_memory = args.failure_memory;
  options.avoid_radius_m = args.avoid_radius_m;
  options.forget = args.forget;
  options.descent = args.descent;
  options.push_force_limit_n = args.push_force_limit_n;
  options.freeze_when_clear = args.freeze_when_clear;
  if (args.out.empty()) throw std::invalid_argument("--out: must not be empty");
  if (std::filesystem::exists(args.out) && !std::filesystem::is_directory(args.out)) {
    throw std::invalid_argument("--out: '" + args.out + "' exists and is not a directory");
  }

  SweepPlan plan;
  try {
    plan = PrepareSweep(options);
  } catch (const IoError& e) {
    throw std::invalid_argument(e.what());  // an unreadable config or scenario is bad input
  }

  const bool tty = isatty(STDERR_FILENO) == 1;
  const bool bar = args.progress == "bar" || (args.progress == "auto" && tty);
  ProgressPrinter printer(bar, args.progress != "none", 10.0);
  std::cerr << "dbp-sim run: " << plan.scenario.name << ", " << plan.seeds.size() << " seeds x "
            << plan.cells.size() << " planners = " << plan.seeds.size() * plan.cells.size()
            << " rounds, " << options.jobs << (options.jobs == 1 ? " job" : " jobs")
            << (plan.config_source.empty() ? "" : ", planner config " + plan.config_source) << '\n';
  std::set<std::string> named;
  for (const SweepPlan::Cell& c : plan.cells) {
    if (c.method.external && named.insert(c.method.name).second) {
      std::cerr << "dbp-sim run: " << c.method.name << " = external:" << c.method.command << '\n';
    }
  }
  bool warned = false;
  const double timeout_s = options.external.timeout_s;
  const SweepResult result = RunSweep(plan, [&](const SweepProgress& p) {
    printer.Update(p);
    if (!warned && p.external_slow_calls > 0) {
      warned = true;
      char line[512];
      std::snprintf(line, sizeof(line),
                    "dbp-sim run: warning: %lld of the first %lld external planner calls took "
                    "more than %.0f %% of --external-timeout %g s (the longest %.1f s); calls "
                    "past it count as planner_timeout: raise --external-timeout if that is "
                    "normal for this planner\n",
                    static_cast<long long>(p.external_slow_calls),
                    static_cast<long long>(p.external_calls), 100.0 * kNearTimeoutFraction,
                    timeout_s, p.external_longest_ms / 1000.0);
      std::cerr << line << std::flush;
    }
  });

  const nlohmann::json run = RunInfo(plan, result, command_line, DBP_VERSION);
  const std::vector<std::string> unwritten =
      WriteSweepOutputs(args.out, result.attempts, result.rounds, run);
  for (const std::string& u : unwritten) std::cerr << "dbp-sim run: warning: " << u << '\n';
  if (result.frames_failed > 0) {
    std::cerr << "dbp-sim run: warning: " << result.frames_failed << " of "
              << result.frames_failed + result.frames_written
              << " frames could not be written (the records are complete; run.json lists the "
                 "first failures), e.g. "
              << result.frame_errors.front() << '\n';
  }
  std::cout << SummaryToMarkdown(Summarize(result.attempts, result.rounds));
  char rate[64];
  std::snprintf(rate, sizeof(rate), "%.2f",
                result.wall_time_s > 0 ? result.attempts.size() / result.wall_time_s : 0.0);
  std::cout << "\nwrote " << args.out << "/{attempts.jsonl, rounds.jsonl, summary.json, "
            << "summary.md, run.json, gsr-*.png, failures-*.png}: " << result.rounds.size()
            << " rounds, " << result.attempts.size() << " attempts in "
            << Duration(result.wall_time_s) << " (" << rate << " attempts/s)\n";
  return kExitOk;
}

int RunMergeCommand(const MergeArgs& args, const std::string& command_line) {
  if (args.out.empty()) throw std::invalid_argument("--out: must not be empty");
  SweepResult merged;
  try {
    merged = MergeSweeps(args.dirs, args.out, command_line, DBP_VERSION);
  } catch (const IoError& e) {
    // Reading happens first: a missing input is bad input; a failed write is not.
    const std::string what = e.what();
    for (const std::string& d : args.dirs) {
      if (what.compare(0, d.size(), d) == 0) throw std::invalid_argument(what);
    }
    throw;
  }
  for (const std::string& u : merged.output_problems) {
    std::cerr << "dbp-sim merge: warning: " << u << '\n';
  }
  std::cout << SummaryToMarkdown(Summarize(merged.attempts, merged.rounds));
  std::cout << "\nmerged " << args.dirs.size() << " directories into " << args.out << ": "
            << merged.rounds.size() << " rounds, " << merged.attempts.size() << " attempts\n";
  return kExitOk;
}

}  // namespace

std::function<int()> AddRunCommand(CLI::App& app, const std::string& command_line) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Sweep seeds x planners: one clutter-removal round each, every attempt recorded, "
      "summary with GSR (95 % Wilson interval), DR, plan times, failure taxonomy, plots");
  cmd->add_option("--scenario", args->scenario,
                  "Built-in scenario (table-20, bin-45, cosmetics) or a scenario YAML file")
      ->required();
  cmd->add_option("--method", args->methods,
                  "Planner: dbp, dbp+, pca, random, ann (the ANN baseline, a build with "
                  "DBP_BUILD_ANN), oracle (the world's ground truth) or "
                  "external:'COMMAND' (named external-1, external-2, ... in order) or "
                  "external:'NAME=COMMAND' (NAME: a-z, then a-z 0-9 . -); repeat for several; "
                  "docs/experiments.md lists the COMMAND placeholders and the answer's schema")
      ->required()
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--seeds", args->seeds, "Seeds A-B (both included), or one seed A")->required();
  cmd->add_option("--jobs", args->jobs, "Worker threads (one World each)")->capture_default_str();
  cmd->add_option("--noise", args->noise,
                  "Depth noise: none, or stages joined by '+' (gaussian, gamma, dropout, "
                  "quantise)")
      ->capture_default_str();
  cmd->add_option("--ann-model", args->ann_model,
                  "Model of method ann (default: the shipped fixtures/models/ann-v1.dbpann)");
  cmd->add_option("--config", args->config,
                  "Planner options YAML over the scenario's planner section (default: "
                  "fixtures/planners/<scenario>.yaml when it exists)");
  cmd->add_option("--shard", args->shard,
                  "Run part i of N (0-based) of the seeds: seed s goes to part (s - A) mod N")
      ->capture_default_str();
  cmd->add_option("--gmm", args->gmm,
                  "GMM variant of dbp (and external planners' {config}): points2d or weighted1d; "
                  "repeat to sweep both (default: the config's)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--max-attempts", args->max_attempts, "Most grasp attempts per round")
      ->capture_default_str();
  cmd->add_option("--max-failures", args->max_failures,
                  "End a round after this many failed attempts in a row")
      ->capture_default_str();
  cmd->add_option("--external-timeout", args->external_timeout_s,
                  "Time-out of one external planner call [s]; a warning is printed when calls "
                  "take more than half of it")
      ->capture_default_str();
  cmd->add_option("--external-dir", args->external_dir,
                  "Make external planners' per-attempt directories here (default $TMPDIR)");
  cmd->add_flag("--keep-external-files", args->keep_external,
                "Keep external planners' per-attempt directories (inputs, answer, stdout, stderr)");
  AddDescentOptions(cmd, &args->descent, &args->push_force_limit_n, &args->freeze_when_clear);
  AddFailureMemoryOptions(cmd, &args->failure_memory, &args->avoid_radius_m, &args->forget);
  cmd->add_option("--frames", args->frames,
                  "Save every attempt's frame with the plan drawn over it (PNG) in this directory");
  cmd->add_option("--progress", args->progress,
                  "Progress on stderr: auto (a bar on a terminal, a line every 10 s otherwise), "
                  "bar, lines or none")
      ->check(CLI::IsMember({"auto", "bar", "lines", "none"}))
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (created if missing)")->required();
  return [args, command_line]() {
    return Guarded("run", [&] { return RunSweepCommand(*args, command_line); });
  };
}

std::function<int()> AddMergeCommand(CLI::App& app, const std::string& command_line) {
  auto args = std::make_shared<MergeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "merge", "Combine the outputs of several `run`s (e.g. shards) into one summary");
  cmd->add_option("dirs", args->dirs, "Output directories of dbp-sim run (or merge)")->required();
  cmd->add_option("--out", args->out, "Output directory of the merged sweep")->required();
  return [args, command_line]() {
    return Guarded("merge", [&] { return RunMergeCommand(*args, command_line); });
  };
}

}  // namespace dbp::sim::cli
