#include "dbp/sim/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "dbp/io.h"
#include "dbp/sim/experiment.h"

namespace dbp::sim {
namespace {

const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrey(160, 160, 160);
const cv::Scalar kLight(225, 225, 225);
const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBar(180, 119, 31);  // BGR of a muted blue
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Outcome colours (BGR), fixed so that plots of different sweeps compare at a glance.
cv::Scalar OutcomeColour(const std::string& outcome) {
  static const std::map<std::string, cv::Scalar> colours = {
      {"success", cv::Scalar(44, 160, 44)},
      {"collision_on_descent", cv::Scalar(40, 39, 214)},
      {"empty_grasp", cv::Scalar(14, 127, 255)},
      {"slipped", cv::Scalar(189, 103, 148)},
      {"out_of_reach", cv::Scalar(75, 86, 140)},
      {"initial_collision", cv::Scalar(194, 119, 227)},
      {"planner_timeout", cv::Scalar(127, 127, 127)},
      {"planner_error", cv::Scalar(34, 189, 188)},
      {"planner_bad_output", cv::Scalar(207, 190, 23)}};
  const auto it = colours.find(outcome);
  if (it != colours.end()) return it->second;
  // Others: a colour from the name, stable across runs.
  unsigned h = 2166136261u;
  for (unsigned char c : outcome) h = (h ^ c) * 16777619u;
  return cv::Scalar(60 + h % 160, 60 + (h >> 8) % 160, 60 + (h >> 16) % 160);
}

std::vector<const CellSummary*> CellsOf(const SweepSummary& summary, const std::string& scenario) {
  std::vector<const CellSummary*> cells;
  for (const CellSummary& c : summary.cells) {
    if (c.scenario == scenario) cells.push_back(&c);
  }
  if (cells.empty()) {
    throw std::invalid_argument("plot: the summary has no cell of scenario '" + scenario + "'");
  }
  return cells;
}

std::string Label(const CellSummary& c) {
  return c.variant == "-" ? c.method : c.method + " " + c.variant;
}

// Shortens `text` with "..." until it fits `max_width_px` at `scale`.
std::string Fit(std::string text, double scale, int max_width_px) {
  int baseline = 0;
  while (text.size() > 4 &&
         cv::getTextSize(text, kFont, scale, 1, &baseline).width > max_width_px) {
    text = text.substr(0, text.size() - 4) + "...";
  }
  return text;
}

void Text(cv::Mat& image, const std::string& text, cv::Point origin, double scale,
          const cv::Scalar& colour = kBlack, int thickness = 1) {
  cv::putText(image, text, origin, kFont, scale, colour, thickness, cv::LINE_AA);
}

void CentredText(cv::Mat& image, const std::string& text, int centre_x, int baseline_y,
                 double scale, const cv::Scalar& colour = kBlack) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, 1, &baseline);
  Text(image, text, cv::Point(centre_x - size.width / 2, baseline_y), scale, colour);
}

// The plot frame: title, y axis 0-100 % with grid lines; returns the plotting rectangle.
cv::Rect Axes(cv::Mat& image, const std::string& title, const std::string& y_label, int right_gap) {
  const int left = 70, top = 70, bottom = 80;
  const cv::Rect area(left, top, image.cols - left - right_gap, image.rows - top - bottom);
  Text(image, title, cv::Point(left, 28), 0.65, kBlack, 1);
  for (int pct = 0; pct <= 100; pct += 20) {
    const int y = area.y + area.height - area.height * pct / 100;
    cv::line(image, cv::Point(area.x, y), cv::Point(area.x + area.width, y),
             pct == 0 ? kBlack : kLight, 1);
    char buf[16];
    std::snprintf(buf, sizeof(buf), "%d", pct);
    int baseline = 0;
    const cv::Size size = cv::getTextSize(buf, kFont, 0.45, 1, &baseline);
    Text(image, buf, cv::Point(area.x - 8 - size.width, y + size.height / 2), 0.45);
  }
  cv::line(image, cv::Point(area.x, area.y), cv::Point(area.x, area.y + area.height), kBlack, 1);
  Text(image, y_label, cv::Point(8, area.y - 12), 0.45);
  return area;
}

}  // namespace

