// dbp-sim: the Bullet validation world on the command line.
//
//   dbp-sim render --scenario NAME|FILE --seed N [--depth OUT.png] [--depth-npy OUT.npy]
//                  [--labels OUT.png] [--mask OUT.png] [--intrinsics OUT.json]
//                  [--background OUT.png] [--background-npy OUT.npy] [--config PLANNER.yaml]
//                  [--planner-config OUT.yaml] [--noise MODEL]
//   dbp-sim check-external COMMAND --scenario NAME|FILE [--seed N] [--config PLANNER.yaml]
//   dbp-sim trial  --scenario NAME|FILE --seed N --method dbp|pca|random [--json OUT]
//   dbp-sim run    --scenario NAME|FILE --method M [--method M2 ...] --seeds A-B [--jobs J]
//                  [--noise MODEL] [--config PLANNER.yaml] [--shard i/N] [--gmm MODE ...] --out DIR
//   dbp-sim merge  DIR... --out DIR
//   dbp-sim dataset --scenario NAME|FILE --seeds A-B --out DIR [--frames N] [--noise MODEL]
//
// Exit codes: 0 done, 1 a file could not be written or another run-time failure, 2 bad input (an
// invalid scenario, option value or file, or a malformed command line; the message names it).
#include <cstdint>
#include <iostream>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

#include "dbp/config.h"
#include "dbp/io.h"
#include "dbp/sim/experiment.h"
#include "dbp/sim/external.h"
#include "dbp/sim/noise.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"
#include "dataset_command.h"
#include "external_command.h"
#include "run_command.h"
#include "trial_command.h"

