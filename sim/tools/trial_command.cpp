#include "trial_command.h"

#include <fstream>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/oracle.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"
#include "descent_options.h"

namespace dbp::sim::cli {
namespace {

// The exit codes of dbp-sim: 0 done, 1 a file could not be written or another run-time failure,
// 2 bad input (scenario, option value, planner config).
constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

struct TrialArgs {
  std::string scenario;
  uint64_t seed = 0;
  std::string method = "dbp";
  std::string json_path;
  std::string config_path;
  std::string ann_model;
  std::string noise = "none";
  int max_attempts = RoundOptions().max_attempts;
  int max_failures = RoundOptions().max_consecutive_failures;
  bool no_background = false;
  bool abort_on_contact = false;
  bool failure_memory = false;
  double avoid_radius_m = RoundOptions().avoid_radius_m;
  std::string forget = ToString(RoundOptions().forget.rule);
  std::string descent = "push";
  double push_force_limit_n = TrialOptions().push_force_limit_n;
  bool freeze_when_clear = TrialOptions().freeze_when_clear;
};

int RunTrialCommand(const TrialArgs& args) {
  const Scenario scenario = LoadScenario(args.scenario);
  const Scene scene = BuildScene(scenario, args.seed);

  RoundOptions options;
  options.planner = ScenarioPlannerOptions(scenario, args.config_path);
  const MethodSpec method = ParseMethodSpec(args.method, "--method");
  if (method.external) {
    throw std::invalid_argument("--method: dbp-sim trial runs built-in planners and the oracle; "
                                "use dbp-sim run for external:'COMMAND' (or dbp-sim "
                                "check-external for one call)");
  }
  if (!method.oracle) options.planner.method = method.method;
  if (!method.oracle && method.method == Method::kAnn) {
    dbp::SetAnnThreads(1);
    options.planner.ann.model = LoadSweepAnnModel(args.ann_model);
  }
  options.noise.models = ParseNoiseModels(args.noise, "--noise");
  options.max_attempts = args.max_attempts;
  options.max_consecutive_failures = args.max_failures;
  options.use_background = !args.no_background;
  options.failure_memory = args.failure_memory;
  options.avoid_radius_m = args.avoid_radius_m;
  options.forget.rule = ParseForgetRule(args.forget, "--forget");
  options.trial.on_descent_contact = ParseDescentContactPolicy(args.descent, "--descent");
  if (args.abort_on_contact) options.trial.on_descent_contact = DescentContactPolicy::kAbort;
  options.trial.push_force_limit_n = args.push_force_limit_n;
  options.trial.freeze_when_clear = args.freeze_when_clear;
  options.Validate();
  const GripperModel gripper = SceneGripper(scene);

  World world(scene);
  const PopulateReport populate = world.Populate(args.seed);
  std::cout << scene.name << " seed " << args.seed << ": " << populate.dropped << " objects dropped, "
            << world.PresentIds().size() << " in the container after settling ("
            << populate.settle.removed_ids.size() << " fell out)\n";

  if (method.oracle) {
    options.plan_function =
        OraclePlanFunction(world, gripper, OracleOptionsFor(options.trial));
    options.planner_label = kOracleMethod;
  }
  RoundResult round = RunRound(world, gripper, options, args.seed);
  std::cout << Summary(round);

  if (!args.json_path.empty()) {
    nlohmann::json j = ToJson(round);
    j["scenario"] = scene.name;
    j["populate"] = {{"dropped", populate.dropped},
                     {"removed_ids", populate.settle.removed_ids},
                     {"settled", populate.settle.settled},
                     {"settle_steps", populate.settle.steps},
                     {"wall_time_s", populate.wall_time_s}};
    std::ofstream out(args.json_path);
    if (!out) throw std::runtime_error("--json: cannot write '" + args.json_path + "'");
    out << j.dump(2) << '\n';
    if (!out) throw std::runtime_error("--json: writing '" + args.json_path + "' failed");
  }
  return kExitOk;
}

}  // namespace

std::function<int()> AddTrialCommand(CLI::App& app) {
  auto args = std::make_shared<TrialArgs>();
  CLI::App* cmd = app.add_subcommand(
      "trial", "Run one clutter-removal round (render, plan, grasp, remove, settle) and print "
               "each attempt's outcome");
  cmd->add_option("--scenario", args->scenario,
                  "Built-in scenario (table-20, bin-45, cosmetics) or a scenario YAML file")
      ->required();
  cmd->add_option("--seed", args->seed, "Seed of the scene, the drop, the noise and the Random "
                                        "baseline");
  cmd->add_option("--method", args->method,
                  "Grasp planner: a dbp plan method (dbp, pca, random, ...) or oracle");
  cmd->add_option("--json", args->json_path, "Write the round (every attempt) as JSON here");
  cmd->add_option("--ann-model", args->ann_model,
                  "Model of method ann (default: the shipped fixtures/models/ann-v1.dbpann)");
  cmd->add_option("--config", args->config_path,
                  "Planner options YAML (over the scenario's planner section)");
  cmd->add_option("--noise", args->noise,
                  "Depth noise: none, or stages joined by '+' (gaussian, gamma, dropout, "
                  "quantise)");
  cmd->add_option("--max-attempts", args->max_attempts, "Most grasp attempts");
  cmd->add_option("--max-failures", args->max_failures, "Stop after this many failures in a row");
  cmd->add_flag("--no-background", args->no_background,
                "Do not give the planner the empty container as background");
  cmd->add_flag("--abort-on-contact", args->abort_on_contact,
                "End a trial at the first contact during the descent (the same as --descent abort)");
  AddDescentOptions(cmd, &args->descent, &args->push_force_limit_n, &args->freeze_when_clear);
  AddFailureMemoryOptions(cmd, &args->failure_memory, &args->avoid_radius_m, &args->forget);
  return [args]() -> int {
    try {
      return RunTrialCommand(*args);
    } catch (const IoError& e) {
      std::cerr << "dbp-sim trial: error: " << e.what() << '\n';
      return kExitBadInput;
    } catch (const std::invalid_argument& e) {
      std::cerr << "dbp-sim trial: error: " << e.what() << '\n';
      return kExitBadInput;
    } catch (const std::exception& e) {
      std::cerr << "dbp-sim trial: error: " << e.what() << '\n';
      return kExitInternal;
    }
  };
}

}  // namespace dbp::sim::cli
