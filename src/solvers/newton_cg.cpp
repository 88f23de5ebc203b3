// Trust-region Newton with Steihaug–Toint truncated CG on the exact Hessian.
//
// Outer iteration (Nocedal & Wright, Alg. 4.1). At an iterate x the exact
// Hessian H is assembled once; the step s approximately minimises the model
// m(s) = ∇Eᵀs + ½ sᵀHs in the trust region ‖s‖_M <= Δ by preconditioned
// truncated CG (steihaug_cg.h: products with H, negative curvature followed
// to the boundary). The ratio ρ = (E(x) − E(x + s)) / −m(s) decides: a step
// with ρ <= 1e-4 or E(x + s) = +∞ (a collapsed triangle) is rejected and x
// kept (no new Hessian: the next CG solve reuses H and the preconditioner);
// ρ < 1/4 shrinks the region to Δ = ‖s‖_M / 4 (not Δ / 4: an interior step
// would otherwise be recomputed unchanged); ρ > 3/4 with s on the boundary
// doubles Δ (no upper bound: growth is by factors of 2 and only after a
// very good step). Δ₀ = ‖M⁻¹∇E‖_M, the length of the preconditioned
// steepest-descent step. Every trial, rejected or not, is an iteration.
//
// Inner tolerance: CG stops when ‖r‖_{M⁻¹} <= η_k ‖∇E‖_{M⁻¹} with the forcing
// term η_k = min(1/2, sqrt(‖∇E‖)) (N&W §7.1), which makes the tail
// superlinear (order 1.5) while early, inexact steps stay cheap.
//
// Preconditioner (shell_preconditioner.h). One sparse Cholesky factor per
// interior shell of its diagonal block, L_k L_kᵀ = H_kk + τ_k I (CHOLMOD,
// supernodal; one analysis with a METIS ordering shared by all shells; blocks
// factorised in parallel over the shells, OpenBLAS on one thread meanwhile;
// τ_k the smallest of a geometric sequence for which the factor exists, the
// rule is in shell_preconditioner.cpp); the path Hessian itself is never
// factorised.
// Block Jacobi, M = diag(H_kk + τ_k I), leaves the coupling of neighbouring
// shells out: H ≈ K T ⊗ A for a time Laplacian T, so a motion that is
// smooth in time has sᵀHs ≈ (1 − cos(π/K)) sᵀMs, and the M-norm region
// then cuts such steps (the bulk of the path's motion) short by up to
// 1/(1 − cos(π/K)) ≈ 13 for K = 8. The default therefore couples the block
// factors in time, M = L (T/2 ⊗ I) Lᵀ (exact when neighbouring blocks are
// alike, ∂₁∂₂W ≈ −∂₂²W), at the cost of block Jacobi: on the finger (K = 8)
// it converged in 28 iterations where block Jacobi had not after 100. (The
// approximation is cruder where neighbouring shells are rotated against each
// other: at the minimiser of the plate, K = 6, CG needs 21 iterations with
// it, 13 with block Jacobi, 462 with the diagonal; newton_cg_test.) The
// ordering matters to the coupling, which compares factors: on the finger
// CHOLMOD's AMD gave 61 iterations and 513 block factorisations, METIS 28
// and 222 (Eigen's simplicial LLᵀ with its AMD, used before: 36 and 274).
//
// Rigid motions. Without fixed vertices E is invariant under an independent
// rigid motion of every interior shell: ∇E is orthogonal to the 6 rigid
// modes of each shell (exactly), H nearly annihilates them (exactly for
// translations), and the shell blocks are singular. The preconditioner
// includes the orthogonal projection P onto the complement of each shell's
// rigid modes at x: it applies P M⁻¹ P. CG then runs in that
// complement (every search direction is in the range of P), on a consistent
// system since ∇E is in it too; the step has no first-order rigid
// component, and the result cannot depend on one. The trust region bounds
// the steps besides. Fixed vertices leave fewer modes (rigid_modes.h:
// 3 with one, 1 with collinear ones, none with three non-collinear ones:
// P = I), and P removes those.
//
// Round-off. Near the minimiser the model decrease falls below the round-off
// of E; when both it and |E(x) − E(x + s)| are below 1e-12 |E|, the actual
// decrease is taken from the trapezoid rule −½ (∇E(x) + ∇E(x + s))ᵀs
// (exact up to O(‖s‖³)) and the step must also reduce ‖∇E‖. When a
// rejected step is too small to change x (max |s_i| <= 1e-15 max |x_i|:
// the region has shrunk that far, or ∇E is at its round-off floor), no step
// decreases E or ‖∇E‖ any more: line_search_failed.
//
// Counts: krylov_iterations = CG iterations (one product with H each),
// linear_solves = truncated CG solves (one per iteration), factorizations =
// block factorisations, failed ones (shift too small) included. The record's
// step_length is the radius Δ_k (in the M-norm) of the iteration's subproblem.

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <shellnewton/errors.h>
#include <string>

