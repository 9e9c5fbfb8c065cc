// A one-line progress display on stderr for the command-line tools: a bar redrawn in place on a
// terminal, a plain line at most every `interval_s` otherwise (batch logs), and always a last
// line at the end.
#pragma once

#include <unistd.h>

#include <chrono>
#include <iostream>
#include <string>

namespace dbp::cli {

class ProgressBar {
 public:
  /// `label` starts every plain line ("dbp-train", ...). `enabled` false prints nothing.
  ProgressBar(std::string label, bool enabled = true, double interval_s = 10.0)
      : label_(std::move(label)), bar_(isatty(STDERR_FILENO) != 0), enabled_(enabled),
        interval_s_(interval_s), start_(std::chrono::steady_clock::now()) {}

  /// Seconds since construction.
  double Elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  /// Shows `done` of `total` with `text` after it (the estimate of the time left is added).
  void Update(long long done, long long total, const std::string& text) {
    if (!enabled_) return;
    const double now = Elapsed();
    const bool last = done >= total;
    if (!last && now - last_print_s_ < (bar_ ? 0.2 : interval_s_)) return;
    last_print_s_ = now;
    const double eta = done > 0 ? now / static_cast<double>(done) * static_cast<double>(total - done) : 0.0;
    const std::string stats = std::to_string(done) + "/" + std::to_string(total) + " " + text +
                              ", " + std::to_string(static_cast<long long>(now)) + " s, ETA " +
                              std::to_string(static_cast<long long>(eta)) + " s";
    if (bar_) {
      constexpr long long kWidth = 28;
      const long long filled = total > 0 ? kWidth * std::min(done, total) / total : kWidth;
      std::cerr << "\r[" << std::string(static_cast<std::size_t>(filled), '#')
                << std::string(static_cast<std::size_t>(kWidth - filled), '.') << "] " << stats
                << "\033[K" << (last ? "\n" : "") << std::flush;
    } else {
      std::cerr << label_ << ": " << stats << '\n' << std::flush;
    }
  }

 private:
  std::string label_;
  bool bar_;
  bool enabled_;
  double interval_s_;
  std::chrono::steady_clock::time_point start_;
  double last_print_s_ = -1e9;
};

}  // namespace dbp::cli
