// The validation world's speed: populating and settling the built-in scenarios, and rendering a
// 640x480 frame (the fast path, and Bullet's rayTest for comparison on a small image).
//
// Targets (the simulation issue): settle bin-45 in <= 1 s wall; <= 10 ms per 640x480 frame on one
// core. Run: build/bin/sim_benchmark (add --benchmark_repetitions=5 for spread).
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "dbp/sim/scenario.h"
#include "dbp/sim/world.h"

namespace {

using dbp::sim::BuildScene;
using dbp::sim::Camera;
using dbp::sim::Frame;
using dbp::sim::LoadScenario;
using dbp::sim::Scenario;
using dbp::sim::World;

// Drop and settle a scenario with seed state.range(0), in a fresh world each iteration.
void BM_Populate(benchmark::State& state, const char* name) {
  const Scenario scenario = LoadScenario(name);
  const uint64_t seed = static_cast<uint64_t>(state.range(0));
  int64_t steps = 0, removed = 0, timeouts = 0, objects = 0;
  for (auto _ : state) {
    state.PauseTiming();
    World world(BuildScene(scenario, seed));
    state.ResumeTiming();
    const dbp::sim::PopulateReport r = world.Populate(seed);
    steps += r.drop_steps + r.settle.steps;
    removed += static_cast<int64_t>(r.settle.removed_ids.size());
    timeouts += r.settle.settled ? 0 : 1;
    objects += r.dropped;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["steps"] = steps / n;
  state.counters["objects"] = objects / n;
  state.counters["removed"] = removed / n;
  state.counters["timeouts"] = timeouts / n;
}
BENCHMARK_CAPTURE(BM_Populate, bin_45, "bin-45")
    ->DenseRange(1, 4)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Populate, cosmetics, "cosmetics")
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Populate, table_20, "table-20")
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// The multi-hull mesh benchmark (physics_benchmark has its trials).
BENCHMARK_CAPTURE(BM_Populate, mesh_bin, DBP_SOURCE_DIR "/fixtures/scenarios/mesh-bin.yaml")
    ->Arg(1)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// One settled scene per scenario, shared by the render benchmarks.
World& Settled(const char* name) {
  static std::map<std::string, std::unique_ptr<World>> worlds;
  auto& w = worlds[name];
  if (!w) {
    w = std::make_unique<World>(BuildScene(LoadScenario(name), 1));
    w->Populate(1);
  }
  return *w;
}

// The fast path into a reused frame (what a render loop does), every tile traced.
void BM_Render(benchmark::State& state, const char* name) {
  World& world = Settled(name);
  Camera camera(world.scene().camera);
  Frame frame;
  camera.RenderInto(world, &frame);  // builds the Embree scene once
  for (auto _ : state) {
    camera.Invalidate();  // else nothing changed and nothing is traced
    camera.RenderInto(world, &frame);
    benchmark::DoNotOptimize(frame.depth_m.data);
  }
  state.counters["pixels"] = static_cast<double>(frame.depth_m.total());
}
BENCHMARK_CAPTURE(BM_Render, bin_45, "bin-45")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Render, cosmetics, "cosmetics")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Render, table_20, "table-20")->Unit(benchmark::kMillisecond)->UseRealTime();

// As in a round: after one object was taken out (in turn, from the settled scene) and the rest
// resettled for 0.25 s, the camera that saw the scene before renders it again; it traces only the
// tiles that may see what moved. Counter: traced = the share of the image's tiles traced.
void BM_RenderAfterAttempt(benchmark::State& state, const char* name) {
  World& world = Settled(name);
  const dbp::sim::WorldSnapshot settled = world.Snapshot();
  Camera camera(world.scene().camera);
  Frame frame;
  int next = 0;
  double traced = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    world.Restore(settled);
    camera.RenderInto(world, &frame);
    const std::vector<int> ids = world.PresentIds();
    world.RemoveObject(ids[next++ % ids.size()]);
    world.Step(60);
    state.ResumeTiming();
    camera.RenderInto(world, &frame);
    benchmark::DoNotOptimize(frame.depth_m.data);
    traced += static_cast<double>(camera.last_render().traced_tiles) / camera.last_render().tiles;
  }
  world.Restore(settled);
  state.counters["traced"] = traced / static_cast<double>(state.iterations());
}
BENCHMARK_CAPTURE(BM_RenderAfterAttempt, bin_45, "bin-45")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderAfterAttempt, cosmetics, "cosmetics")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderAfterAttempt, table_20, "table-20")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// A fresh Frame each time (allocation included), after an object was removed: only its tiles are
// traced again.
void BM_RenderAfterRemoval(benchmark::State& state) {
  World world(BuildScene(LoadScenario("bin-45"), 1));
  world.Populate(1);
  Camera camera(world.scene().camera);
  camera.Render(world);
  int next = 1;
  for (auto _ : state) {
    state.PauseTiming();
    if (next <= world.object_count()) world.RemoveObject(next++);
    state.ResumeTiming();
    const Frame f = camera.Render(world);
    benchmark::DoNotOptimize(f.depth_m.data);
  }
}
BENCHMARK(BM_RenderAfterRemoval)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(20);

// Bullet's own rayTest per pixel on a 160x120 image of the same bin (the reference path).
void BM_RenderWithBulletSmall(benchmark::State& state) {
  World& world = Settled("bin-45");
  dbp::sim::CameraSpec spec = world.scene().camera;
  spec.intrinsics.width = 160;
  spec.intrinsics.height = 120;
  spec.intrinsics.fx = spec.intrinsics.fy = 615.0 / 4;
  spec.intrinsics.cx = 79.5;
  spec.intrinsics.cy = 59.5;
  for (auto _ : state) {
    const Frame f = dbp::sim::RenderWithBullet(world, spec);
    benchmark::DoNotOptimize(f.depth_m.data);
  }
  state.counters["us_per_ray"] = benchmark::Counter(
      160.0 * 120.0 * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                benchmark::Counter::kInvert);
}
BENCHMARK(BM_RenderWithBulletSmall)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
