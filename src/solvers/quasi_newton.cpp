// The quasi-Newton backends dfp and lbfgs (see quasi_newton.h).
//
// Limited-memory DFP. The DFP update of the inverse,
//   H₊ = H − H y yᵀ H / (yᵀ H y) + s sᵀ / (yᵀ s),
// is the BFGS update of the direct Hessian approximation with s and y
// swapped, so it inherits the compact representation of Byrd, Nocedal and
// Schnabel (1994, Thm 2.3) with the same swap: for the pairs S = [s_i],
// Y = [y_i], oldest first, and H₀ = γ M⁻¹ (M = I without a preconditioner),
// Z = M⁻¹ Y,
//   H = γ M⁻¹ − [γZ  S] N⁻¹ [γZᵀ; Sᵀ],   N = [γ YᵀZ  L; Lᵀ  −D],
// L the strictly lower triangle of YᵀS (L_ij = y_iᵀ s_j, i > j) and
// D = diag(y_iᵀ s_i). YᵀZ and YᵀS are kept up to date with 3m dot products
// per pair, and H v costs 4m dot/axpy products, a 2m×2m LU solve and one
// M⁻¹: O(m n + m³) per iteration. A new M recomputes Z (m solves).
//
// Evaluations: the line search (line_search.h) evaluates E at every trial
// point and ∇E only where the sufficient decrease holds, so an iteration
// whose first trial step t = 1 is accepted costs one energy and one gradient.

#include "solvers/quasi_newton.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <optional>
#include <shellnewton/errors.h>

#include "solvers/monitor.h"
#include "solvers/shell_preconditioner.h"

namespace shellnewton::detail {
namespace {

using Eigen::VectorXd;

// m for memory = 0, measured (bench/results/bench_quasi_newton_memory.json
// and README): on the finger (K = 8) lbfgs with m = 10 reached the paper's
// criterion in 2908 iterations; after 2500 iterations E − E_newton was
// 2.1e-3 (m = 5), 8.8e-4 (10), 8.0e-4 (20), 7.3e-4 (50) at up to 10% more
// time per iteration for m = 50. DFP to the paper's criterion took 6458,
// 5723, 6058, 8073 iterations on the plate (K = 3) and 6434, 5085, 4598,
// 3794 on the double square for m = 5, 10, 20, 50. m = 10 is as good as
// any larger m for lbfgs and best or near it for dfp.
constexpr int kDefaultMemory = 10;
// The line search's energy slack (line_search.h), relative to |E|: above the
// round-off of E (a sum of one term per face and step, relative error
// ~1e-15), below any decrease that matters; newton-cg's kResolvedDecrease.
constexpr double kEnergySlack = 1e-12;
// At the gradient's own round-off floor the slope is noise too, and with
// the slack steps go on for ever: this many in a row that change E only
// within the slack and do not lower the smallest ‖∇E‖ so far end the solve
// (line_search_failed, at the floor).
constexpr int kMaxRoundOffStall = 50;
// 8 n² bytes for the dense inverse: 200 MB at this size.
constexpr Eigen::Index kMaxDenseUnknowns = 5000;

// The last `memory` pairs, oldest first, and H₀'s scale γ.
class LimitedMemory : public InverseHessianApproximation {
 protected:
  struct Pair {
    VectorXd s, y;
    double ys;
  };
  LimitedMemory(int memory, InitialScaling scaling) : memory_(memory), scaling_(scaling) {}

  // Stores the pair (my = M⁻¹ y); returns true when the oldest was dropped to make room.
  bool store(const VectorXd& s, const VectorXd& y, double ys, const VectorXd& my) {
    pairs_.push_back({s, y, ys});
    if (scaling_ == InitialScaling::kLatestPair || !scaled_) gamma_ = ys / y.dot(my);
    scaled_ = true;
    if (static_cast<int>(pairs_.size()) <= memory_) return false;
    pairs_.pop_front();
    return true;
  }

  void set_preconditioner(Preconditioner preconditioner) override {
    preconditioner_ = std::move(preconditioner);
    if (scaled_ && scaling_ == InitialScaling::kLatestPair)
      gamma_ = pairs_.back().ys / pairs_.back().y.dot(precondition(pairs_.back().y));
  }

  // M⁻¹ v.
  VectorXd precondition(const VectorXd& v) const {
    if (!preconditioner_) return v;
    VectorXd z;
    preconditioner_(v, z);
    return z;
  }

