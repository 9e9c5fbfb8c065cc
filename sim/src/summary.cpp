// The sweep summary: GSR with Wilson intervals, DR, failure taxonomy, timings, as JSON and Markdown.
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

#include "experiment_internal.h"

namespace dbp::sim {
using namespace internal;

// ---------------------------------------------------------------------------------------------
// Summary

Interval WilsonInterval(int64_t successes, int64_t trials, double z) {
  if (trials < 0 || successes < 0 || successes > trials) {
    throw std::invalid_argument("WilsonInterval: expected 0 <= successes <= trials, got " +
                                std::to_string(successes) + " of " + std::to_string(trials));
  }
  if (!(z > 0.0) || !std::isfinite(z)) {
    throw std::invalid_argument("WilsonInterval: z must be finite and > 0, got " + Num(z));
  }
  if (trials == 0) return {0.0, 1.0};
  const double n = static_cast<double>(trials);
  const double p = static_cast<double>(successes) / n;
  const double z2 = z * z;
  const double denominator = 1.0 + z2 / n;
  const double centre = (p + z2 / (2.0 * n)) / denominator;
  const double half = z * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denominator;
  Interval out{std::max(0.0, centre - half), std::min(1.0, centre + half)};
  // The exact ends: 0 successes give low = 0, all successes high = 1 (rounding apart).
  if (successes == 0) out.low = 0.0;
  if (successes == trials) out.high = 1.0;
  return out;
}

double NearestRankQuantile(std::vector<double> values, double p) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (!(p >= 0.0 && p <= 1.0)) {
    throw std::invalid_argument("NearestRankQuantile: p must be in [0, 1], got " + Num(p));
  }
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(p * static_cast<double>(values.size()));
  const std::size_t index = rank < 1.0 ? 0 : static_cast<std::size_t>(rank) - 1;
  return values[std::min(index, values.size() - 1)];
}

SweepSummary Summarize(const std::vector<AttemptRecord>& attempts,
                       const std::vector<RoundRecord>& rounds) {
  struct Acc {
    CellSummary cell;
    std::vector<double> plan_ms;
    std::vector<double> render_ms, trial_ms, settle_ms, populate_ms;
  };
  std::map<CellKey, Acc> cells;
  std::map<RoundKey, std::pair<int, int>> counted;  // attempts, successes seen per round
  std::map<RoundKey, const RoundRecord*> by_key;
  for (const RoundRecord& r : rounds) {
    const RoundKey key = KeyOf(r);
    if (!by_key.emplace(key, &r).second) {
      throw std::invalid_argument("rounds: " + Describe(key) + " appears twice");
    }
    Acc& acc = cells[{r.scenario, r.method, r.variant}];
    CellSummary& c = acc.cell;
    c.scenario = r.scenario;
    c.method = r.method;
    c.variant = r.variant;
    ++c.rounds;
    c.placed += r.placed;
    c.removed += r.removed;
    c.fell_out += r.fell_out;
    c.left += r.left;
    ++c.stops[r.stop];
    if (!r.populate_settled) c.unsettled.emplace_back(r.seed, r.populate_moving_ids);
    acc.populate_ms.push_back(r.populate_ms);
    counted[key] = {0, 0};
  }
  std::set<std::tuple<std::string, std::string, std::string, uint64_t, int>> seen_attempts;
  for (const AttemptRecord& a : attempts) {
    const RoundKey key = KeyOf(a);
    const auto it = counted.find(key);
    if (it == counted.end()) {
      throw std::invalid_argument("attempts: attempt " + std::to_string(a.attempt) + " of " +
                                  Describe(key) + " has no round record");
    }
    if (!seen_attempts.emplace(a.scenario, a.method, a.variant, a.seed, a.attempt).second) {
      throw std::invalid_argument("attempts: attempt " + std::to_string(a.attempt) + " of " +
                                  Describe(key) + " appears twice");
    }
    ++it->second.first;
    if (a.success()) ++it->second.second;
    Acc& acc = cells[{a.scenario, a.method, a.variant}];
    CellSummary& c = acc.cell;
    ++c.attempts;
    if (a.success()) ++c.successes;
    ++c.outcomes[a.outcome];
    acc.plan_ms.push_back(a.plan_ms);
    acc.render_ms.push_back(a.render_ms);
    acc.trial_ms.push_back(a.trial_ms);
    acc.settle_ms.push_back(a.settle_ms);
  }
  for (const auto& [key, count] : counted) {
    const RoundRecord& r = *by_key.at(key);
    if (count.first != r.attempts || count.second != r.successes) {
      throw std::invalid_argument(
          "rounds: " + Describe(key) + " lists " + std::to_string(r.attempts) + " attempts and " +
          std::to_string(r.successes) + " successes, the attempt records " +
          std::to_string(count.first) + " and " + std::to_string(count.second));
    }
  }

  auto sum = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += std::isfinite(x) ? x : 0.0;
    return s;
  };
  auto mean = [&](const std::vector<double>& v) {
    return v.empty() ? std::numeric_limits<double>::quiet_NaN() : sum(v) / v.size();
  };
  SweepSummary summary;
  for (auto& [key, acc] : cells) {
    CellSummary& c = acc.cell;
    c.gsr = c.attempts > 0 ? static_cast<double>(c.successes) / c.attempts
                           : std::numeric_limits<double>::quiet_NaN();
    c.gsr_ci95 = WilsonInterval(c.successes, c.attempts);
    c.dr = c.placed > 0 ? static_cast<double>(c.removed) / c.placed
                        : std::numeric_limits<double>::quiet_NaN();
    c.plan_ms_mean = mean(acc.plan_ms);
    c.plan_ms_p95 = NearestRankQuantile(acc.plan_ms, 0.95);
    c.render_ms_mean = mean(acc.render_ms);
    c.trial_ms_mean = mean(acc.trial_ms);
    c.settle_ms_mean = mean(acc.settle_ms);
    c.populate_ms_mean = mean(acc.populate_ms);
    c.populate_ms_total = sum(acc.populate_ms);
    c.render_ms_total = sum(acc.render_ms);
    c.plan_ms_total = sum(acc.plan_ms);
    c.trial_ms_total = sum(acc.trial_ms);
    c.settle_ms_total = sum(acc.settle_ms);
    summary.cells.push_back(std::move(c));
  }
  return summary;
}

