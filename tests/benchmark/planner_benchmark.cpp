// The whole DBP plan and its stages on seeded synthetic 640x480 clutter frames, one thread.
// Target (issue): <= 2 ms median for the full DBP plan with p = 0.1, n = 20. Where the time goes
// and how to measure it: docs/performance.md.
#include <benchmark/benchmark.h>

#include <map>
#include <string>

#include <opencv2/core.hpp>

#include "clutter_frame.h"
#include "dbp/planner.h"

namespace dbp {
namespace {

PlanInput Frame(int index) {
  PlanInput in;
  in.depth_m = bench::ClutterFrame(1000 + index);
  in.intrinsics = test::TestIntrinsics(640, 480);
  return in;
}

void BM_Plan(benchmark::State& state, Method method) {
  cv::setNumThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(Frame(i));
  PlannerOptions options;
  options.method = method;
  size_t i = 0, grasps = 0, clusters = 0;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    grasps += r.grasps.size();
    clusters += r.diagnostics.regions.size();
    benchmark::DoNotOptimize(r.grasps.data());
  }
  state.counters["clusters"] = benchmark::Counter(static_cast<double>(clusters) /
                                                  static_cast<double>(state.iterations()));
  state.counters["grasps"] =
      benchmark::Counter(static_cast<double>(grasps) / static_cast<double>(state.iterations()));
}
BENCHMARK_CAPTURE(BM_Plan, dbp, Method::kDbp)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Plan, pca, Method::kPca)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Plan, random, Method::kRandom)->Unit(benchmark::kMillisecond);

// The DBP plan with the four options the simulation's sweeps add (fixtures/planners/*.yaml):
// the top band (a second filter pass, a flood fill, two more DBSCAN passes), c as a fraction of
// x_l, the reach cap and skip_too_wide (one modifier walk per ranked candidate until one fits).
void BM_PlanSimAdapted(benchmark::State& state) {
  cv::setNumThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(Frame(i));
  PlannerOptions options;
  options.regions.top_band_m = 0.04;
  options.evaluator.c_fraction = 0.6;
  options.reach.max_grip_depth_m = 0.045;
  options.modifier.skip_too_wide = true;
  size_t i = 0, clusters = 0;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    clusters += r.diagnostics.regions.size();
    benchmark::DoNotOptimize(r.grasps.data());
  }
  state.counters["clusters"] = benchmark::Counter(static_cast<double>(clusters) /
                                                  static_cast<double>(state.iterations()));
}
BENCHMARK(BM_PlanSimAdapted)->Unit(benchmark::kMillisecond);

// DBP+ (Method::kDbpPlus), target <= 5 ms median on one core: with the paper's
// options, and with the four options of the simulation's sweeps (fixtures/planners/*.yaml).
void BM_PlanDbpPlus(benchmark::State& state, bool sim_options) {
  cv::setNumThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(Frame(i));
  PlannerOptions options;
  options.method = Method::kDbpPlus;
  if (sim_options) {
    options.regions.top_band_m = 0.04;
    options.evaluator.c_fraction = 0.6;
    options.reach.max_grip_depth_m = 0.045;
    options.modifier.skip_too_wide = true;
  }
  size_t i = 0, grasps = 0;
  // Each stage's mean wall time (PlanResult::timing_ms) as a counter, in ms.
  std::map<std::string, double> stage_ms;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    grasps += r.grasps.size();
    for (const auto& [stage, ms] : r.timing_ms) stage_ms[stage] += ms;
    benchmark::DoNotOptimize(r.grasps.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["grasps"] = benchmark::Counter(static_cast<double>(grasps) / iterations);
  for (const auto& [stage, ms] : stage_ms) state.counters[stage + "_ms"] = ms / iterations;
}
BENCHMARK_CAPTURE(BM_PlanDbpPlus, paper_options, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PlanDbpPlus, sim_options, true)->Unit(benchmark::kMillisecond);

// The DBP plan with the GMM fitted in kWeighted1d mode, and with each EM kernel (all give the
// same plan; docs/performance.md). An unsupported kernel is skipped.
void BM_PlanWeighted1d(benchmark::State& state) {
  cv::setNumThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(Frame(i));
  PlannerOptions options;
  options.evaluator.gmm_mode = GmmMode::kWeighted1d;
  size_t i = 0;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    benchmark::DoNotOptimize(r.grasps.data());
  }
}
BENCHMARK(BM_PlanWeighted1d)->Unit(benchmark::kMillisecond);

