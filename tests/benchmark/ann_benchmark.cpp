// The ANN baseline's plan (Method::kAnn: input preparation, network, best cells) on seeded
// synthetic 640x480 clutter frames, one thread. Target: <= 20 ms per frame. The
// weights do not change the time (the network has no data-dependent branches), so a seeded
// network stands in for the shipped one.
#include <benchmark/benchmark.h>

#include <map>
#include <string>

#include <opencv2/core.hpp>

#include "clutter_frame.h"
#include "dbp/ann.h"
#include "dbp/planner.h"

namespace dbp {
namespace {

void BM_AnnPlan(benchmark::State& state) {
  cv::setNumThreads(1);
  SetAnnThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) {
    PlanInput in;
    in.depth_m = bench::ClutterFrame(1000 + i);
    in.intrinsics = test::TestIntrinsics(640, 480);
    frames.push_back(in);
  }
  PlannerOptions options;
  options.method = Method::kAnn;
  options.ann.model = std::make_shared<const AnnModel>(AnnModel(1));
  options.ann.min_quality = 0.0;
  size_t i = 0, grasps = 0;
  std::map<std::string, double> stage_ms;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    grasps += r.grasps.size();
    for (const char* stage : {"ann_input", "ann_network", "ann_grasps"}) {
      stage_ms[stage] += r.timing_ms.at(stage);
    }
    benchmark::DoNotOptimize(r.grasps.data());
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["grasps"] = benchmark::Counter(static_cast<double>(grasps) / n);
  for (const auto& [stage, ms] : stage_ms) state.counters[stage + "_ms"] = benchmark::Counter(ms / n);
}
BENCHMARK(BM_AnnPlan)->Unit(benchmark::kMillisecond);

void BM_AnnNetwork(benchmark::State& state) {
  SetAnnThreads(1);
  const AnnModel model(1);
  const AnnInput in = PrepareAnnInput(bench::ClutterFrame(1000), Workspace());
  for (auto _ : state) benchmark::DoNotOptimize(model.Predict(in).quality.data);
}
BENCHMARK(BM_AnnNetwork)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace dbp

BENCHMARK_MAIN();
