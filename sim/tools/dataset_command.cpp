// dbp-sim dataset --scenario NAME|FILE --seeds A-B --out DIR [--frames N] [--noise MODEL]
//                 [--grasps-per-object N] [--allow-test-objects] [--progress bar|none]
#include "dataset_command.h"

#include <iostream>
#include <memory>
#include <sstream>

#include "dbp/sim/dataset.h"
#include "progress_bar.h"

namespace dbp::sim::cli {

std::function<int()> AddDatasetCommand(CLI::App& app) {
  auto options = std::make_shared<DatasetOptions>();
  auto seeds = std::make_shared<std::string>();
  auto progress = std::make_shared<std::string>("bar");
  CLI::App* cmd = app.add_subcommand(
      "dataset",
      "Write ANN training data: depth frames (noise-free and noisy) with per-pixel grasp labels "
      "from the oracle's collision-free antipodal grasps (docs/ann.md)");
  cmd->add_option("--scenario", options->scenario,
                  "Built-in scenario or a scenario YAML (training: fixtures/scenarios/ann/train-table.yaml "
                  "and train-bin.yaml; they hold no held-out type)")
      ->required();
  cmd->add_option("--seeds", *seeds, "Seeds A-B (both included), or one seed A")->required();
  cmd->add_option("--out", options->out_dir, "Output directory (dataset.json and the frames)")
      ->required();
  cmd->add_option("--frames", options->frames_per_seed,
                  "Frames per seed, one object taken out between two")
      ->capture_default_str();
  cmd->add_option("--noise", options->noise,
                  "Noise of each frame's noisy copy (none = no copy)")
      ->capture_default_str();
  cmd->add_option("--grasps-per-object", options->max_grasps_per_object,
                  "The oracle's best grasps per visible object drawn into the labels")
      ->capture_default_str();
  cmd->add_flag("--allow-test-objects", options->allow_held_out,
                "Accept a scenario with held-out test objects (for test data only)");
  cmd->add_option("--progress", *progress, "bar (on stderr) or none")->capture_default_str();
  return [options, seeds, progress]() {
    options->seeds = ParseSeedRange(*seeds, "--seeds");
    if (*progress != "bar" && *progress != "none") {
      throw std::invalid_argument("--progress: expected bar or none, got '" + *progress + "'");
    }
    dbp::cli::ProgressBar bar("dbp-sim dataset", *progress == "bar");
    const DatasetReport report =
        MakeAnnDataset(*options, [&](uint64_t done, uint64_t total, const DatasetReport& r) {
          bar.Update(static_cast<long long>(done), static_cast<long long>(total),
                     "seeds, " + std::to_string(r.samples) + " frames, " +
                         std::to_string(r.grasps) + " grasps");
        });
    std::cout << "dbp-sim dataset: " << report.samples << " frames (" << report.grasps
              << " grasps drawn on the noise-free ones, " << report.empty_frames
              << " without a grasp) in " << options->out_dir << ", " << report.wall_time_s
              << " s\n";
    return 0;
  };
}

}  // namespace dbp::sim::cli
