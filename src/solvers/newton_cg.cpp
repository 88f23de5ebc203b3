// Trust-region Newton with Steihaug–Toint truncated CG (Nocedal & Wright,
// Alg. 4.1; steihaug_cg.h) on the semidefinite projection of the Hessian far
// from the minimiser and the exact Hessian near it (newton's rule,
// hessian_phase.h), preconditioned by one CHOLMOD
// factor per interior shell, coupled in time (shell_preconditioner.h); the
// path Hessian is never factorised. Rigid motions are projected out of the
// preconditioner. The design and the measurements behind it:
// docs/backends.md, "newton-cg".

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <shellnewton/errors.h>
#include <string>

#include "solvers/hessian_phase.h"
#include "solvers/monitor.h"
#include "solvers/rigid_modes.h"
#include "solvers/shell_preconditioner.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton::detail {
namespace {

constexpr double kAcceptRatio = 1e-4;        // η of N&W Alg. 4.1
constexpr double kShrinkRatio = 0.25, kExpandRatio = 0.75;
constexpr double kResolvedDecrease = 1e-12;  // relative to |E|: below, E differences are mostly round-off
constexpr double kStepRoundOff = 1e-15;      // relative to max |x_i|: a smaller step leaves x as it is
constexpr int kMaxCgIterations = 1000;
// Kept shell factors on which CG needed more iterations than this per digit
// of its residual reduction have aged: they are renewed (docs/backends.md,
// "newton-cg").
constexpr double kKeptFactorCgIterationsPerDigit = 5;
// The exact model's CG stops once ‖∇E + Hs‖ is this fraction of the gradient
// tolerance, so that the last system is not solved past what the tolerance
// needs (Kelley, Solving Nonlinear Equations with Newton's Method, §3.2.3,
// bounds the forcing term so; the Euclidean residual is tested, since the
// preconditioned one need not bound it). newton does not use it: its
// systems are solved on the whole path's factor, where the last few CG
// iterations cost little (docs/backends.md, newton-cg).
constexpr double kOversolveMargin = 0.5;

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
  if (!monitor.record(0, x, energy, gradient_norm, 0.0)) {
    monitor.finish(Status::kInterrupted, "interrupted at the start", energy, gradient_norm);
    return;
  }

