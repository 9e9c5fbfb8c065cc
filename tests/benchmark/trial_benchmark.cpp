// Grasp-trial speed. Targets (the simulation issue): one trial in the full 45-object bin <= 0.3 s
// wall; a single-object trial was measured at about 23 ms.
//
//   BM_SingleObjectTrial  a 60 x 40 x 100 mm box alone on the floor, grasped across its middle
//   BM_BinTrial           bin-45 (seed 1) settled, the first of the PCA planner's first three
//                         ranked grasps that succeeds (the best one if none does); every
//                         iteration restores the settled state first (not timed)
//   BM_BinTrialNoFreeze   the same with every object in the physics (freeze_distant_objects off)
//
// Counters: steps = physics steps of the trial, success = 1 if it succeeded, frozen = objects held
// fixed during the trial (TrialOptions::freeze_distant_objects).
#include <benchmark/benchmark.h>

#include <memory>

#include "settled_scene.h"

namespace dbp::sim {
namespace {

void BM_SingleObjectTrial(benchmark::State& state) {
  WorldGrasp grasp;
  grasp.p_WG = Eigen::Vector3d(0, 0, 0.07);
  grasp.width_m = 0.07;
  TrialResult r;
  for (auto _ : state) {
    state.PauseTiming();
    auto bench = std::make_unique<GraspBench>();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0, 0, 0.05);
    bench->AddBox({0.04, 0.06, 0.1}, X, 0.2);
    bench->Settle();
    state.ResumeTiming();
    r = RunTrial(bench->world(), Model(), grasp);
    benchmark::DoNotOptimize(r.steps);
    state.PauseTiming();
    bench.reset();
    state.ResumeTiming();
  }
  state.counters["steps"] = r.steps;
  state.counters["success"] = r.outcome == TrialOutcome::kSuccess;
}
BENCHMARK(BM_SingleObjectTrial)->Unit(benchmark::kMillisecond);

void BM_BinTrial(benchmark::State& state, bool freeze) {
  const SettledScene& bin = Settled("bin-45");
  TrialOptions options = bin.options;
  options.freeze_distant_objects = freeze;
  TrialResult r;
  for (auto _ : state) {
    state.PauseTiming();
    bin.world->Restore(bin.settled);
    state.ResumeTiming();
    r = RunTrial(bin.world->dynamics_world(), Model(), bin.grasp, options);
    benchmark::DoNotOptimize(r.steps);
  }
  state.counters["steps"] = r.steps;
  state.counters["success"] = r.outcome == TrialOutcome::kSuccess;
  state.counters["frozen"] = r.frozen_objects;
  state.SetLabel(ToString(r.outcome));
}
BENCHMARK_CAPTURE(BM_BinTrial, Freeze, true)->Name("BM_BinTrial")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_BinTrial, NoFreeze, false)
    ->Name("BM_BinTrialNoFreeze")
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace dbp::sim

BENCHMARK_MAIN();