void BM_PlanGmmKernel(benchmark::State& state, GmmKernel kernel) {
  if (!GmmKernelSupported(kernel)) {
    state.SkipWithError("kernel not supported on this CPU");
    return;
  }
  cv::setNumThreads(1);
  std::vector<PlanInput> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(Frame(i));
  const PlannerOptions options;
  SetGmmKernel(kernel);
  size_t i = 0;
  for (auto _ : state) {
    const PlanResult r = Plan(frames[i++ % frames.size()], options);
    benchmark::DoNotOptimize(r.grasps.data());
  }
  SetGmmKernel(GmmKernel::kAuto);
}
BENCHMARK_CAPTURE(BM_PlanGmmKernel, reference, GmmKernel::kReference)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PlanGmmKernel, vector, GmmKernel::kVector)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PlanGmmKernel, vector_avx2, GmmKernel::kVectorAvx2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PlanGmmKernel, vector_avx512, GmmKernel::kVectorAvx512)
    ->Unit(benchmark::kMillisecond);

// Each stage alone, on frame 0.
struct Stages {
  PlanInput in = Frame(0);
  PlannerOptions options;
  PixelSet kept = FilterDepth(in.depth_m, in.workspace, options.filter);
  Clusters clusters = Cluster(kept.pixels, 640, 480, options.dbscan);
  std::vector<Region> regions = DescribeRegions(kept, clusters);
  std::vector<Candidate> candidates = GenerateCandidates(regions, options.candidates);
  cv::Mat ddi = ComputeDdi(in.depth_m, options.ddi);
  cv::Mat labels = LabelImage(kept, clusters);
};
const Stages& GetStages() {
  static const Stages s;
  return s;
}

void BM_Filter(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) benchmark::DoNotOptimize(FilterDepth(s.in.depth_m, s.in.workspace, s.options.filter));
}
BENCHMARK(BM_Filter)->Unit(benchmark::kMicrosecond);

void BM_Dbscan(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) benchmark::DoNotOptimize(Cluster(s.kept.pixels, 640, 480, s.options.dbscan));
  state.counters["points"] = static_cast<double>(s.kept.pixels.size());
}
BENCHMARK(BM_Dbscan)->Unit(benchmark::kMicrosecond);

void BM_Regions(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) {
    benchmark::DoNotOptimize(DescribeRegions(s.kept, s.clusters));
    benchmark::DoNotOptimize(LabelImage(s.kept, s.clusters));
  }
}
BENCHMARK(BM_Regions)->Unit(benchmark::kMicrosecond);

// The two halves of BM_Regions.
void BM_DescribeRegions(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) benchmark::DoNotOptimize(DescribeRegions(s.kept, s.clusters));
}
BENCHMARK(BM_DescribeRegions)->Unit(benchmark::kMicrosecond);

void BM_LabelImage(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) benchmark::DoNotOptimize(LabelImage(s.kept, s.clusters));
}
BENCHMARK(BM_LabelImage)->Unit(benchmark::kMicrosecond);

void BM_Ddi(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) benchmark::DoNotOptimize(ComputeDdi(s.in.depth_m, s.options.ddi));
}
BENCHMARK(BM_Ddi)->Unit(benchmark::kMicrosecond);

void BM_Evaluate(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        EvaluateCandidates(s.ddi, s.regions, s.candidates, s.in.intrinsics.fx, s.options.evaluator));
  }
  state.counters["candidates"] = static_cast<double>(s.candidates.size());
}
BENCHMARK(BM_Evaluate)->Unit(benchmark::kMicrosecond);

void BM_Refine(benchmark::State& state) {
  const Stages& s = GetStages();
  for (auto _ : state) {
    for (const Region& r : s.regions) {
      benchmark::DoNotOptimize(
          ModifyGrasp(s.labels, r, r.centroid_px, 30.0, s.in.intrinsics.fx, s.options.modifier));
      benchmark::DoNotOptimize(ReachDepth(r, s.options.reach));
    }
  }
}
BENCHMARK(BM_Refine)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace dbp

BENCHMARK_MAIN();
