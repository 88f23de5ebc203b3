#pragma once
/// @file
/// The subcommand that computes a discrete geodesic (README, "solve"), also the
/// default when the first argument is not a subcommand:
///   shellnewton [solve] --start A --end B [options]
///   shellnewton [solve] SCENE.toml [options that override the scene]

#include "cli/command.h"

namespace shellnewton::cli {

/// Exit status of a finished solve: 0 converged, 2 stopped without meeting the
/// tolerance (the best path so far is written). Bad input throws InputError.
constexpr int exit_solver_stopped = 2;

/// The action stores its exit status (0 or exit_solver_stopped) in `exit_status`.
Command add_solve_command(CLI::App& parent, int& exit_status);

}  // namespace shellnewton::cli
