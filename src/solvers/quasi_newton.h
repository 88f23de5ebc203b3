#pragma once
// Quasi-Newton minimisation, the reference methods dfp and lbfgs: one driver
// (strong Wolfe line search, stopping, recording) and three approximations
// H ≈ (∇²E)⁻¹ that differ only in how they turn pairs (s, y) into a direction.
// The driver works on any smooth function (Objective), so the tests can run
// it on synthetic functions; the backends wrap the SolveMonitor around it.
//
// Rigid motions need nothing special here: ∇E is orthogonal to the rigid
// motions of the interior shells, H is built from steps and gradient changes
// that have no rigid component to first order, so the iterates do not drift
// along the near-null space and the Hessian's singularity never enters.

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <shellnewton/solver.h>
#include <string>

#include "solvers/line_search.h"

namespace shellnewton::detail {

/// z = M⁻¹ r for a symmetric positive definite M ≈ ∇²E.
using Preconditioner = std::function<void(const Eigen::VectorXd& r, Eigen::VectorXd& z)>;

/// An approximation H of the inverse Hessian built from the pairs
/// (s, y) = (x₊ − x, ∇E₊ − ∇E) of the accepted steps, from H₀ = γ M⁻¹
/// (M = I unless a preconditioner is set). H = M⁻¹ before the first pair.
class InverseHessianApproximation {
 public:
  virtual ~InverseHessianApproximation() = default;
  /// H v.
  virtual Eigen::VectorXd apply(const Eigen::VectorXd& v) const = 0;
  /// Sets (or replaces) M; the pairs are kept. Only the limited-memory forms
  /// take one (N&W §7.2: H₀ need not be a multiple of I).
  virtual void set_preconditioner(Preconditioner preconditioner) = 0;
  /// Adds a pair, or skips it (returns false, counted) when yᵀs <= 0: that
  /// pair would make H indefinite.
  bool update(const Eigen::VectorXd& s, const Eigen::VectorXd& y);
  long skipped_updates() const { return skipped_; }

 protected:
  virtual void add_pair(const Eigen::VectorXd& s, const Eigen::VectorXd& y, double ys) = 0;

 private:
  long skipped_ = 0;
};

/// H₀ = γ I with γ = sᵀy / yᵀy of the latest pair (the usual choice for
/// limited memory, N&W eq. 7.20) or of the first pair, kept (N&W eq. 6.20,
/// the dense DFP's choice).
enum class InitialScaling { kLatestPair, kFirstPair };

/// L-BFGS: the two-loop recursion over the last `memory` pairs, O(m n), scaled as kLatestPair.
std::unique_ptr<InverseHessianApproximation> make_lbfgs(int memory);
/// Limited-memory DFP over the last `memory` pairs in compact form, O(m n + m³).
std::unique_ptr<InverseHessianApproximation> make_limited_dfp(int memory, InitialScaling scaling);
/// DFP with the dense n×n inverse, O(n²) (small problems); scaled as kFirstPair.
std::unique_ptr<InverseHessianApproximation> make_dense_dfp(Eigen::Index unknowns);

/// A function to minimise: value(x) (+∞ outside the domain) and value_and_gradient(x, g).
struct Objective {
  std::function<double(const Eigen::VectorXd&)> value;
  std::function<double(const Eigen::VectorXd&, Eigen::VectorXd&)> value_and_gradient;
  /// Whether a step from the first point to the second may be taken (unset:
  /// every step); a line search sees E = +∞ at a trial point it forbids.
  std::function<bool(const Eigen::VectorXd&, const Eigen::VectorXd&)> step_allowed;
};

struct QuasiNewtonControl {
  double tolerance = 0.0;  ///< converged iff ‖∇E‖ <= tolerance
  int max_iterations = 0;
  LineSearchOptions line_search;
  /// Optional: sets the approximation's preconditioner from the iterate x,
  /// before the first iteration and then every `precondition_every`
  /// iterations; returns "" or why it could not (the solve then ends with
  /// kError). With it the first trial step is the Newton-like −M⁻¹∇E, without
  /// it a step of unit length.
  std::function<std::string(const Eigen::VectorXd& x, InverseHessianApproximation& inverse_hessian)> precondition;
  int precondition_every = 0;
  /// Called at the start (iteration 0) and after every iteration; false stops.
  std::function<bool(int iteration, double value, double gradient_norm, double step)> record;
  /// Optional: called with (x, d, t) for every accepted step x → x + t d.
  std::function<void(const Eigen::VectorXd& x, const Eigen::VectorXd& d, double t)> on_step;
};

struct QuasiNewtonResult {
  Status status = Status::kError;
  std::string message;
  double value = 0.0, gradient_norm = 0.0;
  int iterations = 0;
  int barrier_steps = 0;  ///< steps taken at a barrier (LineSearchStatus::kAtBarrier)
};

/// Minimises from x (left at the last accepted iterate). Throws InputError
/// when the start has value +∞.
QuasiNewtonResult minimize_quasi_newton(const Objective& objective, InverseHessianApproximation& inverse_hessian,
                                        const QuasiNewtonControl& control, Eigen::VectorXd& x);

/// The memory m used when SolverOptions::memory is 0 (chosen by measurement, see quasi_newton.cpp).
int default_memory();

}  // namespace shellnewton::detail
