// Line-search Newton on the exact path Hessian, factorised with CHOLMOD.
//
// Indefinite and singular Hessians. Far from the solution the Hessian can be
// indefinite, and without fixed vertices it has a 6(K−1)-dimensional
// near-null space of rigid motions of the interior shells (SPEC §2), whose
// eigenvalues are O(‖∇E‖) of either sign. Both are handled by one mechanism:
// H + τI is factorised with the first shift τ >= 0 of the sequence
// 0, β, 4β, 16β, … (β = 1e-8 · max |diag H|) for which Cholesky succeeds,
// starting each iteration from a quarter of the previous shift (after
// Nocedal & Wright, Alg. 3.3; the factor 4 trades a slightly larger shift
// for fewer failed factorisations). Rigid motions leave E unchanged and ∇E is orthogonal to
// them, so the shifted step has no rigid component to speak of and the
// result does not depend on the treatment; as ∇E → 0 the shift returns to 0
// and the iteration converges quadratically.
//
// Line search: backtracking with the Armijo condition (c1 = 1e-4) and
// safeguarded quadratic interpolation; a trial point with E = +∞ (a collapsed
// triangle) is rejected by halving the step, so no accepted iterate leaves
// the domain.

#include <algorithm>
#include <cmath>
#include <shellnewton/errors.h>
#include <string>

#include "linalg/sparse_cholesky.h"
#include "solvers/monitor.h"

namespace shellnewton::detail {
namespace {

constexpr double kArmijo = 1e-4;
constexpr int kMaxBacktracks = 60;
constexpr int kMaxShiftIncreases = 40;

std::string format(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3e", value);
  return buffer;
}

}  // namespace

void minimize_newton(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  Eigen::VectorXd grad;
  double energy = monitor.gradient(x, grad);
  if (!std::isfinite(energy)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  double gradient_norm = grad.norm();
  if (!monitor.record(0, energy, gradient_norm, 0.0))
    return monitor.finish(Status::kInterrupted, "interrupted at the start", energy, gradient_norm);

  Eigen::SparseMatrix<double> hessian;
  SparseCholesky cholesky;
  bool analysed = false;
  double shift = 0.0;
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

    monitor.hessian(x, hessian, grad);
    const double beta = 1e-8 * std::max(hessian.diagonal().cwiseAbs().maxCoeff(), 1e-300);
    bool factorized = false;
    monitor.linear_algebra([&] {
      if (!analysed) cholesky.analyze(hessian);
      analysed = true;
      shift = shift / 4 < beta ? 0.0 : shift / 4;
      for (int attempt = 0; attempt < kMaxShiftIncreases && !factorized; ++attempt) {
        factorized = cholesky.factorize(hessian, shift);
        monitor.count_factorization();
        if (!factorized) shift = std::max(4.0 * shift, beta);
      }
    });
    if (!factorized)
      return monitor.finish(Status::kError,
                            "the Hessian could not be made positive definite (shift up to " + format(shift) + ")", energy,
                            gradient_norm);
    const Eigen::VectorXd direction = monitor.linear_algebra([&] { return Eigen::VectorXd(-cholesky.solve(grad)); });
    monitor.count_linear_solve();
    const double slope = grad.dot(direction);
    if (!(slope < 0))
      return monitor.finish(Status::kLineSearchFailed, "the Newton direction is not a descent direction", energy,
                            gradient_norm);

    // Backtracking: accept the first t with E(x + t d) <= E(x) + c1 t ∇E·d.
    double step = 1.0, trial_energy = 0.0;
    bool accepted = false;
    for (int backtrack = 0; backtrack < kMaxBacktracks; ++backtrack) {
      trial_energy = monitor.energy(x + step * direction);
      if (std::isfinite(trial_energy) && trial_energy <= energy + kArmijo * step * slope) {
        accepted = true;
        break;
      }
      // Minimiser of the quadratic through E(x), its slope and E(x + t d), kept in [0.1 t, 0.5 t].
      const double curvature = trial_energy - energy - slope * step;
      const double interpolated =
          std::isfinite(trial_energy) && curvature > 0 ? -slope * step * step / (2 * curvature) : 0.5 * step;
      step = std::clamp(interpolated, 0.1 * step, 0.5 * step);
    }
    if (!accepted)
      return monitor.finish(Status::kLineSearchFailed,
                            "no decrease of E along the Newton direction (gradient norm " + format(gradient_norm) +
                                ": at the round-off floor, or above the tolerance " + format(monitor.tolerance()) + ")",
                            energy, gradient_norm);
    x += step * direction;
    energy = monitor.gradient(x, grad);
    gradient_norm = grad.norm();
    if (!monitor.record(iteration, energy, gradient_norm, step, shift))
      return monitor.finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration), energy,
                            gradient_norm);
  }
}

}  // namespace shellnewton::detail