  const int memory_;
  const InitialScaling scaling_;
  std::deque<Pair> pairs_;
  double gamma_ = 1.0;
  bool scaled_ = false;
  Preconditioner preconditioner_;
};

class Lbfgs final : public LimitedMemory {
 public:
  explicit Lbfgs(int memory) : LimitedMemory(memory, InitialScaling::kLatestPair) {}

  // The two-loop recursion (N&W Alg. 7.4).
  VectorXd apply(const VectorXd& v) const override {
    VectorXd q = v;
    std::vector<double> alpha(pairs_.size());
    for (std::size_t i = pairs_.size(); i-- > 0;) {
      alpha[i] = pairs_[i].s.dot(q) / pairs_[i].ys;
      q -= alpha[i] * pairs_[i].y;
    }
    q = gamma_ * precondition(q);
    for (std::size_t i = 0; i < pairs_.size(); ++i)
      q += (alpha[i] - pairs_[i].y.dot(q) / pairs_[i].ys) * pairs_[i].s;
    return q;
  }

 private:
  void add_pair(const VectorXd& s, const VectorXd& y, double ys) override { store(s, y, ys, precondition(y)); }
};

class LimitedDfp final : public LimitedMemory {
 public:
  LimitedDfp(int memory, InitialScaling scaling) : LimitedMemory(memory, scaling) {}

  VectorXd apply(const VectorXd& v) const override {
    const Eigen::Index k = static_cast<Eigen::Index>(pairs_.size());
    if (k == 0) return precondition(v);
    Eigen::MatrixXd middle(2 * k, 2 * k);
    const Eigen::MatrixXd lower = yts_.triangularView<Eigen::StrictlyLower>();
    middle << gamma_ * ytz_, lower, lower.transpose(), -Eigen::MatrixXd(yts_.diagonal().asDiagonal());
    VectorXd projections(2 * k);
    for (Eigen::Index i = 0; i < k; ++i) {
      projections[i] = gamma_ * z_[static_cast<std::size_t>(i)].dot(v);
      projections[k + i] = pairs_[i].s.dot(v);
    }
    const VectorXd p = middle.partialPivLu().solve(projections);
    VectorXd hv = gamma_ * precondition(v);
    for (Eigen::Index i = 0; i < k; ++i) hv -= gamma_ * p[i] * z_[static_cast<std::size_t>(i)] + p[k + i] * pairs_[i].s;
    return hv;
  }

  void set_preconditioner(Preconditioner preconditioner) override {
    LimitedMemory::set_preconditioner(std::move(preconditioner));
    for (std::size_t i = 0; i < pairs_.size(); ++i) z_[i] = precondition(pairs_[i].y);
    for (std::size_t i = 0; i < pairs_.size(); ++i)
      for (std::size_t j = 0; j < pairs_.size(); ++j)
        ytz_(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = pairs_[i].y.dot(z_[j]);
  }

 private:
  void add_pair(const VectorXd& s, const VectorXd& y, double ys) override {
    VectorXd z = precondition(y);
    if (store(s, y, ys, z)) {  // drop the oldest row and column
      const Eigen::Index kept = ytz_.rows() - 1;
      ytz_ = ytz_.bottomRightCorner(kept, kept).eval();
      yts_ = yts_.bottomRightCorner(kept, kept).eval();
      z_.pop_front();
    }
    z_.push_back(std::move(z));
    const Eigen::Index k = static_cast<Eigen::Index>(pairs_.size()), last = k - 1;
    ytz_.conservativeResize(k, k);
    yts_.conservativeResize(k, k);
    for (Eigen::Index i = 0; i < k; ++i) {
      ytz_(i, last) = ytz_(last, i) = pairs_[i].y.dot(z_.back());  // M symmetric: y_iᵀ M⁻¹ y = yᵀ M⁻¹ y_i
      yts_(i, last) = pairs_[i].y.dot(s);
      yts_(last, i) = y.dot(pairs_[i].s);
    }
  }

  std::deque<VectorXd> z_;      // M⁻¹ y_i
  Eigen::MatrixXd ytz_, yts_;  // YᵀM⁻¹Y and YᵀS
};

class DenseDfp final : public InverseHessianApproximation {
 public:
  explicit DenseDfp(Eigen::Index unknowns) : h_(Eigen::MatrixXd::Identity(unknowns, unknowns)) {}
  VectorXd apply(const VectorXd& v) const override { return h_ * v; }
  void set_preconditioner(Preconditioner) override {
    throw InputError("dfp: the dense inverse takes no preconditioner; use the limited-memory form");
  }

