// Where a sweep's physics time goes, per scenario: a trial, the settle after it, and a short round,
// on the piles (bin-45, cosmetics) and on the multi-hull mesh benchmark (mesh-bin,
// fixtures/scenarios/mesh-bin.yaml). Targets (the physics-speed issue, 2 cores): a trial in a
// 26-object multi-hull bin <= 0.5 s on average, a round's drop and settle <= 1 s; bin-45 and
// cosmetics >= 8 attempts/s with --jobs 2. docs/performance.md records the numbers.
//
//   BM_Step/S            one physics step of scene S (seed 1) settled, every object awake
//   BM_Trial/S           scene S (seed 1) settled, the first of PCA's ranked grasps that succeeds
//                        (of the first three; else the best): one trial from the settled state
//   BM_SettleAfterTrial/S  that trial run (not timed), the held object taken out, then the settle
//   BM_Round/S           a round of at most three PCA attempts from the settled scene
//
// Counters: pairs = the broadphase's overlapping pairs, manifolds = contact manifolds (one per
// pair of convex parts whose boxes overlap), points = contact points, steps = physics steps, frozen
// = objects held fixed in the trial, objects = awake in the trial (present less frozen), clear_at =
// the step from which the gripper was clear of the rest and held them fixed too (-1: never),
// attempts = attempts of the round. The populate (drop and settle) of every scenario, mesh-bin
// included, is sim_benchmark's BM_Populate. Run: build/bin/physics_benchmark
// [--benchmark_filter=mesh_bin].
#include <benchmark/benchmark.h>

#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "settled_scene.h"

namespace dbp::sim {
namespace {

void BM_Trial(benchmark::State& state, const char* name) {
  const SettledScene& s = Settled(name);
  TrialResult r;
  for (auto _ : state) {
    state.PauseTiming();
    s.world->Restore(s.settled);
    state.ResumeTiming();
    r = RunTrial(s.world->dynamics_world(), Model(), s.grasp, s.options);
    benchmark::DoNotOptimize(r.steps);
  }
  state.counters["steps"] = r.steps;
  state.counters["frozen"] = r.frozen_objects;
  state.counters["objects"] = static_cast<double>(s.world->PresentIds().size()) - r.frozen_objects;
  state.counters["clear_at"] = r.clear_at_step;
  state.SetLabel(ToString(r.outcome));
}

// One physics step of the settled scene with every object awake (five untimed steps first, so
// that the contact manifolds exist as in a running world).
void BM_Step(benchmark::State& state, const char* name) {
  const SettledScene& s = Settled(name);
  const double dt = s.world->scene().physics.time_step_s;
  for (auto _ : state) {
    state.PauseTiming();
    s.world->Restore(s.settled);  // a new dynamics world
    for (int id : s.world->PresentIds()) s.world->object_body(id)->activate(true);
    for (int k = 0; k < 5; ++k) s.world->dynamics_world().stepSimulation(dt, 0, dt);
    state.ResumeTiming();
    s.world->dynamics_world().stepSimulation(dt, 0, dt);
  }
  btMultiBodyDynamicsWorld& world = s.world->dynamics_world();
  btDispatcher& dispatcher = *world.getDispatcher();
  int points = 0;
  for (int i = 0; i < dispatcher.getNumManifolds(); ++i) {
    points += dispatcher.getManifoldByIndexInternal(i)->getNumContacts();
  }
  state.counters["objects"] = static_cast<double>(s.world->PresentIds().size());
  state.counters["pairs"] =
      world.getBroadphase()->getOverlappingPairCache()->getNumOverlappingPairs();
  state.counters["manifolds"] = dispatcher.getNumManifolds();
  state.counters["points"] = points;
}

void BM_SettleAfterTrial(benchmark::State& state, const char* name) {
  const SettledScene& s = Settled(name);
  SettleReport settle;
  for (auto _ : state) {
    state.PauseTiming();
    s.world->Restore(s.settled);
    const TrialResult r = RunTrial(s.world->dynamics_world(), Model(), s.grasp, s.options);
    for (int id : r.held_ids) s.world->RemoveObject(id);
    state.ResumeTiming();
    settle = s.world->Settle();
    benchmark::DoNotOptimize(settle.steps);
  }
  state.counters["steps"] = settle.steps;
  state.counters["settled"] = settle.settled;
}

void BM_Round(benchmark::State& state, const char* name) {
  const SettledScene& s = Settled(name);
  RoundOptions options;
  options.planner = PcaPlanner();
  options.trial = s.options;
  options.max_attempts = 3;
  RoundResult r;
  for (auto _ : state) {
    state.PauseTiming();
    s.world->Restore(s.settled);
    state.ResumeTiming();
    r = RunRound(*s.world, Model(), options, 1);
    benchmark::DoNotOptimize(r.successes);
  }
  state.counters["attempts"] = static_cast<double>(r.attempts.size());
  state.counters["successes"] = r.successes;
}

#define DBP_PHYSICS_BENCHMARKS(tag, name)                                                          \
  BENCHMARK_CAPTURE(BM_Step, tag, name)->Unit(benchmark::kMillisecond)->UseRealTime();             \
  BENCHMARK_CAPTURE(BM_Trial, tag, name)->Unit(benchmark::kMillisecond)->UseRealTime();            \
  BENCHMARK_CAPTURE(BM_SettleAfterTrial, tag, name)->Unit(benchmark::kMillisecond)->UseRealTime(); \
  BENCHMARK_CAPTURE(BM_Round, tag, name)                                                           \
      ->Unit(benchmark::kMillisecond)                                                              \
      ->UseRealTime()                                                                              \
      ->Iterations(1)

DBP_PHYSICS_BENCHMARKS(bin_45, "bin-45");
DBP_PHYSICS_BENCHMARKS(cosmetics, "cosmetics");
DBP_PHYSICS_BENCHMARKS(mesh_bin, "mesh-bin");

}  // namespace
}  // namespace dbp::sim

BENCHMARK_MAIN();
