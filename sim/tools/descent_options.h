// The trial-descent and failure-memory options that `dbp-sim trial` and `dbp-sim run` share.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace dbp::sim::cli {

/// Adds --descent (push|stop|abort), --push-force-limit (N) and --freeze-when-clear to `cmd`,
/// writing into the variables, whose values are shown as the defaults.
inline void AddDescentOptions(CLI::App* cmd, std::string* descent, double* push_force_limit_n,
                              bool* freeze_when_clear) {
  cmd->add_option("--descent", *descent,
                  "What the descent does on contact: push (on to the reach under a force guard), "
                  "stop (close there) or abort")
      ->capture_default_str();
  cmd->add_option("--push-force-limit", *push_force_limit_n,
                  "Force guard of the pushing descent [N]")
      ->capture_default_str();
  cmd->add_option("--freeze-when-clear", *freeze_when_clear,
                  "Hold the other objects fixed once the lifting gripper and what it carries are "
                  "clear of them (true or false)")
      ->capture_default_str();
}

/// Adds --failure-memory (a flag) and --avoid-radius (m) to `cmd` (RoundOptions).
inline void AddFailureMemoryOptions(CLI::App* cmd, bool* failure_memory, double* avoid_radius_m,
                                    std::string* forget) {
  cmd->add_flag("--failure-memory", *failure_memory,
                "After a failed attempt, keep the next plans away from its grasp point until it is "
                "forgotten (--forget; PlanInput::avoid; external planners get {avoid})");
  cmd->add_option("--avoid-radius", *avoid_radius_m,
                  "Radius of a remembered failed grasp point [m]")
      ->capture_default_str();
  cmd->add_option("--forget", *forget,
                  "When a remembered place is forgotten: on-change (once the depth within 5 cm of "
                  "it has changed) or on-success (at the next successful grasp)")
      ->check(CLI::IsMember({"on-change", "on-success"}))
      ->capture_default_str();
}

}  // namespace dbp::sim::cli
