#include "external_command.h"

#include <cstdio>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dbp/io.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/external.h"
#include "dbp/sim/noise.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/trial.h"
#include "dbp/sim/world.h"
#include "guarded.h"

namespace dbp::sim::cli {
namespace {

constexpr int kExitBadAnswer = 3;

struct CheckArgs {
  std::string command;
  std::string scenario;
  uint64_t seed = 1;
  std::string config;
  std::string noise = "none";
  double timeout_s = ExternalOptions().timeout_s;
  std::string work_dir;
  bool keep_files = false;
};

int RunCheck(const CheckArgs& args) {
  // As after external: in run --method, or the whole method with an optional NAME=.
  const std::string command = args.command.compare(0, 9, "external:") == 0
                                  ? ParseMethodSpec(args.command, "COMMAND").command
                                  : args.command;
  ValidateExternalCommand(command, "COMMAND");
  ExternalOptions external;
  external.timeout_s = args.timeout_s;
  external.work_dir = args.work_dir;
  external.keep_files = args.keep_files;
  external.Validate();

  Scenario scenario;
  RoundOptions options;
  try {
    scenario = LoadScenario(args.scenario);
    options.planner = ScenarioPlannerOptions(scenario, args.config);
  } catch (const IoError& e) {
    throw std::invalid_argument(e.what());  // an unreadable scenario or config is bad input
  }
  options.noise.models = ParseNoiseModels(args.noise, "--noise");
  options.Validate();
  World world(BuildScene(scenario, args.seed));
  world.Populate(args.seed);
  Frame frame;
  const ExternalPlanInput input = FirstAttemptInput(world, options, args.seed, &frame);

  const ExternalPlanResult r = RunExternalPlanner(command, input, external);
  std::cout << "ran: " << r.shell_command << "\n";
  char took[64];
  std::snprintf(took, sizeof(took), "%.1f ms", r.wall_ms);
  std::cout << "took " << took << " (time-out " << external.timeout_s << " s)\n";
  std::vector<std::string> problems = r.problems;
  if (r.failure != PlannerFailure::kNone && problems.empty()) problems.push_back(r.reason);
  if (r.failure == PlannerFailure::kNone && r.plan.status == PlanStatus::kOk &&
      !r.plan.grasps.empty()) {
    try {
      ToWorldGrasp(r.plan.grasps.front(), frame.X_WC);
    } catch (const std::invalid_argument& e) {
      problems.push_back(std::string("grasps[0]: not a top-down grasp: ") + e.what());
    }
  }
  if (!problems.empty()) {
    std::cout << ToString(r.failure == PlannerFailure::kNone ? PlannerFailure::kBadOutput
                                                             : r.failure)
              << ": " << problems.size() << (problems.size() == 1 ? " problem" : " problems")
              << "\n";
    for (const std::string& p : problems) std::cout << "  - " << p << "\n";
    return kExitBadAnswer;
  }
  if (r.plan.status != PlanStatus::kOk || r.plan.grasps.empty()) {
    std::cout << "valid answer: no grasp" << (r.plan.message.empty() ? "" : ": " + r.plan.message)
              << "\n";
    return kExitOk;
  }
  const Grasp& g = r.plan.grasps.front();
  std::cout << "valid answer: " << r.plan.grasps.size()
            << (r.plan.grasps.size() == 1 ? " grasp" : " grasps") << "; the first at center_px ["
            << g.center_px.x << ", " << g.center_px.y << "], angle_deg " << g.angle_deg
            << ", width_m " << g.width_m << ", reach_depth_m " << g.reach_depth_m << "\n";
  return kExitOk;
}

}  // namespace

std::function<int()> AddCheckExternalCommand(CLI::App& app) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* cmd = app.add_subcommand(
      "check-external",
      "Run an external planner once on the first frame of a scene, exactly as `run` would, and "
      "list every problem of its answer");
  cmd->add_option("COMMAND", args->command,
                  "The planner command with placeholders (as after external: in run --method; "
                  "a whole external:[NAME=]COMMAND is accepted)")
      ->required();
  cmd->add_option("--scenario", args->scenario,
                  "Built-in scenario (table-20, bin-45, cosmetics) or a scenario YAML file")
      ->required();
  cmd->add_option("--seed", args->seed, "Seed of the scene (the round's seed in run)")
      ->capture_default_str();
  cmd->add_option("--config", args->config,
                  "Planner options YAML for {config} (default: as run, the scenario's)");
  cmd->add_option("--noise", args->noise, "Depth noise, as in run")->capture_default_str();
  cmd->add_option("--external-timeout", args->timeout_s, "Time-out of the call [s]")
      ->capture_default_str();
  cmd->add_option("--external-dir", args->work_dir,
                  "Make the call's directory here (default $TMPDIR)");
  cmd->add_flag("--keep-external-files", args->keep_files,
                "Keep the call's directory (inputs, answer, stdout, stderr)");
  return [args]() { return Guarded("check-external", [&] { return RunCheck(*args); }); };
}

}  // namespace dbp::sim::cli
