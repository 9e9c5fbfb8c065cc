// The error policy the dbp-sim subcommands share: a subcommand's body run with its exceptions
// turned into a message on stderr and an exit code.
#pragma once

#include <exception>
#include <iostream>
#include <stdexcept>

namespace dbp::sim::cli {

/// The exit codes of dbp-sim: 0 done, 1 a file could not be written or another run-time failure,
/// 2 bad input (the message names the option, file or field).
constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

/// Runs `f` and returns its exit code; std::invalid_argument becomes "dbp-sim NAME: error: ..."
/// and kExitBadInput, any other exception the same message and kExitInternal.
template <typename F>
int Guarded(const char* name, F f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    std::cerr << "dbp-sim " << name << ": error: " << e.what() << '\n';
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "dbp-sim " << name << ": error: " << e.what() << '\n';
    return kExitInternal;
  }
}

}  // namespace dbp::sim::cli