void PlotOptions::Validate() const {
  if (width_px < 320 || width_px > 4096) {
    throw std::invalid_argument("plot.width_px must be in [320, 4096], got " +
                                std::to_string(width_px));
  }
  if (height_px < 240 || height_px > 4096) {
    throw std::invalid_argument("plot.height_px must be in [240, 4096], got " +
                                std::to_string(height_px));
  }
}

cv::Mat PlotGsr(const SweepSummary& summary, const std::string& scenario,
                const PlotOptions& options) {
  options.Validate();
  const std::vector<const CellSummary*> cells = CellsOf(summary, scenario);
  cv::Mat image(options.height_px, options.width_px, CV_8UC3, kWhite);
  const cv::Rect area =
      Axes(image, scenario + ": grasp success rate, 95 % Wilson interval", "GSR [%]", 30);
  const int n = static_cast<int>(cells.size());
  const double slot = static_cast<double>(area.width) / n;
  const int bar = std::max(4, static_cast<int>(slot * 0.5));
  auto y_of = [&](double fraction) {
    return area.y + area.height - static_cast<int>(std::lround(area.height * fraction));
  };
  for (int i = 0; i < n; ++i) {
    const CellSummary& c = *cells[i];
    const int cx = area.x + static_cast<int>(slot * (i + 0.5));
    if (std::isfinite(c.gsr)) {
      cv::rectangle(image, cv::Point(cx - bar / 2, y_of(c.gsr)), cv::Point(cx + bar / 2, y_of(0.0)),
                    kBar, cv::FILLED);
      char buf[32];
      std::snprintf(buf, sizeof(buf), "%.1f", 100.0 * c.gsr);
      Text(image, buf, cv::Point(cx + bar / 2 + 4, std::min(y_of(c.gsr) + 14, y_of(0.0) - 4)), 0.42,
           kBlack);
    }
    // The interval's whisker.
    const int lo = y_of(c.gsr_ci95.low), hi = y_of(c.gsr_ci95.high);
    const int cap = std::max(3, bar / 4);
    cv::line(image, cv::Point(cx, lo), cv::Point(cx, hi), kBlack, 2);
    cv::line(image, cv::Point(cx - cap, lo), cv::Point(cx + cap, lo), kBlack, 2);
    cv::line(image, cv::Point(cx - cap, hi), cv::Point(cx + cap, hi), kBlack, 2);
    const int label_width = static_cast<int>(slot) - 6;
    CentredText(image, Fit(Label(c), 0.45, label_width), cx, area.y + area.height + 22, 0.45);
    CentredText(image, Fit("n = " + std::to_string(c.attempts), 0.4, label_width), cx,
                area.y + area.height + 42, 0.4, cv::Scalar(90, 90, 90));
  }
  return image;
}

