// Line-search Newton, factorised with CHOLMOD: on a semidefinite projection
// of the Hessian far from the solution, on the exact Hessian near it. Each
// Newton system is first solved by CG preconditioned with the last
// factorisation, and factorised anew only when CG needs too many iterations;
// indefinite exact Hessians fall back to the projected one until it stalls,
// then are shifted by a ladder from the exact Hessian's resolution up (rigid
// motions: from a rotation scale ∝ ‖∇E‖); Armijo backtracking that judges
// steps by ‖∇E‖ where E no longer resolves them and rejects steps that turn
// a face over.
// The design and the measurements behind it: docs/backends.md, "newton".

#include <algorithm>
#include <cmath>
#include <limits>
#include <shellnewton/errors.h>
#include <string>

#include "linalg/sparse_cholesky.h"
#include "solvers/hessian_phase.h"
#include "solvers/monitor.h"
#include "solvers/rigid_modes.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton::detail {
namespace {

constexpr double kArmijo = 1e-4;
constexpr int kMaxBacktracks = 60;
constexpr double kEnergyRoundOff = 1e-14;  // relative change of E below its round-off
constexpr int kMaxShiftIncreases = 40;
constexpr double kRotationShift = 0.1;  // × ‖∇E‖ / r: the rotation modes' scale, where a failed ladder resumes
constexpr int kMaxReuseIterations = 20;  // CG iterations on a reused factorisation before a new one pays

// Factorises H + τI for the first τ of the sequence τ₀ = `shift`,
// max(4τ₀, floor), 4 max(4τ₀, floor), … (at most `attempts` of them) for
// which Cholesky succeeds; `shift` is left at that τ, or at the last one tried.
bool factorize_shifted(SolveMonitor& monitor, SparseCholesky& cholesky, const Eigen::SparseMatrix<double>& hessian,
                       double& shift, double floor, int attempts) {
  for (int attempt = 0; attempt < attempts; ++attempt) {
    if (attempt > 0) shift = std::max(4.0 * shift, floor);
    const bool factorized = monitor.linear_algebra([&] { return cholesky.factorize(hessian, shift); });
    monitor.count_factorization();
    if (factorized) return true;
  }
  return false;
}

// The path Hessian's factor grows faster than the path (nested dissection of a
// surface times time: 1 500 entries per unknown on the 2 562-vertex sphere
// with K = 8, docs/memory.md).
void check_factor_fits(const SparseCholesky& cholesky, double limit) {
  if (const std::string why = cholesky.factor_does_not_fit(limit); !why.empty())
    throw InputError("newton: " + why + "; newton-cg factorises only the shell blocks");
}

// The Newton direction d of (H + τI) d = −∇E by CG preconditioned with the
// factorisation `cholesky` holds (of an earlier Hessian), to the relative
// residual `forcing`. Returns why CG stopped; d is usable only on kResidual.
CgStop reused_factor_step(SolveMonitor& monitor, SparseCholesky& cholesky, const Eigen::SparseMatrix<double>& hessian,
                          double shift, const Eigen::VectorXd& grad, double forcing, Eigen::VectorXd& direction) {
  const auto multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    out.noalias() = hessian.selfadjointView<Eigen::Upper>() * in;
    out += shift * in;
  };
  const auto precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { out = cholesky.solve(in); };
  const TrustRegionStep cg = monitor.linear_algebra([&] {
    return steihaug_cg(multiply, precondition, grad, std::numeric_limits<double>::infinity(),
                       forcing, kMaxReuseIterations);
  });
  monitor.summary().krylov_iterations += cg.iterations;
  direction = cg.step;
  return cg.stop;
}

}  // namespace


