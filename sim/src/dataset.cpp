// `dbp-sim dataset`: ANN training data from the world (dataset.h).
#include "dbp/sim/dataset.h"

#include <algorithm>
#include <chrono>
#include <sstream>

#include "dbp/sim/noise.h"
#include "dbp/sim/oracle.h"
#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"

namespace dbp::sim {

const std::vector<std::string>& AnnHeldOutTypes() {
  static const std::vector<std::string> kTypes = {
      "cosmetic",   "tomato_soup_can", "pear", "plum", "flat_screwdriver",
      "racquetball", "cup",            "rubiks_cube"};
  return kTypes;
}

void DatasetOptions::Validate() const {
  const auto bad = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument(field + ": " + what);
  };
  if (scenario.empty()) bad("--scenario", "must not be empty");
  if (frames_per_seed < 1 || frames_per_seed > 100) {
    bad("--frames", "must be in [1, 100], got " + std::to_string(frames_per_seed));
  }
  if (max_grasps_per_object < 1 || max_grasps_per_object > 1000) {
    bad("--grasps-per-object", "must be in [1, 1000], got " + std::to_string(max_grasps_per_object));
  }
  if (out_dir.empty()) bad("--out", "give the output directory");
  ParseNoiseModels(noise, "--noise");
  labels.Validate();
}

DatasetReport MakeAnnDataset(const DatasetOptions& options, const DatasetProgress& progress) {
  options.Validate();
  const auto start = std::chrono::steady_clock::now();
  const Scenario scenario = LoadScenario(options.scenario);
  NoiseOptions noise;
  noise.models = ParseNoiseModels(options.noise, "--noise");
  const bool noisy = !(noise.models.empty() ||
                       (noise.models.size() == 1 && noise.models[0] == NoiseModel::kNone));
  DatasetReport report;
  std::unique_ptr<AnnDatasetWriter> writer;
  const uint64_t total = options.seeds.size();
  for (uint64_t seed = options.seeds.first; seed <= options.seeds.last; ++seed) {
    const Scene scene = BuildScene(scenario, seed);
    if (!options.allow_held_out) {
      for (const ObjectType& t : scene.objects) {
        const auto& held = AnnHeldOutTypes();
        if (std::find(held.begin(), held.end(), t.name) != held.end()) {
          throw std::invalid_argument("--scenario: " + scenario.name + " holds '" + t.name +
                                      "', a held-out test object (docs/ann.md); training data "
                                      "leave it out (--allow-test-objects for test data)");
        }
      }
    }
    World world(scene);
    world.Populate(seed);
    const GripperModel gripper = SceneGripper(scene);
    Oracle oracle(scene, gripper, OracleOptionsFor(TrialOptions()));
    const Intrinsics& k = scene.camera.intrinsics;
    if (!writer) {
      nlohmann::json info = {{"scenario", scenario.name},
                             {"seeds", std::to_string(options.seeds.first) + "-" +
                                           std::to_string(options.seeds.last)},
                             {"frames_per_seed", options.frames_per_seed},
                             {"noise", options.noise},
                             {"max_grasps_per_object", options.max_grasps_per_object},
                             {"held_out_types", AnnHeldOutTypes()},
                             {"allow_held_out", options.allow_held_out}};
      writer = std::make_unique<AnnDatasetWriter>(options.out_dir, k.width, k.height, info);
    }
    for (int f = 0; f < options.frames_per_seed && !world.PresentIds().empty(); ++f) {
      const Frame frame = world.Render();
      std::vector<Grasp> grasps = oracle.AntipodalGrasps(world, options.max_grasps_per_object);
      // Best last: it wins where rectangles overlap (DrawAnnLabels).
      std::stable_sort(grasps.begin(), grasps.end(),
                       [](const Grasp& a, const Grasp& b) { return a.score > b.score; });
      std::vector<AnnGraspLabel> labels;
      for (const Grasp& g : grasps) labels.push_back({g.center_px, g.angle_deg, g.width_px, g.width_m});
      report.grasps += static_cast<int>(labels.size());
      report.empty_frames += labels.empty();
      AnnSample sample;
      std::ostringstream name;
      name << scenario.name << "_s" << seed << "_f" << f;
      sample.name = name.str() + "_clean";
      sample.depth_m = frame.depth_m;
      sample.mask = frame.mask;
      sample.labels = DrawAnnLabels(k.width, k.height, labels, options.labels);
      sample.meta = {{"scenario", scenario.name}, {"seed", seed}, {"frame", f},
                     {"noise", "none"}, {"grasps", labels.size()},
                     {"objects", world.PresentIds().size()}};
      writer->Add(sample);
      ++report.samples;
      if (noisy) {
        sample.name = name.str() + "_noisy";
        sample.depth_m = ApplyNoise(frame.depth_m, noise, seed * 1000 + static_cast<uint64_t>(f));
        sample.meta["noise"] = options.noise;
        writer->Add(sample);
        ++report.samples;
      }
      // A pick without a trial: the oracle's choice leaves, the rest settles.
      const PlanResult plan = oracle.Plan(world, PlanInput());
      if (plan.status != PlanStatus::kOk) break;
      world.RemoveObject(plan.grasps.front().cluster_id);
      world.Settle();
    }
    report.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (progress) progress(seed - options.seeds.first + 1, total, report);
  }
  if (writer) writer->Finish();
  return report;
}

}  // namespace dbp::sim
