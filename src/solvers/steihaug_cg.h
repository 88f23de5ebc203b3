#pragma once
// Steihaug–Toint truncated conjugate gradients for the trust-region
// subproblem (Nocedal & Wright, Alg. 7.2, preconditioned):
//
//   minimise m(s) = gᵀs + ½ sᵀHs  subject to  ‖s‖_M = sqrt(sᵀMs) <= Δ,
//
// H symmetric (possibly indefinite), M the preconditioner. Only products
// with H and applications of M⁻¹ are needed; ‖s‖_M of the iterates follows
// from the CG recurrences (Conn, Gould & Toint, Trust-Region Methods, §7.5),
// so M itself is never applied.

#include <Eigen/Core>
#include <functional>

namespace shellnewton::detail {

/// out = A in, for a linear operator A.
using LinearMap = std::function<void(const Eigen::VectorXd& in, Eigen::VectorXd& out)>;

/// Why the CG iteration stopped.
enum class CgStop {
  kResidual,           ///< ‖r‖_{M⁻¹} <= tolerance: an interior (inexact Newton) step
  kBoundary,           ///< the next iterate would leave the region: stopped on its boundary
  kNegativeCurvature,  ///< dᵀHd <= 0 along a search direction d: followed to the boundary
  kIterationLimit,     ///< the iteration limit, inside the region
};

struct TrustRegionStep {
  Eigen::VectorXd step;
  double norm = 0.0;   ///< ‖step‖_M
  double model = 0.0;  ///< m(step) <= 0, from the recurrences
  int iterations = 0;  ///< CG iterations = products with H
  CgStop stop = CgStop::kResidual;
};

/// Truncated CG from s = 0. `precondition` applies M⁻¹: symmetric, positive
/// definite on a subspace S and zero on its orthogonal complement (there
/// `gradient` has no component: the rigid modes, see newton_cg.cpp). The
/// residual r = g + Hs is measured in the M⁻¹-norm sqrt(rᵀM⁻¹r), which
/// ignores the complement; the iteration stops when it falls to
/// `relative_tolerance` times its value at s = 0. With radius = +∞ this is
/// plain preconditioned CG for Hs = −g, which on negative curvature stops at
/// the current iterate (kNegativeCurvature, s = 0 if at the first direction).
/// It also stops (kResidual) once the Euclidean ‖r‖ <= `absolute_tolerance`:
/// for the exact Hessian r is ∇E(x + s) to first order, so a solve need not
/// go past the gradient tolerance of the minimisation.
TrustRegionStep steihaug_cg(const LinearMap& hessian, const LinearMap& precondition, const Eigen::VectorXd& gradient,
                            double radius, double relative_tolerance, int max_iterations,
                            double absolute_tolerance = 0.0);

/// Eisenstat & Walker's forcing term (their choice 2, γ = 0.9, α = 2, with
/// its safeguard): the relative residual for the next inexact Newton step,
/// after one with forcing term `forcing` that reduced ‖∇E‖ by the factor
/// `reduction`; at most `max_forcing`.
double eisenstat_walker_forcing(double forcing, double reduction, double max_forcing);

/// The loosest relative residual newton's and newton-cg's CG solves are given.
constexpr double kMaxForcing = 0.5;

/// CG iterations per decimal digit of residual reduction, for a CG that took
/// `iterations` to the relative tolerance `relative_tolerance` (at least one
/// digit counted): a measure of the preconditioner's quality, ∝ the root of
/// the preconditioned condition number, that does not depend on how tightly
/// the system was solved.
double cg_iterations_per_digit(int iterations, double relative_tolerance);

}  // namespace shellnewton::detail
