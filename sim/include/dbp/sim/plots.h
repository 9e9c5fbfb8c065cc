// Plots of a sweep summary (experiment.h), drawn with OpenCV's imgproc into BGR images and
// written as PNG. They use only the deterministic part of the summary (no wall times), so the
// same records give the same PNG bytes.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace dbp::sim {

struct SweepSummary;

/// Size of the plots.
struct PlotOptions {
  /// Image width [px], in [320, 4096]. Default 900.
  int width_px = 900;
  /// Image height [px], in [240, 4096]. Default 540.
  int height_px = 540;

  /// Throws std::invalid_argument naming the field ("plot.<field>") and the bad value.
  void Validate() const;
};

/// GSR per method and variant of one scenario: a bar per cell at its success rate [%] with the
/// 95 % Wilson interval as a whisker, the attempt count under each bar. CV_8UC3. Throws
/// std::invalid_argument if the summary has no cell of `scenario`.
cv::Mat PlotGsr(const SweepSummary& summary, const std::string& scenario,
                const PlotOptions& options = PlotOptions());

/// The outcomes of one scenario's attempts as stacked bars, one per method and variant, each
/// outcome's share of the attempts [%] in a fixed colour, with a legend. CV_8UC3. Throws
/// std::invalid_argument if the summary has no cell of `scenario`.
cv::Mat PlotFailures(const SweepSummary& summary, const std::string& scenario,
                     const PlotOptions& options = PlotOptions());

/// A safe, bounded part of a file name: characters other than letters, digits, '.', '_' and '-'
/// (and a leading '.') become '_', "" becomes "_", and a text longer than `max_bytes` (>= 16) is
/// cut to max_bytes with its end replaced by '~' and 8 hex digits of a hash of the whole text,
/// so that different long texts stay different.
std::string FileNamePart(const std::string& text, std::size_t max_bytes);

/// The file-name form of a scenario name: FileNamePart(scenario, 64).
std::string PlotFileStem(const std::string& scenario);

/// Writes gsr-<scenario>.png and failures-<scenario>.png into `dir` for every scenario of the
/// summary; returns the paths written. Throws dbp::IoError if a file cannot be written.
std::vector<std::string> WritePlots(const std::string& dir, const SweepSummary& summary,
                                    const PlotOptions& options = PlotOptions());

}  // namespace dbp::sim