namespace {
json Unsettled(const CellSummary& c) {
  json out = json::array();
  for (const auto& [seed, ids] : c.unsettled) out.push_back({{"seed", seed}, {"moving_ids", ids}});
  return out;
}
}  // namespace

json SummaryToJson(const SweepSummary& summary) {
  json cells = json::array();
  json timing = json::object();
  for (const CellSummary& c : summary.cells) {
    cells.push_back({{"scenario", c.scenario},
                     {"method", c.method},
                     {"variant", c.variant},
                     {"rounds", c.rounds},
                     {"attempts", c.attempts},
                     {"successes", c.successes},
                     {"gsr", Number(c.gsr)},
                     {"gsr_ci95", json::array({c.gsr_ci95.low, c.gsr_ci95.high})},
                     {"placed", c.placed},
                     {"removed", c.removed},
                     {"fell_out", c.fell_out},
                     {"left", c.left},
                     {"dr", Number(c.dr)},
                     {"outcomes", c.outcomes},
                     {"stops", c.stops},
                     {"unsettled", Unsettled(c)}});
    timing[c.scenario + "/" + c.method + "/" + c.variant] = {
        {"plan_ms_mean", Number(c.plan_ms_mean)},
        {"plan_ms_p95", Number(c.plan_ms_p95)},
        {"render_ms_mean", Number(c.render_ms_mean)},
        {"trial_ms_mean", Number(c.trial_ms_mean)},
        {"settle_ms_mean", Number(c.settle_ms_mean)},
        {"populate_ms_mean", Number(c.populate_ms_mean)},
        {"total_ms",
         {{"populate", c.populate_ms_total},
          {"render", c.render_ms_total},
          {"plan", c.plan_ms_total},
          {"trial", c.trial_ms_total},
          {"settle", c.settle_ms_total}}}};
  }
  return {{"cells", cells}, {"timing", timing}};
}

