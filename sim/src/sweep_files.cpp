// A sweep directory: run.json, writing every output file, reading one back, and merging shards.
#include "dbp/sim/experiment.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <opencv2/imgcodecs.hpp>

#include "dbp/config.h"
#include "dbp/sim/plots.h"

#include "experiment_internal.h"

namespace dbp::sim {
using namespace internal;

namespace {

json RoundSettings(const SweepOptions& o) {
  return {{"max_attempts", o.max_attempts},
          {"max_consecutive_failures", o.max_consecutive_failures},
          {"failure_memory", o.failure_memory},
          {"avoid_radius_m", o.avoid_radius_m},
          {"forget", o.forget}};
}

// The external cells' names and commands.
json ExternalCommands(const SweepPlan& plan) {
  json commands = json::object();
  for (const SweepPlan::Cell& c : plan.cells) {
    if (c.method.external) commands[c.method.name] = c.method.command;
  }
  return commands;
}

// The key of the settings that merge unites (a name must mean the same command everywhere)
// instead of comparing.
constexpr const char* kExternalCommands = "external_commands";

// What merge compares between runs of the same scenario.
json Settings(const SweepPlan& plan, const std::string& version) {
  return {{"scenario", plan.scenario.name},
          {"version", version},
          {"scenario_hash", Fingerprint(plan.scenario_text)},
          {"planner_yaml", ToYaml(plan.planner)},
          {"noise", plan.options.noise},
          {"round", RoundSettings(plan.options)},
          {"trial",
           {{"descent", plan.options.descent},
            {"push_force_limit_n", plan.options.push_force_limit_n},
            {"freeze_when_clear", plan.options.freeze_when_clear}}},
          {"external", {{"timeout_s", plan.options.external.timeout_s}}},
          {kExternalCommands, ExternalCommands(plan)}};
}

// Adds `run`'s external cell names to `commands` (name -> command, and where it came from);
// throws when a name stood for another command before.
void UniteExternalCommands(const json& settings, const std::string& dir, const std::string& where,
                           std::map<std::string, std::pair<std::string, std::string>>* commands) {
  const auto it = settings.find(kExternalCommands);
  if (it == settings.end()) return;
  if (!it->is_object()) {
    throw std::invalid_argument(where + ": settings." + kExternalCommands +
                                ": expected an object {name: command}, got " + it->dump());
  }
  for (const auto& [name, command] : it->items()) {
    if (!command.is_string()) {
      throw std::invalid_argument(where + ": settings." + kExternalCommands + "." + name +
                                  ": expected a command string, got " + command.dump());
    }
    const auto [known, fresh] =
        commands->emplace(name, std::make_pair(command.get<std::string>(), dir));
    if (!fresh && known->second.first != command.get<std::string>()) {
      throw std::invalid_argument("merge: the external planner '" + name + "' is '" +
                                  command.get<std::string>() + "' in " + dir + " but '" +
                                  known->second.first + "' in " + known->second.second +
                                  " (name the cells with external:NAME=COMMAND)");
    }
  }
}

}  // namespace

json RunInfo(const SweepPlan& plan, const SweepResult& result, const std::string& command,
             const std::string& version) {
  json methods = json::array(), variants = json::array();
  for (const std::string& m : plan.options.methods) methods.push_back(m);
  for (const SweepPlan::Cell& c : plan.cells) {
    variants.push_back({{"method", c.method.name}, {"variant", c.variant}});
  }
  const std::size_t attempts = result.attempts.size();
  return {{"tool", "dbp-sim run"},
          {"version", version},
          {"command", command},
          {"scenario", plan.scenario.name},
          {"scenario_source", plan.scenario.source},
          {"scenario_hash", Fingerprint(plan.scenario_text)},
          {"seeds", {{"first", plan.options.seeds.first}, {"last", plan.options.seeds.last}}},
          {"shard", {{"index", plan.options.shard.index}, {"count", plan.options.shard.count}}},
          {"seed_list", plan.seeds},
          {"methods", methods},
          {"gmm_modes", plan.options.gmm_modes},
          {"variants", variants},
          {"noise", plan.options.noise},
          {"config_source", plan.config_source},
          {"planner_yaml", ToYaml(plan.planner)},
          {"round", RoundSettings(plan.options)},
          {"trial",
           {{"descent", plan.options.descent},
            {"push_force_limit_n", plan.options.push_force_limit_n},
            {"freeze_when_clear", plan.options.freeze_when_clear}}},
          {"external",
           {{"timeout_s", plan.options.external.timeout_s},
            {"max_output_bytes", plan.options.external.max_output_bytes},
            {"commands", ExternalCommands(plan)}}},
          {"frames",
           {{"dir", plan.options.frames_dir},
            {"written", result.frames_written},
            {"failed", result.frames_failed},
            {"errors", result.frame_errors}}},
          {"jobs", plan.options.jobs},
          {"wall_time_s", result.wall_time_s},
          {"rounds", result.rounds.size()},
          {"attempts", attempts},
          {"attempts_per_s", Number(result.wall_time_s > 0 ? attempts / result.wall_time_s : 0.0)},
          {"settings", json::array({Settings(plan, version)})}};
}

std::vector<std::string> WriteSweepOutputs(const std::string& dir,
                                           const std::vector<AttemptRecord>& attempts_in,
                                           const std::vector<RoundRecord>& rounds_in,
                                           const json& run_info) {
  std::vector<AttemptRecord> attempts = attempts_in;
  std::vector<RoundRecord> rounds = rounds_in;
  SortRecords(&attempts, &rounds);
  const SweepSummary summary = Summarize(attempts, rounds);

  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) {
    throw IoError(dir + ": cannot create the output directory" +
                  (ec ? " (" + ec.message() + ")" : std::string(" (a file is in the way)")));
  }
  const fs::path d(dir);
  std::string lines;
  for (const AttemptRecord& a : attempts) lines += ToJson(a).dump() + "\n";
  WriteFileBytes((d / "attempts.jsonl").string(), lines);
  lines.clear();
  for (const RoundRecord& r : rounds) lines += ToJson(r).dump() + "\n";
  WriteFileBytes((d / "rounds.jsonl").string(), lines);
  WriteFileBytes((d / "summary.json").string(), SummaryToJson(summary).dump(2) + "\n");
  WriteFileBytes((d / "summary.md").string(), SummaryToMarkdown(summary));
  WriteFileBytes((d / "run.json").string(), run_info.dump(2) + "\n");
  // The pictures last, and never at the cost of the records.
  std::vector<std::string> problems;
  try {
    WritePlots(dir, summary);
  } catch (const std::exception& e) {
    problems.push_back(std::string("plots: ") + e.what());
  }
  return problems;
}

