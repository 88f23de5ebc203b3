#include "solvers/indefiniteness_probe.h"

#include <limits>

#include "solvers/steihaug_cg.h"

namespace shellnewton::detail {

IndefinitenessProbe::IndefinitenessProbe(const Eigen::SparseMatrix<double>& upper_pattern, int shells,
                                         bool rigid_modes, int threads)
    : product_(upper_pattern),
      preconditioner_(PreconditionerKind::kTimeCoupled, upper_pattern, shells, rigid_modes),
      threads_(threads) {}

IndefinitenessProbe::IndefinitenessProbe(const PathEnergy& path, int threads)
    : product_(path.hessian_pattern()), preconditioner_(PreconditionerKind::kTimeCoupled, path.hessian_pattern(), path), threads_(threads) {}

bool IndefinitenessProbe::indefinite(SolveMonitor& monitor, const Eigen::SparseMatrix<double>& upper,
                                     const Eigen::VectorXd& x, const Eigen::VectorXd& gradient) {
  long block_factorizations = 0;
  bool blocks_definite = true;
  const TrustRegionStep cg = monitor.linear_algebra([&] {
    product_.set_values(upper);
    blocks_definite = preconditioner_.update(upper, x, threads_, block_factorizations);
    if (!blocks_definite) return TrustRegionStep{};
    const LinearMap multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
      product_.apply(in, out, threads_);
    };
    const LinearMap precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
      preconditioner_.apply(in, out, threads_);
    };
    return steihaug_cg(multiply, precondition, gradient, std::numeric_limits<double>::infinity(), kTolerance,
                       kMaxIterations);
  });
  monitor.summary().krylov_iterations += cg.iterations;
  return !blocks_definite || cg.stop == CgStop::kNegativeCurvature;
}

}  // namespace shellnewton::detail
