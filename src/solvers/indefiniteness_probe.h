#pragma once
// Evidence, short of a factorisation, that the path Hessian is indefinite:
// CG on H d = −∇E, preconditioned with the shell blocks' factors coupled in
// time (shell_preconditioner.h, as in newton-cg), meets a direction with
// dᵀHd <= 0, or a shell block (a principal submatrix) cannot be made
// positive definite. Either proves that H is not positive definite; CG that
// converges, or stops at its iteration limit, proves nothing. ipopt uses it
// to keep indefinite exact Hessians away from Ipopt's inertia correction.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "solvers/monitor.h"
#include "solvers/shell_preconditioner.h"

namespace shellnewton::detail {

class IndefinitenessProbe {
 public:
  /// CG stops at this relative residual, or after kMaxIterations.
  static constexpr double kTolerance = 1e-3;
  static constexpr int kMaxIterations = 15;

  /// `upper_pattern`: the path Hessian's; `rigid_modes`: the shells are free
  /// (no fixed vertices) and CG runs in the complement of their rigid
  /// motions.
  IndefinitenessProbe(const Eigen::SparseMatrix<double>& upper_pattern, int shells, bool rigid_modes, int threads);
  /// For `path` (which must outlive the probe): CG runs in the complement of
  /// the rigid modes its fixed vertices leave (rigid_modes.h), however many.
  IndefinitenessProbe(const PathEnergy& path, int threads);

  /// Whether `upper` (the Hessian at x, in the pattern, with gradient ∇E) is
  /// shown to be indefinite. The CG iterations are added to the monitor's
  /// krylov_iterations, the time to its linear algebra; the shell block
  /// factorisations are not counted.
  bool indefinite(SolveMonitor& monitor, const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x,
                  const Eigen::VectorXd& gradient);

 private:
  SymmetricProduct product_;
  ShellPreconditioner preconditioner_;
  int threads_;
};

}  // namespace shellnewton::detail
