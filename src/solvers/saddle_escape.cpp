// Leaving saddles. Newton's method (newton, ipopt, kinsol) stops where ∇E
// vanishes, and so do dfp and lbfgs; started exactly on a saddle (a symmetric
// path, e.g. the linear interpolation between mirror images) none of them
// moves at all, and newton-cg's trust region follows negative curvature only
// where CG meets it, which it does not when ∇E = 0. So the driver leaves a
// saddle for every backend alike: along the eigenvector of the most negative
// eigenvalue, by a line search on E in both directions (the saddle is
// symmetric to second order, E decreases either way), then the backend
// starts afresh there (dfp and lbfgs with a new inverse-Hessian
// approximation), its iterations numbered on from the escape's record.

#include "solvers/saddle_escape.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "solvers/second_order_check.h"

namespace shellnewton::detail {
namespace {

constexpr int kMaxHalvings = 40;
constexpr int kMaxDoublings = 20;
constexpr double kModelDecrease = 1e-3;  // the first trial's model decrease ½|λ|t², relative to |E|

}  // namespace

double escape_saddle(SolveMonitor& monitor, const Eigen::VectorXd& direction, double curvature, Eigen::VectorXd& x,
                     double& energy) {
  // The first trial: the model's decrease a small fraction of E, but no more
  // than a tenth of the shells' size per vertex on average.
  const double size = rms_radius(monitor.path().shells(x).front()) * std::sqrt(x.size() / 3.0);
  const double first = std::min(std::sqrt(2 * kModelDecrease * std::max(std::abs(energy), 1e-300) / -curvature),
                                0.1 * size);
  double best_step = 0.0, best_energy = energy;
  for (const double sign : {1.0, -1.0}) {
    double step = first, value = monitor.energy(x + sign * step * direction);
    for (int halving = 0; halving < kMaxHalvings && !(value < energy); ++halving) {
      step /= 2;
      value = monitor.energy(x + sign * step * direction);
    }
    if (!(value < energy)) continue;
    for (int doubling = 0; doubling < kMaxDoublings; ++doubling) {
      const double further = monitor.energy(x + sign * 2 * step * direction);
      if (!(further < value)) break;
      step *= 2;
      value = further;
    }
    if (value < best_energy) {
      best_energy = value;
      best_step = sign * step;
    }
  }
  if (best_step == 0.0) return 0.0;
  x += best_step * direction;
  energy = best_energy;
  return std::abs(best_step);
}

void minimize_checked(SolveMonitor& monitor, Minimizer minimize, const SolverOptions& options, Eigen::VectorXd& x) {
  SolverSummary& summary = monitor.summary();
  struct TotalTime {  // the checks and escapes run after the backend's finish(): the total includes them
    SolveMonitor& monitor;
    ~TotalTime() { monitor.summary().timings.total = monitor.seconds(); }
  } total_time{monitor};
  SolverOptions run = options;
  for (;;) {
    minimize(monitor, run, x);
    if (summary.status != Status::kConverged) return;
    if (!options.second_order_check) {
      summary.status = Status::kStationary;
      summary.message += "; not checked for a minimum (the second-order check is off)";
      return;
    }
    const SecondOrderCheck check = check_second_order(monitor, x);
    if (!check.checked) {
      summary.status = Status::kStationary;
      summary.message += "; " + check.description;
      return;
    }
    summary.second_order_checked = true;
    summary.second_order_estimated = check.estimated;
    summary.negative_eigenvalues = check.negative_eigenvalues;
    summary.rigid_modes = check.rigid_modes;
    summary.lowest_eigenvalue = check.minimum ? summary.lowest_eigenvalue : check.lowest_eigenvalue;
    const std::string stationary = summary.message;
    summary.message = stationary + "; " + check.description;
    if (summary.saddle_escapes > 0)
      summary.message += " (after " + std::to_string(summary.saddle_escapes) + " saddle escape" +
                         (summary.saddle_escapes == 1 ? "" : "s") + ")";
    if (check.minimum) return;
    summary.status = Status::kSaddle;
    if (summary.saddle_escapes >= options.max_saddle_escapes) {
      summary.message += "; not left: " + std::to_string(options.max_saddle_escapes) + " saddle escapes allowed";
      return;
    }
    if (!(check.lowest_eigenvalue < 0)) {
      summary.message += "; not left: Lanczos found no direction of negative curvature";
      return;
    }
    double energy = summary.path_energy;
    const double step = escape_saddle(monitor, check.direction, check.lowest_eigenvalue, x, energy);
    if (step == 0.0) {
      summary.message += "; not left: no step along the direction of negative curvature decreases E";
      return;
    }
    ++summary.saddle_escapes;
    Eigen::VectorXd grad;
    energy = monitor.gradient(x, grad);
    if (!monitor.record_saddle_escape(x, energy, grad.norm(), step)) {
      monitor.finish(Status::kInterrupted, "interrupted after the saddle escape in iteration " +
                                               std::to_string(summary.iterations), energy, grad.norm());
      return;
    }
    run.max_iterations = std::max(0, options.max_iterations - summary.iterations);
    run.warm_start = false;  // past a saddle the exact Hessian is indefinite
  }
}

}  // namespace shellnewton::detail