#include "solvers/monitor.h"
#include "solvers/shell_preconditioner.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton::detail {
namespace {

constexpr double kAcceptRatio = 1e-4;        // η of N&W Alg. 4.1
constexpr double kShrinkRatio = 0.25, kExpandRatio = 0.75;
constexpr double kResolvedDecrease = 1e-12;  // relative to |E|: below, E differences are mostly round-off
constexpr double kStepRoundOff = 1e-15;      // relative to max |x_i|: a smaller step leaves x as it is
constexpr int kMaxCgIterations = 1000;

// Finishes the solve when ‖∇E‖ meets the tolerance or the iteration limit is
// passed (the messages are the newton backend's); true when it did.
bool finished(SolveMonitor& monitor, int iteration, int max_iterations, double energy, double gradient_norm) {
  std::string why;
  Status status = Status::kConverged;
  if (gradient_norm <= monitor.tolerance()) {
    why = "gradient norm " + format(gradient_norm) + " <= tolerance " + format(monitor.tolerance());
  } else if (iteration > max_iterations) {
    status = Status::kMaxIterations;
    why = "stopped after " + std::to_string(max_iterations) + " iterations with gradient norm " + format(gradient_norm);
  } else {
    return false;
  }
  monitor.finish(status, why, energy, gradient_norm);
  return true;
}

}  // namespace

void minimize_newton_cg(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  minimize_newton_cg(monitor, options, x, PreconditionerKind::kTimeCoupled);
}

void minimize_newton_cg(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x,
                        PreconditionerKind preconditioner_kind) {
  PathEnergy& path = monitor.path();
  const int threads = path.threads();
  Eigen::VectorXd grad;
  double energy = monitor.gradient(x, grad), gradient_norm = grad.norm();
  if (!std::isfinite(energy)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  if (!monitor.record(0, energy, gradient_norm, 0.0)) {
    monitor.finish(Status::kInterrupted, "interrupted at the start", energy, gradient_norm);
    return;
  }

  Eigen::SparseMatrix<double> hessian;
  std::optional<SymmetricProduct> product;
  std::optional<ShellPreconditioner> preconditioner;
  const LinearMap multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { product->apply(in, out, threads); };
  const LinearMap precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    preconditioner->apply(in, out, threads);
  };
  bool new_iterate = true;
  double radius = 0.0;  // 0: not yet set
  for (int iteration = 1;; ++iteration) {
    if (finished(monitor, iteration, options.max_iterations, energy, gradient_norm)) return;

    if (new_iterate) {
      monitor.hessian(x, hessian, grad);
      if (!product) {
        product.emplace(hessian);
        preconditioner.emplace(preconditioner_kind, path);
      }
      const bool factorized = monitor.linear_algebra([&] {
        product->set_values(hessian);
        return preconditioner->update(hessian, x, threads, monitor.summary().factorizations);
      });
      if (!factorized)
        return monitor.finish(Status::kError, "a shell block of the Hessian could not be made positive definite",
                              energy, gradient_norm);
      new_iterate = false;
    }
    if (radius == 0.0) {
      Eigen::VectorXd descent;
      monitor.linear_algebra([&] { precondition(grad, descent); });
      radius = std::sqrt(grad.dot(descent));
    }

    const double forcing = std::min(0.5, std::sqrt(gradient_norm));
    const TrustRegionStep cg =
        monitor.linear_algebra([&] { return steihaug_cg(multiply, precondition, grad, radius, forcing, kMaxCgIterations); });
    monitor.count_linear_solve();
    monitor.summary().krylov_iterations += cg.iterations;

    const Eigen::VectorXd trial = x + cg.step;
    double trial_energy = monitor.energy(trial);
    Eigen::VectorXd trial_grad;
    const double predicted = -cg.model, actual = energy - trial_energy;
    double ratio = -std::numeric_limits<double>::infinity();
    if (std::isfinite(trial_energy) && predicted > 0) {
      const double resolved = kResolvedDecrease * std::abs(energy);
      if (predicted <= resolved && std::abs(actual) <= resolved) {
        trial_energy = monitor.gradient(trial, trial_grad);
        if (trial_grad.norm() < gradient_norm) ratio = -0.5 * (grad + trial_grad).dot(cg.step) / predicted;
      } else {
        ratio = actual / predicted;
      }
    }

    const double used_radius = radius;
    const bool on_boundary = cg.stop == CgStop::kBoundary || cg.stop == CgStop::kNegativeCurvature;
    if (ratio < kShrinkRatio)
      radius = kShrinkRatio * cg.norm;
    else if (ratio > kExpandRatio && on_boundary)
      radius = 2 * radius;
    if (ratio > kAcceptRatio) {
      x = trial;
      if (trial_grad.size() == 0) trial_energy = monitor.gradient(x, trial_grad);
      energy = trial_energy;
      grad = trial_grad;
      gradient_norm = grad.norm();
      new_iterate = true;
    } else if (cg.step.lpNorm<Eigen::Infinity>() <= kStepRoundOff * x.lpNorm<Eigen::Infinity>()) {
      return monitor.finish(Status::kLineSearchFailed,
                            "the rejected step is at the round-off of x: no step decreases E or the gradient norm " +
                                format(gradient_norm) + " (the round-off floor; the tolerance is " +
                                format(monitor.tolerance()) + ")",
                            energy, gradient_norm);
    }
    if (!monitor.record(iteration, energy, gradient_norm, used_radius))
      return monitor.finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration), energy,
                            gradient_norm);
  }
}

}  // namespace shellnewton::detail
