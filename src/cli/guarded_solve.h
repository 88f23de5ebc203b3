#pragma once
/// @file
/// solve() for the command line, which must write a path whatever happens
/// once the solve has started: an internal error (a failing factorisation
/// library, a broken invariant) or an allocation failure during the solve
/// still leaves the best valid path held, to be written with a report whose
/// status is `error` (docs/faults.md).

#include <Eigen/Core>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>

namespace shellnewton::cli {

struct GuardedSolve {
  SolverSummary summary;
  /// Empty when solve() returned; else what failed, in one line (the summary
  /// then has status kError and this message).
  std::string failure;
};

/// Runs solve(energy, options, x). When it throws anything but InputError
/// (bad input is found before the first step and passed on), `x` becomes the
/// best valid path held: the iterate the backend left in `x` when its energy
/// is finite and at most the start's, else the start (ipopt works on its own
/// copy of the iterate, so with it this is always the start). The summary keeps the
/// iterations recorded up to the failure and the energy and gradient norm
/// of that `x`.
///
/// Test hook: SHELLNEWTON_INJECT_FAULT=KIND:N in the environment makes the
/// progress callback throw at iteration N, KIND being `bad_alloc` or
/// `internal` (an InternalError, as a failing factorisation library throws).
GuardedSolve guarded_solve(PathEnergy& energy, SolverOptions options, Eigen::VectorXd& x);

}  // namespace shellnewton::cli