cv::Mat PlotFailures(const SweepSummary& summary, const std::string& scenario,
                     const PlotOptions& options) {
  options.Validate();
  const std::vector<const CellSummary*> cells = CellsOf(summary, scenario);
  std::set<std::string> names;
  for (const CellSummary* c : cells) {
    for (const auto& o : c->outcomes) names.insert(o.first);
  }
  // Legend order: the known outcomes in their usual order, then the rest.
  static const std::vector<std::string> known = {
      "success",         "collision_on_descent", "empty_grasp",
      "slipped",         "out_of_reach",         "initial_collision",
      "planner_timeout", "planner_error",        "planner_bad_output"};
  std::vector<std::string> order;
  for (const std::string& k : known) {
    if (names.count(k)) order.push_back(k);
  }
  for (const std::string& k : names) {
    if (std::find(known.begin(), known.end(), k) == known.end()) order.push_back(k);
  }

  cv::Mat image(options.height_px, options.width_px, CV_8UC3, kWhite);
  const int legend_width = 210;
  const cv::Rect area =
      Axes(image, scenario + ": outcomes of the attempts", "share [%]", legend_width + 20);
  const int n = static_cast<int>(cells.size());
  const double slot = static_cast<double>(area.width) / n;
  const int bar = std::max(4, static_cast<int>(slot * 0.6));
  for (int i = 0; i < n; ++i) {
    const CellSummary& c = *cells[i];
    const int cx = area.x + static_cast<int>(slot * (i + 0.5));
    if (c.attempts > 0) {
      int64_t below = 0;
      for (const std::string& k : order) {
        const auto it = c.outcomes.find(k);
        if (it == c.outcomes.end() || it->second == 0) continue;
        const int y0 = area.y + area.height -
                       static_cast<int>(std::lround(area.height * double(below) / c.attempts));
        below += it->second;
        const int y1 = area.y + area.height -
                       static_cast<int>(std::lround(area.height * double(below) / c.attempts));
        cv::rectangle(image, cv::Point(cx - bar / 2, y1), cv::Point(cx + bar / 2, y0),
                      OutcomeColour(k), cv::FILLED);
        cv::rectangle(image, cv::Point(cx - bar / 2, y1), cv::Point(cx + bar / 2, y0), kWhite, 1);
      }
    } else {
      CentredText(image, "no attempts", cx, area.y + area.height - 8, 0.4, kGrey);
    }
    const int label_width = static_cast<int>(slot) - 6;
    CentredText(image, Fit(Label(c), 0.45, label_width), cx, area.y + area.height + 22, 0.45);
    CentredText(image, Fit("n = " + std::to_string(c.attempts), 0.4, label_width), cx,
                area.y + area.height + 42, 0.4, cv::Scalar(90, 90, 90));
  }
  // Legend, top first in the same order as the stack (bottom of the stack = first entry).
  const int lx = image.cols - legend_width - 10;
  int ly = area.y + 4;
  for (const std::string& k : order) {
    cv::rectangle(image, cv::Point(lx, ly), cv::Point(lx + 14, ly + 14), OutcomeColour(k),
                  cv::FILLED);
    Text(image, Fit(k, 0.42, legend_width - 22), cv::Point(lx + 20, ly + 12), 0.42);
    ly += 22;
  }
  return image;
}

std::string FileNamePart(const std::string& text, std::size_t max_bytes) {
  if (max_bytes < 16) {
    throw std::invalid_argument("FileNamePart: max_bytes must be >= 16, got " +
                                std::to_string(max_bytes));
  }
  std::string out = text;
  for (char& c : out) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) c = '_';
  }
  if (out.empty()) return "_";
  if (out[0] == '.') out[0] = '_';
  if (out.size() <= max_bytes) return out;
  // FNV-1a, 32 bit, of the original text.
  uint32_t h = 2166136261u;
  for (unsigned char c : text) {
    h ^= c;
    h *= 16777619u;
  }
  char hash[16];
  std::snprintf(hash, sizeof(hash), "~%08x", h);
  return out.substr(0, max_bytes - 9) + hash;
}

std::string PlotFileStem(const std::string& scenario) { return FileNamePart(scenario, 64); }

std::vector<std::string> WritePlots(const std::string& dir, const SweepSummary& summary,
                                    const PlotOptions& options) {
  std::vector<std::string> scenarios;
  for (const CellSummary& c : summary.cells) {
    if (std::find(scenarios.begin(), scenarios.end(), c.scenario) == scenarios.end()) {
      scenarios.push_back(c.scenario);
    }
  }
  std::vector<std::string> written;
  for (const std::string& s : scenarios) {
    const std::string stem = PlotFileStem(s);
    const std::string gsr = (std::filesystem::path(dir) / ("gsr-" + stem + ".png")).string();
    const std::string failures =
        (std::filesystem::path(dir) / ("failures-" + stem + ".png")).string();
    SavePng(gsr, PlotGsr(summary, s, options));
    SavePng(failures, PlotFailures(summary, s, options));
    written.push_back(gsr);
    written.push_back(failures);
  }
  return written;
}

}  // namespace dbp::sim