std::string SummaryToMarkdown(const SweepSummary& summary) {
  std::ostringstream s;
  s << "# Sweep summary\n\n";
  if (summary.cells.empty()) {
    s << "No rounds.\n\n" << kTimingHeading << "\n\nNo attempts.\n";
    return s.str();
  }
  s << "| scenario | method | variant | rounds | attempts | successes | GSR | GSR 95 % CI | "
       "placed | removed | fell out | left | DR |\n"
       "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const CellSummary& c : summary.cells) {
    s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " | "
      << c.rounds << " | " << c.attempts << " | " << c.successes << " | " << Percent(c.gsr) << " | "
      << Fixed(100.0 * c.gsr_ci95.low, 1) << "–" << Fixed(100.0 * c.gsr_ci95.high, 1) << " % | "
      << c.placed << " | " << c.removed << " | " << c.fell_out << " | " << c.left << " | "
      << Percent(c.dr) << " |\n";
  }
  s << "\nGSR = successful grasps / attempts, with the 95 % Wilson score interval; DR = objects "
       "removed by grasps / objects placed (in the container when the round began). Variant: the "
       "GMM mode of DBP (evaluator.gmm_mode), \"-\" for methods without a mixture.\n\n";

  std::set<std::string> outcome_names, stop_names;
  for (const CellSummary& c : summary.cells) {
    for (const auto& o : c.outcomes) outcome_names.insert(o.first);
    for (const auto& o : c.stops) stop_names.insert(o.first);
  }
  auto table = [&](const std::string& title, const std::vector<std::string>& columns,
                   auto counts_of) {
    s << "## " << title << "\n\n| scenario | method | variant |";
    for (const std::string& k : columns) s << " " << Cell(k) << " |";
    s << "\n|---|---|---|";
    for (std::size_t i = 0; i < columns.size(); ++i) s << "---:|";
    s << "\n";
    for (const CellSummary& c : summary.cells) {
      const std::map<std::string, int64_t>& counts = counts_of(c);
      s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " |";
      for (const std::string& k : columns) {
        const auto it = counts.find(k);
        s << " " << (it == counts.end() ? 0 : it->second) << " |";
      }
      s << "\n";
    }
    s << "\n";
  };
  if (!outcome_names.empty()) {
    table("Failure taxonomy (attempts per outcome)",
          OrderedKeys(outcome_names, CanonicalOutcomes()),
          [](const CellSummary& c) -> const std::map<std::string, int64_t>& { return c.outcomes; });
    // Time-outs apart: a planner slower than the time-out is not a planner that fails.
    bool timeouts = false;
    for (const CellSummary& c : summary.cells) {
      const auto it = c.outcomes.find("planner_timeout");
      if (it == c.outcomes.end() || it->second == 0) continue;
      timeouts = true;
      s << "Planner time-outs: " << Cell(c.scenario) << " / " << Cell(c.method) << " / "
        << Cell(c.variant) << ": " << it->second << " of " << c.attempts
        << " attempts ran past the external time-out (`--external-timeout`, in run.json).\n";
    }
    if (timeouts) s << "\n";
  }
  table("Round ends (rounds per stop reason)",
        OrderedKeys(stop_names, {"empty", "no_grasp", "consecutive_failures", "max_attempts"}),
        [](const CellSummary& c) -> const std::map<std::string, int64_t>& { return c.stops; });
  bool unsettled = false;
  for (const CellSummary& c : summary.cells) {
    for (const auto& [seed, ids] : c.unsettled) {
      if (!unsettled)
        s << "Scenes that did not settle within `settle.timeout_s` before the round:\n\n";
      unsettled = true;
      s << "- " << Cell(c.scenario) << " / " << Cell(c.method) << " / " << Cell(c.variant)
        << ", seed " << seed << ": ";
      if (ids.empty()) s << "quiet at the end, for fewer than settle.quiet_steps steps";
      for (std::size_t i = 0; i < ids.size(); ++i)
        s << (i ? ", " : "objects still moving: ") << ids[i];
      s << "\n";
    }
  }
  if (unsettled) s << "\n";

  s << kTimingHeading << "\n\n"
    << "Wall-clock times in milliseconds (they vary between runs and machines). Plan: the "
       "planner call (for external planners, the whole call: files, process, answer); p95 by "
       "the nearest-rank rule. Populate: dropping and settling the scene, per round.\n\n"
    << "| scenario | method | variant | plan mean | plan p95 | render mean | trial mean | "
       "settle mean | populate mean |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n";
  for (const CellSummary& c : summary.cells) {
    s << "| " << Cell(c.scenario) << " | " << Cell(c.method) << " | " << Cell(c.variant) << " | "
      << Fixed(c.plan_ms_mean, 1) << " | " << Fixed(c.plan_ms_p95, 1) << " | "
      << Fixed(c.render_ms_mean, 1) << " | " << Fixed(c.trial_ms_mean, 1) << " | "
      << Fixed(c.settle_ms_mean, 1) << " | " << Fixed(c.populate_ms_mean, 1) << " |\n";
  }
  return s.str();
}

}  // namespace dbp::sim