  Eigen::SparseMatrix<double> hessian;
  std::optional<SymmetricProduct> product;
  std::unique_ptr<ShellPreconditioner> preconditioner;
  bool preconditioner_valid = false;  // its last update succeeded
  bool exact_hessian_at_x = false;    // `hessian` holds the exact Hessian at x
  // However the solve ends, the end point's check may use them (monitor.h).
  struct LeaveForTheCheck {
    SolveMonitor& monitor;
    Eigen::SparseMatrix<double>& hessian;
    std::unique_ptr<ShellPreconditioner>& preconditioner;
    const bool& valid;
    const bool& exact_at_x;
    const Eigen::VectorXd& x;
    ~LeaveForTheCheck() {
      if (!valid) preconditioner.reset();
      monitor.leave_for_the_check(hessian, std::move(preconditioner), exact_at_x ? &x : nullptr);
    }
  } leave_for_the_check{monitor, hessian, preconditioner, preconditioner_valid, exact_hessian_at_x, x};
  const LinearMap multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { product->apply(in, out, threads); };
  const LinearMap precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    preconditioner->apply(in, out, threads);
  };
  // With rigid modes a shell block of the exact Hessian needs a shift anyway
  // (their near-null space): there only a poor exact step sends the phase back.
  const bool rigid_modes = has_rigid_modes(path, x);
  HessianPhase phase;
  double radius = 0.0;  // 0: not yet set
  // Assembles the phase's Hessian at x and updates the product and the preconditioner (or, with
  // `keep_factors`, only its projection); false when a shell block could not be made positive definite.
  bool assembled_exact = false;  // the kind of the Hessian the preconditioner was last built from
  const auto assemble = [&](bool keep_factors) {
    if (preconditioner && phase.exact() != assembled_exact) preconditioner->forget_shifts();
    assembled_exact = phase.exact();
    if (!phase.exact())
      monitor.projected_hessian(x, hessian, grad);
    else if (!exact_hessian_at_x)
      monitor.hessian(x, hessian, grad);
    exact_hessian_at_x = phase.exact();
    if (!product) {
      product.emplace(hessian);
      preconditioner = std::make_unique<ShellPreconditioner>(preconditioner_kind, hessian, path);  // no copy
    }
    return monitor.linear_algebra([&] {
      product->set_values(hessian);
      if (keep_factors) {
        preconditioner->keep_factors(x, threads);
        return true;
      }
      preconditioner_valid = preconditioner->update(hessian, x, threads, monitor.summary().factorizations);
      return preconditioner_valid;
    });
  };
  // Near the minimiser the exact Hessian changes little between iterates, and
  // the shell factors of one precondition the next CG nearly as well: they
  // are kept while the exact phase goes on with interior steps whose CG took
  // at most kKeptFactorCgIterationsPerDigit (docs/backends.md, "newton-cg").
  int last_cg_iterations = 0;
  double last_forcing = kMaxForcing;
  bool last_step_interior = false;
  const auto keeps_factors = [&] {
    return phase.exact() && assembled_exact && preconditioner_valid && preconditioner->factor_count() > 0 &&
           last_step_interior &&
           cg_iterations_per_digit(last_cg_iterations, last_forcing) <= kKeptFactorCgIterationsPerDigit;
  };
  double exact_forcing = kMaxForcing;  // Eisenstat–Walker's, updated at every accepted step
  bool exact_before = false;            // the last CG solve was of the exact model
  const auto truncated_cg = [&] {
    // The projected model's steps converge linearly however accurately they
    // are solved: there N&W's loose term min(1/2, sqrt(‖∇E‖)). The exact
    // model's converge quadratically, and Eisenstat–Walker's term follows
    // them, from the looser one's value where the exact phase begins: on the
    // finger's finest of 4 levels 5 iterations instead of 7, on the spheres
    // (‖∇E‖ small from the start) 4 (docs/backends.md, "newton-cg").
    const double loose = std::min(kMaxForcing, std::sqrt(gradient_norm));
    if (phase.exact() && !exact_before) exact_forcing = std::min(exact_forcing, loose);
    exact_before = phase.exact();
    const double forcing = phase.exact() ? exact_forcing : loose;
    const double enough = phase.exact() ? kOversolveMargin * monitor.tolerance() : 0.0;
    const TrustRegionStep step = monitor.linear_algebra(
        [&] { return steihaug_cg(multiply, precondition, grad, radius, forcing, kMaxCgIterations, enough); });
    last_forcing = forcing;
    monitor.count_linear_solve();
    monitor.summary().krylov_iterations += step.iterations;
    return step;
  };
  const auto block_failure = [&] {
    monitor.finish(Status::kError, "a shell block of the Hessian could not be made positive definite", energy,
                   gradient_norm);
  };
  bool new_iterate = true;
  for (int iteration = 1;; ++iteration) {
    if (finished(monitor, iteration, options.max_iterations, energy, gradient_norm)) return;

    if (new_iterate) {
      if (!assemble(keeps_factors())) return block_failure();
      if (phase.exact() && phase.falls_back() && !rigid_modes && preconditioner->kept() == 0 &&
          preconditioner->shifted()) {
        // A shell block of the exact Hessian is not positive definite, so
        // neither is the Hessian: as newton after a failed factorisation,
        // this iteration steps with the projected one (docs/stability.md,
        // "Snap-through"; CG need not meet the negative curvature).
        phase.indefinite(gradient_norm);
        if (!assemble(false)) return block_failure();
      }
      new_iterate = false;
    }
    if (radius == 0.0) {
      Eigen::VectorXd descent;
      monitor.linear_algebra([&] { precondition(grad, descent); });
      radius = std::sqrt(grad.dot(descent));
    }

    TrustRegionStep cg = truncated_cg();
    Eigen::VectorXd trial, trial_grad;
    double trial_energy = 0.0;
    // The ratio ρ of actual to predicted decrease of the step cg (−∞: E = +∞ there or no predicted decrease).
    const auto decrease_ratio = [&] {
      trial = x + cg.step;
      trial_energy = monitor.step_energy(x, trial);
      trial_grad.resize(0);
      const double predicted = -cg.model, actual = energy - trial_energy;
      if (!std::isfinite(trial_energy) || !(predicted > 0)) return -std::numeric_limits<double>::infinity();
      const double resolved = kResolvedDecrease * std::abs(energy);
      if (predicted <= resolved && std::abs(actual) <= resolved) {
        trial_energy = monitor.gradient(trial, trial_grad);
        return trial_grad.norm() < gradient_norm ? -0.5 * (grad + trial_grad).dot(cg.step) / predicted
                                                 : -std::numeric_limits<double>::infinity();
      }
      return actual / predicted;
    };
    double ratio = decrease_ratio();
    if (phase.exact() && phase.falls_back() && !(cg.stop == CgStop::kResidual && ratio > kExpandRatio)) {
      // The exact model is trusted where its step is its own minimiser and
      // predicts E well (Newton's basin). Elsewhere it is indefinite or poor,
      // and following it leads a compressed shell into folds
      // (docs/stability.md, "Snap-through"): as newton after a failed
      // factorisation, this iteration steps with the projected Hessian.
      phase.indefinite(gradient_norm);
      if (!assemble(false)) return block_failure();
      cg = truncated_cg();
      ratio = decrease_ratio();
    }

    const double used_radius = radius;
    const bool on_boundary = cg.stop == CgStop::kBoundary || cg.stop == CgStop::kNegativeCurvature;
    if (ratio < kShrinkRatio)
      radius = kShrinkRatio * cg.norm;
    else if (ratio > kExpandRatio && on_boundary)
      radius = 2 * radius;
    if (ratio > kAcceptRatio) {
      x = trial;
      // The exact phase's next iterate needs the exact Hessian, whose assembly
      // gives the gradient too (a separate gradient costs a fifth of it), and
      // at the last iterate the end point's check needs it.
      exact_hessian_at_x = phase.exact() && trial_grad.size() == 0;
      if (exact_hessian_at_x)
        trial_energy = monitor.hessian(x, hessian, trial_grad);
      else if (trial_grad.size() == 0)
        trial_energy = monitor.gradient(x, trial_grad);
      energy = trial_energy;
      grad = trial_grad;
      exact_forcing = eisenstat_walker_forcing(exact_forcing, grad.norm() / gradient_norm, kMaxForcing);
      last_step_interior = cg.stop == CgStop::kResidual;
      last_cg_iterations = cg.iterations;
      gradient_norm = grad.norm();
      new_iterate = true;
      phase.after_step(cg.stop == CgStop::kResidual, gradient_norm);
    } else if (cg.step.lpNorm<Eigen::Infinity>() <= kStepRoundOff * x.lpNorm<Eigen::Infinity>()) {
      return monitor.finish(Status::kLineSearchFailed,
                            "the rejected step is at the round-off of x: no step decreases E or the gradient norm " +
                                format(gradient_norm) + " (the round-off floor; the tolerance is " +
                                format(monitor.tolerance()) + ")",
                            energy, gradient_norm);
    }
    if (!monitor.record(iteration, x, energy, gradient_norm, used_radius))
      return monitor.finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration), energy,
                            gradient_norm);
  }
}

}  // namespace shellnewton::detail