namespace {

struct RenderArgs {
  std::string scenario;
  uint64_t seed = 0;
  std::string depth_path;
  std::string labels_path;
  std::string mask_path;
  std::string intrinsics_path;
  std::string depth_npy_path;
  std::string background_path;
  std::string background_npy_path;
  std::string config_path;
  std::string planner_config_path;
  std::string noise = "none";
};

// Writes what an external planner gets at the first attempt of the round of this seed
// (dbp::sim::FirstAttemptInput): the same frame, noise, background and {config}.
int RunRender(const RenderArgs& args) {
  using namespace dbp::sim;
  const std::vector<const std::string*> outputs = {
      &args.depth_path,      &args.depth_npy_path,      &args.labels_path,
      &args.mask_path,       &args.intrinsics_path,     &args.background_path,
      &args.background_npy_path, &args.planner_config_path};
  bool any = false;
  for (const std::string* p : outputs) any |= !p->empty();
  if (!any) {
    throw std::invalid_argument(
        "render: give at least one output (--depth, --depth-npy, --labels, --mask, "
        "--intrinsics, --background, --background-npy, --planner-config)");
  }
  const Scenario scenario = LoadScenario(args.scenario);
  RoundOptions options;
  options.noise.models = ParseNoiseModels(args.noise, "--noise");
  options.planner = ScenarioPlannerOptions(scenario, args.config_path);
  World world(BuildScene(scenario, args.seed));
  const PopulateReport report = world.Populate(args.seed);
  Frame frame;
  const ExternalPlanInput input = FirstAttemptInput(world, options, args.seed, &frame);

  if (!args.depth_path.empty()) dbp::SaveDepthPng(args.depth_path, input.depth_m, 0.001);
  if (!args.depth_npy_path.empty()) dbp::SaveNpy(args.depth_npy_path, input.depth_m);
  if (!args.labels_path.empty()) dbp::SavePng(args.labels_path, frame.ids);
  if (!args.mask_path.empty()) dbp::SavePng(args.mask_path, input.mask);
  if (!args.intrinsics_path.empty()) dbp::SaveIntrinsicsJson(args.intrinsics_path, input.intrinsics);
  if (!args.background_path.empty()) {
    dbp::SaveDepthPng(args.background_path, input.background_m, 0.001);
  }
  if (!args.background_npy_path.empty()) dbp::SaveNpy(args.background_npy_path, input.background_m);
  if (!args.planner_config_path.empty()) {
    dbp::WriteFileBytes(args.planner_config_path, input.config_yaml);
  }

  std::cout << "scenario " << scenario.name << ", seed " << args.seed << ": "
            << world.PresentIds().size() << " of " << world.object_count()
            << " objects in the container, " << report.settle.removed_ids.size()
            << " removed (left the container), "
            << (report.settle.settled ? "settled" : "NOT settled (timed out)") << " after "
            << report.drop_steps + report.settle.steps << " steps ("
            << report.wall_time_s << " s); noise " << args.noise << "; planner seed {seed} = "
            << input.seed << "\n"
            << "wrote";
  const char* separator = " ";
  for (const std::string* p : outputs) {
    if (!p->empty()) {
      std::cout << separator << *p;
      separator = ", ";
    }
  }
  std::cout << "\n";
  return 0;
}

// The argument as a shell word (quoted when it holds anything but safe characters), so that the
// command recorded in run.json can be pasted back into a shell.
std::string QuoteArgument(const std::string& arg) {
  const bool safe = !arg.empty() && arg.find_first_not_of(
                                        "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                                        "0123456789-_./=:,+%@") == std::string::npos;
  if (safe) return arg;
  std::string q = "'";
  for (char c : arg) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dbp-sim: the Bullet validation world (YCB-like bins, ray-cast depth, grasp trials)"};
  app.require_subcommand(1);

  RenderArgs render_args;
  CLI::App* render =
      app.add_subcommand("render", "Drop a scenario's objects, settle, and write one depth frame");
  render
      ->add_option("--scenario", render_args.scenario,
                   "Built-in scenario (table-20, bin-45, cosmetics) or a scenario YAML file")
      ->required();
  render->add_option("--seed", render_args.seed, "Seed of the object draw and the drop poses")
      ->capture_default_str();
  render->add_option("--depth", render_args.depth_path,
                     "Output: 16-bit PNG depth in millimetres (0 = no reading), {depth}");
  render->add_option("--depth-npy", render_args.depth_npy_path,
                     "Output: NPY float32 depth in metres, exactly the rendered values, "
                     "{depth_npy}");
  render->add_option("--labels", render_args.labels_path,
                     "Output: 16-bit PNG object ids (0 = container/nothing, 1 + i = object i)");
  render->add_option("--mask", render_args.mask_path,
                     "Output: 8-bit PNG workspace mask (255 = the container's interior)");
  render->add_option("--intrinsics", render_args.intrinsics_path,
                     "Output: JSON intrinsics {fx, fy, cx, cy, width, height}, {intrinsics}");
  render->add_option("--background", render_args.background_path,
                     "Output: the empty container's depth, 16-bit PNG in millimetres, "
                     "{background}");
  render->add_option("--background-npy", render_args.background_npy_path,
                     "Output: the empty container's depth, NPY float32 in metres, "
                     "{background_npy}");
  render->add_option("--config", render_args.config_path,
                     "Planner options YAML read as dbp-sim run reads it (default: the "
                     "scenario's), for --planner-config");
  render->add_option("--planner-config", render_args.planner_config_path,
                     "Output: the planner options as YAML, {config}");
  render
      ->add_option("--noise", render_args.noise,
                   "Noise: none, or gaussian, gamma, dropout, quantise joined by '+'; seeded "
                   "as the round's first attempt, so the files are what an external planner "
                   "gets there")
      ->capture_default_str();

  const std::function<int()> run_trial = dbp::sim::cli::AddTrialCommand(app);
  const std::function<int()> run_check = dbp::sim::cli::AddCheckExternalCommand(app);
  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + QuoteArgument(argv[i]);
  const std::function<int()> run_sweep = dbp::sim::cli::AddRunCommand(app, command_line);
  const std::function<int()> run_merge = dbp::sim::cli::AddMergeCommand(app, command_line);
  const std::function<int()> run_dataset = dbp::sim::cli::AddDatasetCommand(app);
  CLI::App* dataset = app.get_subcommand("dataset");
  CLI::App* run = app.get_subcommand("run");
  CLI::App* merge = app.get_subcommand("merge");
  CLI::App* check = app.get_subcommand("check-external");

  const std::string first = argc >= 2 ? argv[1] : "";
  if (!first.empty() && first[0] != '-' && first != "render" && first != "trial" &&
      first != "run" && first != "merge" && first != "check-external" && first != "dataset") {
    std::cerr << "dbp-sim: error: unknown command '" << argv[1]
              << "' (expected render, trial, run, merge, check-external or dataset)\n";
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);  // help to stdout, errors (naming the option) to stderr
    return code == 0 ? 0 : 2;
  }
  try {
    if (render->parsed()) return RunRender(render_args);
    if (run->parsed()) return run_sweep();
    if (merge->parsed()) return run_merge();
    if (check->parsed()) return run_check();
    if (dataset->parsed()) return run_dataset();
    return run_trial();
  } catch (const std::invalid_argument& e) {
    std::cerr << "dbp-sim: error: " << e.what() << "\n";
    return 2;
  } catch (const dbp::IoError& e) {
    std::cerr << "dbp-sim: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "dbp-sim: error: " << e.what() << "\n";
    return 1;
  }
}