void minimize_newton(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  set_blas_threads(options.threads);
  Eigen::VectorXd grad;
  double energy = monitor.gradient(x, grad);
  if (!std::isfinite(energy)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  double gradient_norm = grad.norm();
  if (!monitor.record(0, x, energy, gradient_norm, 0.0))
    return monitor.finish(Status::kInterrupted, "interrupted at the start", energy, gradient_norm);

  Eigen::SparseMatrix<double> hessian;
  SparseCholesky& cholesky = monitor.path_cholesky();
  bool factor_ready = false;  // whether `cholesky` holds a factorisation to reuse
  double forcing = kMaxForcing;  // CG's relative residual, for the next reused factorisation
  // Whether the exact Hessian has a rigid near-null space (rigid_modes.h).
  const bool rigid_modes = has_rigid_modes(monitor.path(), x);
  // The phase (projected Hessian first). An exact Hessian that is not
  // positive definite sends it back to projected: with fixed vertices at the
  // first failed factorisation; with rigid modes, whose near-null space makes
  // H indefinite near any iterate, only when H + τI also fails at the
  // ladder's next rung (the rotations' scale). Once the projected phase has
  // stalled the exact Hessian is shifted by the ladder for good.
  HessianPhase phase;
  const double radius = rms_radius(monitor.path().shells(x).front());
  double shift = 0.0, shift_decrease = 0.25;
  // Assembles the phase's Hessian; returns β, the smallest shift: the
  // exact Hessian's resolution, or what lifts the projected one's null space.
  const auto assemble = [&] {
    if (!phase.exact()) {
      monitor.projected_hessian(x, hessian, grad);
      return negligible_shift(hessian);
    }
    monitor.hessian(x, hessian, grad);
    return resolved_eigenvalue(hessian);
  };
  // One analysis for both Hessians, which share their pattern.
  const auto analyse_once = [&] {
    if (cholesky.analysed()) return;  // (after a saddle escape the first run's analysis stands)
    monitor.linear_algebra([&] { cholesky.analyze(hessian, SparseCholesky::Ordering::kVertexNestedDissection); });
    check_factor_fits(cholesky, options.factor_memory_limit);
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

    // A warm start factorises the exact Hessian first, one try
    // (docs/backends.md, "Warm starts"): its factor preconditions CG on the
    // projected system of this step and on the exact systems after it.
    if (options.warm_start && iteration == 1) {
      monitor.hessian(x, hessian, grad);
      analyse_once();
      shift = resolved_eigenvalue(hessian);
      factor_ready = factorize_shifted(monitor, cholesky, hessian, shift, shift, 1);
    }
    double beta = assemble();
    analyse_once();
    Eigen::VectorXd direction;
    // Where a shift ladder goes after its first failure: the rotations' scale
    // when they are free and the Hessian exact, else β.
    const auto ladder_floor = [&] {
      return phase.exact() && rigid_modes ? std::max(beta, kRotationShift * gradient_norm / radius) : beta;
    };
    // The Newton system (H + τI) d = −∇E of the phase's H: by CG on the last
    // factorisation if it still serves, else by a new one.
    const auto solve_system = [&](int attempts) {
      if (factor_ready) {
        const CgStop stop = reused_factor_step(monitor, cholesky, hessian, shift, grad, forcing, direction);
        if (stop == CgStop::kResidual) return true;
        // With fixed vertices negative curvature of the exact H means it is indefinite.
        if (stop == CgStop::kNegativeCurvature && phase.exact() && phase.falls_back() && !rigid_modes) return false;
      }
      factor_ready = factorize_shifted(monitor, cholesky, hessian, shift, ladder_floor(), attempts);
      if (factor_ready) direction = monitor.linear_algebra([&] { return Eigen::VectorXd(-cholesky.solve(grad)); });
      return factor_ready;
    };
    bool solved = false;
    if (phase.exact()) {
      shift = std::max(beta, shift * shift_decrease);
      // An exact Hessian that is not positive definite (with rigid modes: not
      // even shifted by their scale) is indefinite: this step uses the projected one.
      solved = solve_system(phase.falls_back() ? (rigid_modes ? 2 : 1) : kMaxShiftIncreases);
      if (!solved) {
        phase.indefinite(gradient_norm);
        beta = assemble();
      }
    }
    if (!phase.exact()) {
      shift = beta;
      solved = solve_system(kMaxShiftIncreases);
    }
    if (!solved)
      return monitor.finish(Status::kError,
                            std::string("the ") + (phase.exact() ? "" : "projected ") +
                                "Hessian could not be made positive definite (shift up to " + format(shift) + ")",
                            energy, gradient_norm);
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
      trial_energy = monitor.step_energy(x, trial);
      trial_gradient_norm = -1.0;
      if (std::isfinite(trial_energy) && trial_energy < energy && trial_energy <= energy + kArmijo * step * slope) {
        accepted = true;
      } else if (std::abs(trial_energy - energy) <= kEnergyRoundOff * std::abs(energy) ||
                 (std::isfinite(trial_energy) && -slope * step <= kEnergyRoundOff * std::abs(energy))) {
        // E did not change beyond its round-off, or the decrease the model
        // predicts is below it (then E's noise, larger on stiff shells, decides nothing).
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
    forcing = eisenstat_walker_forcing(forcing, grad.norm() / gradient_norm, kMaxForcing);
    gradient_norm = grad.norm();
    if (!monitor.record(iteration, x, energy, gradient_norm, step, shift))
      return monitor.finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration), energy,
                            gradient_norm);
    if (phase.after_step(step == 1.0, gradient_norm)) shift = 0.0;
  }
}

}  // namespace shellnewton::detail
