// The `dbp-sim check-external` subcommand: one external planner call on the first frame of a
// scene, with every problem of its answer listed. Kept in its own file beside the main program.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace dbp::sim::cli {

/// Registers `check-external` on `app`. The returned function runs it and returns the process
/// exit code: 0 the planner gave a valid answer (a grasp or "no grasp"), 3 the call failed or
/// the answer has problems (each printed), 2 bad input, 1 another run-time failure. Call it only
/// when the subcommand was selected.
std::function<int()> AddCheckExternalCommand(CLI::App& app);

}  // namespace dbp::sim::cli
