// Line-search Newton, factorised with CHOLMOD: on a semidefinite projection
// of the Hessian far from the solution, on the exact Hessian near it.
//
// Projected phase. Far from the minimiser the exact Hessian is indefinite,
// and making H + τI positive definite takes a large shift τ, found by failed
// factorisations (each as costly as a successful one), which turns the step
// into a short gradient-like one. So the iteration starts on the projected
// Hessian (PathEnergy::projected_hessian: semidefinite element by element),
// factorised with the shift β = 1e-8 · max |diag H| that its null space
// (the translations of the shells, among others) needs: it succeeds at the
// first attempt. It converges fast far from the minimiser, but only linearly
// near it (the projection drops curvature the exact Hessian has). After a
// full projected step (t = 1) the exact Hessian takes over: the tail
// converges quadratically, and the limit is the exact minimiser (the
// projection only changes the path to it).
//
// Exact phase with fixed vertices. There is no rigid near-null space, so an
// exact Hessian that Cholesky rejects without a shift is indefinite: that
// iteration steps with the projected Hessian instead (one failed
// factorisation, one more assembly) and is back in the projected phase,
// which tries the exact Hessian again only once ‖∇E‖ has fallen below
// kRetryRatio times its value at the failed try (fewer failed
// factorisations; the minimiser's basin is approached meanwhile).
//
// Exact phase without fixed vertices. The Hessian has a 6(K−1)-dimensional
// near-null space of rigid motions of the interior shells (SPEC §2), whose
// eigenvalues are O(‖∇E‖) of either sign, so the unshifted Hessian is rarely
// positive definite. H + τI is factorised with the first shift of the
// sequence τ₀, 4τ₀, 16τ₀, … for which Cholesky succeeds (after Nocedal &
// Wright, Alg. 3.3; the factor 4 trades a slightly larger shift for fewer
// failed factorisations). The start τ₀ is 0 unless the previous iteration
// needed a shift τ; then τ₀ = τ · min(1/4, ‖∇E_k‖/‖∇E_{k−1}‖) (0 once below
// β). The shift follows ‖∇E‖ down and the iteration keeps converging
// quadratically (as Levenberg–Marquardt with a shift ∝ ‖∇E‖). Rigid motions
// leave E unchanged and ∇E is orthogonal to them, so the shifted (or
// projected) step has no rigid component to speak of and the result does not
// depend on the treatment.
//
// Line search: backtracking with the Armijo condition (c1 = 1e-4) and
// safeguarded quadratic interpolation; a trial point with E = +∞ (a collapsed
// triangle) is rejected by halving the step, so no accepted iterate leaves
// the domain. Close to the minimiser E stops resolving the decrease of a
// step (it is O(‖∇E‖²), below the round-off of E) long before ‖∇E‖ reaches
// its own floor; there a step whose energy change is within round-off is
// judged by ‖∇E‖ instead, and accepted if it decreases it. When neither E
// nor ‖∇E‖ can be decreased, the solve reports line_search_failed.

#include <algorithm>
#include <cmath>
#include <limits>
#include <shellnewton/errors.h>
#include <string>

#include "linalg/sparse_cholesky.h"
#include "solvers/monitor.h"

