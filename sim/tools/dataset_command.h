// The `dbp-sim dataset` subcommand (ANN training data, dataset.h).
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace dbp::sim::cli {

/// Registers `dataset` on `app`; the returned function runs it (exit code 0 done, 1 a file could
/// not be written, 2 bad input). Call it only when `dataset` was selected.
std::function<int()> AddDatasetCommand(CLI::App& app);

}  // namespace dbp::sim::cli
