// The trial-descent options that `dbp-sim trial` and `dbp-sim run` share.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace dbp::sim::cli {

/// Adds --descent (push|stop|abort) and --push-force-limit (N) to `cmd`, writing into the two
/// variables, whose values are shown as the defaults.
inline void AddDescentOptions(CLI::App* cmd, std::string* descent, double* push_force_limit_n) {
  cmd->add_option("--descent", *descent,
                  "What the descent does on contact: push (on to the reach under a force guard), "
                  "stop (close there) or abort")
      ->capture_default_str();
  cmd->add_option("--push-force-limit", *push_force_limit_n,
                  "Force guard of the pushing descent [N]")
      ->capture_default_str();
}

}  // namespace dbp::sim::cli