 private:
  void add_pair(const VectorXd& s, const VectorXd& y, double ys) override {
    if (!scaled_) h_ *= ys / y.squaredNorm();  // N&W eq. 6.20
    scaled_ = true;
    const VectorXd hy = h_ * y;
    h_.noalias() -= hy * (hy.transpose() / y.dot(hy));
    h_.noalias() += s * (s.transpose() / ys);
  }

  Eigen::MatrixXd h_;
  bool scaled_ = false;
};

}  // namespace

bool InverseHessianApproximation::update(const VectorXd& s, const VectorXd& y) {
  const double ys = y.dot(s);
  if (!(ys > 0)) {
    ++skipped_;
    return false;
  }
  add_pair(s, y, ys);
  return true;
}

std::unique_ptr<InverseHessianApproximation> make_lbfgs(int memory) { return std::make_unique<Lbfgs>(memory); }

std::unique_ptr<InverseHessianApproximation> make_limited_dfp(int memory, InitialScaling scaling) {
  return std::make_unique<LimitedDfp>(memory, scaling);
}

std::unique_ptr<InverseHessianApproximation> make_dense_dfp(Eigen::Index unknowns) {
  return std::make_unique<DenseDfp>(unknowns);
}

int default_memory() { return kDefaultMemory; }

QuasiNewtonResult minimize_quasi_newton(const Objective& objective, InverseHessianApproximation& inverse_hessian,
                                        const QuasiNewtonControl& control, VectorXd& x) {
  VectorXd grad;
  QuasiNewtonResult result;
  result.value = objective.value_and_gradient(x, grad);
  if (!std::isfinite(result.value)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  result.gradient_norm = grad.norm();
  auto finish = [&](Status status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    return result;
  };
  if (!control.record(0, result.value, result.gradient_norm, 0.0))
    return finish(Status::kInterrupted, "interrupted at the start");

  VectorXd trial, trial_grad;  // the last point where the line search took a gradient
  double smallest_gradient_norm = result.gradient_norm;
  int round_off_stall = 0;
  for (int iteration = 1;; ++iteration) {
    if (result.gradient_norm <= control.tolerance)
      return finish(Status::kConverged, "gradient norm " + format(result.gradient_norm) + " <= tolerance " +
                                            format(control.tolerance));
    if (iteration > control.max_iterations)
      return finish(Status::kMaxIterations, "stopped after " + std::to_string(control.max_iterations) +
                                                " iterations with gradient norm " + format(result.gradient_norm));

    if (control.precondition && (iteration - 1) % control.precondition_every == 0) {
      const std::string failure = control.precondition(x, inverse_hessian);
      if (!failure.empty()) return finish(Status::kError, failure);
    }
    const VectorXd direction = -inverse_hessian.apply(grad);
    const LineFunction phi = [&](double t, double* slope) {
      const VectorXd point = x + t * direction;
      if (objective.step_allowed && !objective.step_allowed(x, point)) return std::numeric_limits<double>::infinity();
      if (!slope) return objective.value(point);
      trial = point;
      const double value = objective.value_and_gradient(trial, trial_grad);
      *slope = trial_grad.dot(direction);
      return value;
    };
    // Before the first pair H = I: a first trial step of unit length; then
    // (and with a preconditioner from the start) the quasi-Newton step t = 1.
    const double initial_step = iteration == 1 && !control.precondition ? 1.0 / result.gradient_norm : 1.0;
    LineSearchOptions line_search = control.line_search;
    line_search.min_step = std::numeric_limits<double>::epsilon() * x.lpNorm<Eigen::Infinity>() /
                           direction.lpNorm<Eigen::Infinity>();
    const LineSearchResult search =
        strong_wolfe_line_search(phi, result.value, grad.dot(direction), initial_step, line_search);
    if (!step_taken(search.status))
      return finish(Status::kLineSearchFailed, "line search failed in iteration " + std::to_string(iteration) +
                                                   ": " + search.reason + "; gradient norm " +
                                                   format(result.gradient_norm) + " (tolerance " +
                                                   format(control.tolerance) + ")");
    if (control.on_step) control.on_step(x, direction, search.step);
    result.barrier_steps += search.status == LineSearchStatus::kAtBarrier;
    // The accepted point is the last one whose gradient the search took.
    inverse_hessian.update(trial - x, trial_grad - grad);
    const bool energy_unresolved =
        std::abs(search.value - result.value) <= control.line_search.energy_slack * std::abs(result.value);
    x = trial;
    grad = trial_grad;
    result.value = search.value;
    result.gradient_norm = grad.norm();
    result.iterations = iteration;
    if (!control.record(iteration, result.value, result.gradient_norm, search.step))
      return finish(Status::kInterrupted, "interrupted after iteration " + std::to_string(iteration));
    round_off_stall = energy_unresolved && result.gradient_norm >= smallest_gradient_norm ? round_off_stall + 1 : 0;
    smallest_gradient_norm = std::min(smallest_gradient_norm, result.gradient_norm);
    if (round_off_stall >= kMaxRoundOffStall && result.gradient_norm > control.tolerance)
      return finish(Status::kLineSearchFailed,
                    "line search failed in iteration " + std::to_string(iteration) + ": E is at its round-off and " +
                        std::to_string(kMaxRoundOffStall) +
                        " steps in a row did not lower the gradient norm " +
                        format(smallest_gradient_norm) + " (the round-off floor; tolerance " +
                        format(control.tolerance) + ")");
  }
}

namespace {

void minimize_with(SolveMonitor& monitor, const SolverOptions& options, VectorXd& x,
                   InverseHessianApproximation& inverse_hessian) {
  const Objective objective{[&](const VectorXd& p) { return monitor.energy(p); },
                            [&](const VectorXd& p, VectorXd& g) { return monitor.gradient(p, g); },
                            [&](const VectorXd& from, const VectorXd& to) { return !monitor.flips_a_face(from, to); }};
  QuasiNewtonControl control;
  control.tolerance = monitor.tolerance();
  control.max_iterations = options.max_iterations;
  control.line_search.c1 = options.wolfe_c1;
  control.line_search.c2 = options.wolfe_c2;
  control.line_search.energy_slack = kEnergySlack;
  std::optional<ShellPreconditioner> preconditioner;
  Eigen::SparseMatrix<double> hessian;
  if (options.precondition_every > 0) {
    control.precondition_every = options.precondition_every;
    control.precondition = [&](const VectorXd& at, InverseHessianApproximation& approximation) -> std::string {
      VectorXd gradient;
      monitor.projected_hessian(at, hessian, gradient);
      if (!preconditioner) preconditioner.emplace(PreconditionerKind::kTimeCoupled, hessian, monitor.path());
      const int threads = monitor.path().threads();
      if (!monitor.linear_algebra(
              [&] { return preconditioner->update(hessian, at, threads, monitor.summary().factorizations); }))
        return "a shell block of the projected Hessian could not be made positive definite (the preconditioner)";
      approximation.set_preconditioner([&, threads](const VectorXd& r, VectorXd& z) {
        monitor.linear_algebra([&] { preconditioner->apply(r, z, threads); });
      });
      return "";
    };
  }
  control.record = [&](int iteration, double value, double gradient_norm, double step) {
    monitor.summary().skipped_updates = inverse_hessian.skipped_updates();
    return monitor.record(iteration, x, value, gradient_norm, step);
  };
  QuasiNewtonResult result = minimize_quasi_newton(objective, inverse_hessian, control, x);
  monitor.summary().skipped_updates = inverse_hessian.skipped_updates();
  monitor.summary().barrier_steps = result.barrier_steps;
  // Steps that ended against E = +∞ are the plain form's failure on crumpling shells (docs/stability.md).
  if (result.status == Status::kLineSearchFailed && result.barrier_steps > 0 && !control.precondition)
    result.message += "; " + std::to_string(result.barrier_steps) +
                      " steps ended against E = +inf (a fold, a flip or a collapsed triangle): try --precondition-every 10";
  monitor.finish(result.status, result.message, result.value, result.gradient_norm);
}

int memory(const SolverOptions& options) { return options.memory > 0 ? options.memory : kDefaultMemory; }

}  // namespace

void minimize_dfp(SolveMonitor& monitor, const SolverOptions& options, VectorXd& x) {
  if (options.dense_inverse && x.size() > kMaxDenseUnknowns)
    throw InputError("dfp: " + std::to_string(x.size()) + " unknowns are too many for the dense inverse (at most " +
                     std::to_string(kMaxDenseUnknowns) + "); use the limited-memory form");
  const auto inverse_hessian = options.dense_inverse ? make_dense_dfp(x.size())
                                                     : make_limited_dfp(memory(options), InitialScaling::kLatestPair);
  minimize_with(monitor, options, x, *inverse_hessian);
}

void minimize_lbfgs(SolveMonitor& monitor, const SolverOptions& options, VectorXd& x) {
  minimize_with(monitor, options, x, *make_lbfgs(memory(options)));
}

}  // namespace shellnewton::detail
