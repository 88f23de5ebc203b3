#pragma once
// The second-order check of a stationary point: whether the exact Hessian
// over the free unknowns, less the rigid modes the fixed vertices leave
// (rigid_modes.h), is positive definite, and if not, its index and the most
// negative eigenvalue with its eigenvector (the direction a saddle is left
// along). One piece for every backend: solve() runs it where a backend ends
// with ‖∇E‖ <= tolerance (saddle_escape.h).
//
// The rigid modes are removed by a gauge: per interior shell, as many
// coordinates as it has rigid modes are dropped, chosen by a column-pivoted
// QR of the modes' basis so that the dropped coordinates' unit vectors span
// a complement of the modes' span (the modes are transversal to the kept
// coordinates). At a stationary point H annihilates the rigid modes (H (ω ×
// x) = ω × ∇E = 0), and H restricted to the kept coordinates has the inertia
// of H on the quotient by the modes. The test is one CHOLMOD factorisation
// of that restriction plus δI, δ = 1e-12 · max |diag H| (the smallest
// eigenvalue H resolves, resolved_eigenvalue() in monitor.h, newton's
// floor for the exact Hessian): positive definite means a local minimum up to
// eigenvalues within δ of 0 (the usual answer, and the cheapest). Otherwise
// MUMPS' LDLᵀ of the same matrix gives the index (its negative pivots), and
// Lanczos with full reorthogonalisation on P H P (P: the orthogonal
// projection onto the complement of the modes) the most negative
// eigenvalue of H there, with its eigenvector: the Ritz pair of the lowest
// Ritz value, whose value is an upper bound of the eigenvalue (exact when
// Lanczos has converged, as it has on small problems; its residual is
// reported). Any Ritz vector with a negative value is a direction of
// negative curvature, which is what leaving the saddle needs.
//
// Where the whole path's factor does not fit (SecondOrderMethod::kAutomatic),
// or when asked (kEstimate), the check estimates instead: Lanczos on the
// pencil (P (H + δI) P, M), M newton-cg's preconditioner, whose eigenvalues
// have the signs of H's on the complement of the modes; it factorises only
// shell blocks (docs/stability.md, "The check at scale").

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <string>

#include "solvers/monitor.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton::detail {

struct SecondOrderCheck {
  /// False when the check could not be made: the factor of the gauged
  /// Hessian would not fit (description says why); nothing else is set.
  bool checked = true;
  bool minimum = false;
  bool estimated = false;  ///< by the estimate, not the inertia
  int negative_eigenvalues = -1;  ///< the index (negative pivots of the gauged H + δI); -1: unknown
  double lowest_eigenvalue = 0.0;  ///< at a saddle: Lanczos' lowest Ritz value of P H P
  double lanczos_residual = 0.0;   ///< ‖H v − λ v‖ of that Ritz pair (v unit)
  Eigen::VectorXd direction;       ///< at a saddle: its Ritz vector (unit, orthogonal to the rigid modes)
  int rigid_modes = 0;             ///< coordinates the gauge dropped
  double shift = 0.0;              ///< δ
  std::string description;         ///< for the solve's message
};

/// Checks the point x (its E finite). Its Hessian and factorisations are
/// not in the summary's counts or its other timings, which are the
/// backend's: the work is timed in timings.second_order_check alone.
SecondOrderCheck check_second_order(SolveMonitor& monitor, const Eigen::VectorXd& x);

/// The lowest eigenpair of the symmetric operator `multiply` on the range of
/// the orthogonal projection `project` (applied in place), by Lanczos with
/// full reorthogonalisation from a fixed pseudo-random start: at most
/// `max_iterations` steps, fewer once the pair's residual is below
/// `tolerance` times the largest |Ritz value| and its value below
/// `accept_below`. A small residual shows only that the Ritz value is near
/// some eigenvalue: where the inertia is known to be negative, 0 there keeps
/// Lanczos going past a converged positive one until a negative one emerges
/// (a direction of negative curvature; its value bounds the lowest eigenvalue
/// from above). Returns the Ritz value, the unit Ritz vector and its residual norm.
struct Eigenpair {
  double value = 0.0;
  Eigen::VectorXd vector;
  double residual = 0.0;
  int iterations = 0;
};
Eigenpair lowest_eigenpair(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& multiply,
                           const std::function<void(Eigen::VectorXd&)>& project, Eigen::Index size,
                           int max_iterations, double tolerance,
                           double accept_below = std::numeric_limits<double>::infinity());

/// The lowest eigenvalue of the pencil (A, M), A = `multiply` and M⁻¹ =
/// `precondition` symmetric on the range of the orthogonal projection
/// `project` (M positive definite there), by preconditioned Lanczos without
/// reorthogonalisation from a fixed pseudo-random start: at most
/// `max_iterations` steps, fewer once the lowest Ritz value's residual (in
/// the M⁻¹ norm) is below `tolerance` times its magnitude (`converged`).
/// A negative value comes with its Ritz vector (unit), from a second pass.
struct PencilEigenpair {
  double value = 0.0;
  double residual = 0.0;
  int iterations = 0;
  bool converged = false;
  Eigen::VectorXd coefficients;  ///< the Ritz vector in the Lanczos basis
  Eigen::VectorXd vector;
};
PencilEigenpair lowest_pencil_eigenpair(const LinearMap& multiply, const LinearMap& precondition,
                                        const std::function<void(Eigen::VectorXd&)>& project, Eigen::Index size,
                                        int max_iterations, double tolerance);

}  // namespace shellnewton::detail
