// Training data for the ANN baseline from the simulated world (`dbp-sim dataset`): rendered depth
// frames with GG-CNN-style label maps (dbp/ann_dataset.h) drawn from the oracle's collision-free
// antipodal grasps of every visible object (Oracle::AntipodalGrasps). Per seed the scene is
// dropped and settled, then frames_per_seed times: render, label, write the noise-free frame and
// a noisy copy, and take the oracle's chosen object out (a pick without a trial) and settle.
//
// The train/test split of the catalogue (docs/ann.md): the types in AnnHeldOutTypes() are the
// test objects, never in training data; a scenario that holds one is refused unless
// allow_held_out is set.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dbp/ann_dataset.h"
#include "dbp/sim/experiment.h"

namespace dbp::sim {

/// The object types held back from training (the test objects): the cosmetic bottle and 7 of
/// the 21 YCB-like types of table-20 and bin-45 (a third).
const std::vector<std::string>& AnnHeldOutTypes();

struct DatasetOptions {
  /// Built-in scenario name or scenario YAML (LoadScenario).
  std::string scenario;
  /// Seeds of the scenes.
  SeedRange seeds{1, 1};
  /// Frames per seed, each after taking one more object out, in [1, 100]. Default 4.
  int frames_per_seed = 4;
  /// Noise of the noisy copy of each frame (ParseNoiseModels); "none" = no noisy copy. Default
  /// "gaussian+dropout+quantise" (docs/sim.md: the D435-like stages).
  std::string noise = "gaussian+dropout+quantise";
  /// Grasps per visible object drawn into the labels (the oracle's best), in [1, 1000].
  /// Default 12.
  int max_grasps_per_object = 12;
  /// How the grasps are drawn.
  AnnLabelOptions labels;
  /// Accept scenarios holding a held-out type (for test-object datasets only). Default false.
  bool allow_held_out = false;
  /// Output directory.
  std::string out_dir;

  /// Throws std::invalid_argument naming the field ("--frames", ...) and the value.
  void Validate() const;
};

/// What a dataset run made.
struct DatasetReport {
  int samples = 0;       ///< frames written (noise-free and noisy)
  int grasps = 0;        ///< grasps drawn, summed over the noise-free frames
  int empty_frames = 0;  ///< noise-free frames without any grasp
  double wall_time_s = 0.0;
};

/// Progress: seeds done of seeds in total.
using DatasetProgress = std::function<void(uint64_t done, uint64_t total, const DatasetReport&)>;

/// Writes the dataset. Throws std::invalid_argument for bad options or a scenario holding a
/// held-out type (naming it), IoError if a file cannot be written.
DatasetReport MakeAnnDataset(const DatasetOptions& options, const DatasetProgress& progress = {});

}  // namespace dbp::sim