namespace shellnewton::detail {
namespace {

constexpr double kArmijo = 1e-4;
constexpr int kMaxBacktracks = 60;
constexpr double kEnergyRoundOff = 1e-14;  // relative change of E below its round-off
constexpr int kMaxShiftIncreases = 40;
constexpr double kRetryRatio = 0.25;  // after an indefinite exact Hessian, ‖∇E‖ must fall this much before the next try

// Factorises H + τI for the first τ of the sequence τ₀ = `shift`,
// max(4τ₀, β), 4 max(4τ₀, β), … (at most `attempts` of them) for which
// Cholesky succeeds; `shift` is left at that τ, or at the last one tried.
bool factorize_shifted(SolveMonitor& monitor, SparseCholesky& cholesky, const Eigen::SparseMatrix<double>& hessian,
                       double& shift, double beta, int attempts) {
  for (int attempt = 0; attempt < attempts; ++attempt) {
    if (attempt > 0) shift = std::max(4.0 * shift, beta);
    const bool factorized = monitor.linear_algebra([&] { return cholesky.factorize(hessian, shift); });
    monitor.count_factorization();
    if (factorized) return true;
  }
  return false;
}

}  // namespace


void minimize_newton(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  set_blas_threads(options.threads);
  Eigen::VectorXd grad;
  double energy = monitor.gradient(x, grad);
  if (!std::isfinite(energy)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  double gradient_norm = grad.norm();
  if (!monitor.record(0, energy, gradient_norm, 0.0))
    return monitor.finish(Status::kInterrupted, "interrupted at the start", energy, gradient_norm);

  Eigen::SparseMatrix<double> hessian;
  SparseCholesky cholesky;
  // Without fixed vertices the exact Hessian has the rigid near-null space.
  const bool rigid_modes = monitor.path().fixed_vertices().empty();
  bool exact = false;  // the phase: projected Hessian first
  double retry_below = std::numeric_limits<double>::infinity();  // the exact Hessian is tried when ‖∇E‖ is below
  double shift = 0.0, shift_decrease = 0.25;
  // Assembles the phase's Hessian; returns β, the smallest shift.
  const auto assemble = [&] {
    if (exact)
      monitor.hessian(x, hessian, grad);
    else
      monitor.projected_hessian(x, hessian, grad);
    return 1e-8 * std::max(hessian.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  };
  for (int iteration = 1;; ++iteration) {
    if (gradient_norm <= monitor.tolerance())
      return monitor.finish(Status::kConverged, "gradient norm " + format(gradient_norm) + " <= tolerance " +
                                                    format(monitor.tolerance()),
                            energy, gradient_norm);
    if (iteration > options.max_iterations)
      return monitor.finish(Status::kMaxIterations,
                            "stopped after " + std::to_string(options.max_iterations) + " iterations with gradient norm " +
                                format(gradient_norm),
                            energy, gradient_norm);

    double beta = assemble();
    if (iteration == 1) monitor.linear_algebra([&] { cholesky.analyze(hessian); });
    bool factorized = false;
    if (exact) {
      shift = shift * shift_decrease < beta ? 0.0 : shift * shift_decrease;
      // With fixed vertices an exact Hessian that is not positive definite is
      // indefinite (no rigid mode to blame): this step uses the projected one.
      factorized = factorize_shifted(monitor, cholesky, hessian, shift, beta, rigid_modes ? kMaxShiftIncreases : 1);
      if (!factorized) {
        exact = false;
        retry_below = kRetryRatio * gradient_norm;
        beta = assemble();
      }
    }
    if (!exact) {
      shift = beta;
      factorized = factorize_shifted(monitor, cholesky, hessian, shift, beta, kMaxShiftIncreases);
    }
    if (!factorized)
      return monitor.finish(Status::kError,
                            std::string("the ") + (exact ? "" : "projected ") +
                                "Hessian could not be made positive definite (shift up to " + format(shift) + ")",
                            energy, gradient_norm);
    const Eigen::VectorXd direction = monitor.linear_algebra([&] { return Eigen::VectorXd(-cholesky.solve(grad)); });
    monitor.count_linear_solve();
    const double slope = grad.dot(direction);
    if (!(slope < 0))
      return monitor.finish(Status::kLineSearchFailed, "the Newton direction is not a descent direction", energy,
                            gradient_norm);

    // Backtracking: accept the first t with E(x + t d) <= E(x) + c1 t ∇E·d.
    double step = 1.0;
    bool accepted = false;
    Eigen::VectorXd trial, trial_grad;
    double trial_energy = 0.0, trial_gradient_norm = -1.0;  // < 0: not evaluated
    for (int backtrack = 0; backtrack < kMaxBacktracks && !accepted; ++backtrack) {
      trial = x + step * direction;
      trial_energy = monitor.energy(trial);
      trial_gradient_norm = -1.0;
      if (std::isfinite(trial_energy) && trial_energy < energy && trial_energy <= energy + kArmijo * step * slope) {
        accepted = true;
      } else if (std::abs(trial_energy - energy) <= kEnergyRoundOff * std::abs(energy)) {
        trial_energy = monitor.gradient(trial, trial_grad);
        trial_gradient_norm = trial_grad.norm();
        // Near the minimiser a Newton step reduces ‖∇E‖ quadratically: ask for
        // a clear decrease, which round-off noise at the floor does not give.
        accepted = trial_gradient_norm < 0.5 * gradient_norm;
      }
      if (accepted) break;
      // Minimiser of the quadratic through E(x), its slope and E(x + t d), kept in [0.1 t, 0.5 t].
      const double curvature = trial_energy - energy - slope * step;
      const double interpolated =
          std::isfinite(trial_energy) && curvature > 0 ? -slope * step * step / (2 * curvature) : 0.5 * step;
      step = std::clamp(interpolated, 0.1 * step, 0.5 * step);
    }
    if (!accepted)
      return monitor.finish(Status::kLineSearchFailed,
                            "no step along the Newton direction decreases E or the gradient norm " +
                                format(gradient_norm) + " (the round-off floor; the tolerance is " +
                                format(monitor.tolerance()) + ")",
                            energy, gradient_norm);
    x = trial;
    if (trial_gradient_norm >= 0) {
      grad = trial_grad;
      energy = trial_energy;
    } else {
      energy = monitor.gradient(x, grad);
    }
    shift_decrease = std::min(0.25, grad.norm() / gradient_norm);
    gradient_norm = grad.norm();
    if (!monitor.record(iteration, energy, gradient_norm, step, shift))
      return monitor.finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration), energy,
                            gradient_norm);
    if (!exact && step == 1.0 && gradient_norm <= retry_below) {
      exact = true;
      shift = 0.0;
    }
  }
}

}  // namespace shellnewton::detail
