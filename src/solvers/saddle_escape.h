#pragma once
// The shared driver around every backend (solve() calls it): runs the
// backend, checks a stationary end point (second_order_check.h), and leaves
// a saddle along its direction of negative curvature, then runs the backend
// again from there, at most SolverOptions::max_saddle_escapes times.

#include <Eigen/Core>
#include <shellnewton/solver.h>

#include "solvers/monitor.h"

namespace shellnewton::detail {

using Minimizer = void (*)(SolveMonitor&, const SolverOptions&, Eigen::VectorXd&);

/// Runs `minimize` from x. When it ends with ‖∇E‖ <= tolerance
/// (kConverged): with options.second_order_check, a verified minimum stays
/// kConverged (the message says so), a saddle becomes kSaddle with its index
/// and most negative eigenvalue in the summary and is left as described
/// above; without, the status is kStationary. Every other outcome is the
/// backend's.
void minimize_checked(SolveMonitor& monitor, Minimizer minimize, const SolverOptions& options, Eigen::VectorXd& x);

/// The escape step from a saddle at x (energy E(x)) along the unit
/// direction d with curvature dᵀHd = `curvature` < 0: a line search on E
/// over t d and −t d, t from the quadratic model's scale, halved until E
/// decreases, then doubled while it keeps decreasing; the better sign wins.
/// Returns the step taken (x moved, energy updated), or 0 when no trial
/// decreased E (x unchanged).
double escape_saddle(SolveMonitor& monitor, const Eigen::VectorXd& direction, double curvature, Eigen::VectorXd& x,
                     double& energy);

}  // namespace shellnewton::detail
