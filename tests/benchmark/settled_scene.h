// A settled scene of a scenario and a grasp to try on it, shared by the trial benchmarks.
#pragma once

#include <map>
#include <memory>
#include <stdexcept>
#include <string>

#include "dbp/sim/round.h"
#include "dbp/sim/scenario.h"

namespace dbp::sim {

inline const GripperModel& Model() {
  static const GripperModel m = LoadGripperUrdf(DefaultGripperUrdfPath());
  return m;
}

// A built-in scenario's name, or "mesh-bin" for fixtures/scenarios/mesh-bin.yaml.
inline std::string ScenarioName(const std::string& name) {
  if (name == "mesh-bin") return std::string(DBP_SOURCE_DIR) + "/fixtures/scenarios/mesh-bin.yaml";
  return name;
}

inline PlannerOptions PcaPlanner() {
  PlannerOptions planner;
  planner.method = Method::kPca;
  planner.grasps_per_cluster = 3;
  return planner;
}

struct SettledScene {
  std::unique_ptr<World> world;
  WorldSnapshot settled;
  WorldGrasp grasp;  ///< the first of PCA's first three grasps that succeeds, else its best
  TrialOptions options;
};

// Seed 1 of the scenario, populated, and its grasp: built once per scenario and process.
inline const SettledScene& Settled(const std::string& name) {
  static std::map<std::string, std::unique_ptr<SettledScene>> scenes;
  auto& slot = scenes[name];
  if (slot) return *slot;
  slot = std::make_unique<SettledScene>();
  SettledScene& s = *slot;
  s.world = std::make_unique<World>(BuildScene(LoadScenario(ScenarioName(name)), 1));
  s.world->Populate(1);
  s.settled = s.world->Snapshot();
  const Frame frame = s.world->Render();
  PlanInput input;
  input.depth_m = frame.depth_m;
  input.intrinsics = frame.intrinsics;
  input.workspace.mask = frame.mask;
  const PlanResult plan = Plan(input, PcaPlanner());
  if (plan.grasps.empty()) throw std::runtime_error(name + ": no grasp: " + plan.message);
  const Eigen::AlignedBox3d interior = s.world->ContainerInterior();
  s.options.reach_xy_m = Eigen::AlignedBox2d(interior.min().head<2>(), interior.max().head<2>());
  s.grasp = ToWorldGrasp(plan.grasps.front(), frame.X_WC);
  for (size_t i = 0; i < plan.grasps.size() && i < 3; ++i) {
    const WorldGrasp w = ToWorldGrasp(plan.grasps[i], frame.X_WC);
    s.world->Restore(s.settled);
    if (RunTrial(s.world->dynamics_world(), Model(), w, s.options).outcome ==
        TrialOutcome::kSuccess) {
      s.grasp = w;
      break;
    }
  }
  return s;
}

}  // namespace dbp::sim