SweepDir ReadSweepDir(const std::string& dir) {
  const fs::path d(dir);
  std::error_code ec;
  if (!fs::is_directory(d, ec)) throw IoError(dir + ": not a directory (expected a sweep's --out)");
  SweepDir out;
  out.path = dir;
  const fs::path run_path = d / "run.json";
  out.run = ParseJsonText(ReadTextFile(run_path), run_path.string());
  if (!out.run.is_object())
    throw std::invalid_argument(run_path.string() + ": expected a JSON object");
  out.attempts = ReadJsonLines<AttemptRecord>(d / "attempts.jsonl", AttemptRecordFromJson);
  out.rounds = ReadJsonLines<RoundRecord>(d / "rounds.jsonl", RoundRecordFromJson);
  return out;
}

SweepResult MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir,
                        const std::string& command, const std::string& version) {
  if (dirs.empty()) throw std::invalid_argument("merge: give at least one sweep directory");
  // Settings per scenario, and which directory they came from.
  std::map<std::string, std::pair<json, std::string>> settings;
  std::map<RoundKey, std::string> owner;
  std::map<std::string, std::pair<std::string, std::string>> external_commands;
  SweepResult merged;
  json merged_from = json::array();
  for (const std::string& dir : dirs) {
    SweepDir in = ReadSweepDir(dir);
    const std::string run_path = (fs::path(dir) / "run.json").string();
    const auto list = in.run.find("settings");
    if (list == in.run.end() || !list->is_array()) {
      throw std::invalid_argument(run_path + ": settings: missing (not a dbp-sim run directory?)");
    }
    for (const json& s : *list) {
      if (!s.is_object() || !s.contains("scenario") || !s["scenario"].is_string()) {
        throw std::invalid_argument(run_path + ": settings: each entry needs a scenario name");
      }
      const std::string scenario = s["scenario"].get<std::string>();
      UniteExternalCommands(s, dir, run_path, &external_commands);
      json compared = s;
      compared.erase(kExternalCommands);
      const auto it = settings.find(scenario);
      if (it == settings.end()) {
        settings.emplace(scenario, std::make_pair(compared, dir));
        continue;
      }
      for (const auto& [key, value] : it->second.first.items()) {
        const auto other = compared.find(key);
        if (other == compared.end() || *other != value) {
          throw std::invalid_argument("merge: " + dir + " and " + it->second.second + " ran " +
                                      scenario + " with different settings: " + key + " is " +
                                      (other == compared.end() ? std::string("missing")
                                                               : other->dump()) +
                                      " in " + dir + " but " + value.dump() + " in " +
                                      it->second.second);
        }
      }
    }
    for (const RoundRecord& r : in.rounds) {
      const auto [it, fresh] = owner.emplace(KeyOf(r), dir);
      if (!fresh) {
        throw std::invalid_argument("merge: the round " + Describe(KeyOf(r)) + " is in both " +
                                    it->second + " and " + dir);
      }
      if (settings.find(r.scenario) == settings.end()) {
        throw std::invalid_argument(run_path + ": settings: no entry for scenario " + r.scenario +
                                    " of its rounds");
      }
    }
    for (AttemptRecord& a : in.attempts) merged.attempts.push_back(std::move(a));
    for (RoundRecord& r : in.rounds) merged.rounds.push_back(std::move(r));
    merged_from.push_back({{"dir", dir}, {"run", in.run}});
  }
  SortRecords(&merged.attempts, &merged.rounds);
  Summarize(merged.attempts, merged.rounds);  // checks that every attempt has its round

  json all_commands = json::object();
  for (const auto& [name, command] : external_commands) all_commands[name] = command.first;
  json all_settings = json::array();
  for (const auto& entry : settings) {
    json s = entry.second.first;
    s[kExternalCommands] = all_commands;
    all_settings.push_back(std::move(s));
  }
  const json run = {{"tool", "dbp-sim merge"},
                    {"version", version},
                    {"command", command},
                    {"rounds", merged.rounds.size()},
                    {"attempts", merged.attempts.size()},
                    {"settings", all_settings},
                    {"merged_from", merged_from}};
  merged.output_problems = WriteSweepOutputs(out_dir, merged.attempts, merged.rounds, run);
  return merged;
}

}  // namespace dbp::sim
