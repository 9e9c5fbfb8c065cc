// Helpers of the sweep tests (experiment_test.cpp, external_test.cpp): reading output files,
// running a sweep into a fresh directory, and the message of a thrown exception.
#pragma once

#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dbp/sim/experiment.h"
#include "fixture.h"

namespace dbp::sim::test_sweep {

inline std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The records of a .jsonl file.
inline std::vector<nlohmann::json> ReadLines(const std::filesystem::path& path) {
  std::vector<nlohmann::json> out;
  std::istringstream in(ReadText(path));
  for (std::string line; std::getline(in, line);) {
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  }
  return out;
}

// Runs the sweep and writes its outputs into the fresh directory test-tmp/<name>.
inline std::filesystem::path RunInto(const SweepOptions& options, const std::string& name) {
  const std::filesystem::path dir = test::TempDir(name);
  const SweepPlan plan = PrepareSweep(options);
  const SweepResult result = RunSweep(plan);
  WriteSweepOutputs(dir.string(), result.attempts, result.rounds,
                    RunInfo(plan, result, "test " + name, "test"));
  return dir;
}

// External planner options with the given time-out [s].
inline ExternalOptions QuickOptions(double timeout_s) {
  ExternalOptions o;
  o.timeout_s = timeout_s;
  return o;
}

template <typename F>
std::string ThrownMessage(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

}  // namespace dbp::sim::test_sweep
