#include "solvers/second_order_check.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <random>
#include <shellnewton/errors.h>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "linalg/sparse_ldlt.h"
#include "solvers/rigid_modes.h"

namespace shellnewton::detail {
namespace {

constexpr int kLanczosIterations = 200;     // at most (memory: this many vectors of the unknowns)
constexpr double kLanczosTolerance = 1e-8;  // relative residual of the lowest Ritz pair

// The gauge: the coordinates kept, numbered anew (-1: dropped), and how many were dropped.
struct Gauge {
  std::vector<int> kept;
  int dropped = 0;
};

Gauge rigid_mode_gauge(const std::vector<Eigen::MatrixXd>& bases, Eigen::Index unknowns) {
  Gauge gauge;
  gauge.kept.assign(static_cast<std::size_t>(unknowns), 0);
  Eigen::Index offset = 0;
  for (const Eigen::MatrixXd& basis : bases) {
    if (basis.cols() > 0) {
      const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(basis.transpose());
      for (Eigen::Index i = 0; i < qr.rank(); ++i, ++gauge.dropped)
        gauge.kept[static_cast<std::size_t>(offset + qr.colsPermutation().indices()[i])] = -1;
    }
    offset += basis.rows();
  }
  int next = 0;
  for (int& index : gauge.kept)
    if (index == 0) index = next++;
  return gauge;
}

// The upper triangle of H restricted to the gauge's kept coordinates. The
// renumbering keeps their order, so the columns are filtered straight into
// compressed storage: a triplet list (16 bytes an entry) and the copy that
// setFromTriplets makes would take more than twice the Hessian's bytes.
Eigen::SparseMatrix<double> restricted(const Eigen::SparseMatrix<double>& upper, const Gauge& gauge) {
  const Eigen::Index size = upper.cols() - gauge.dropped;
  Eigen::SparseMatrix<double> result(size, size);
  result.reserve(upper.nonZeros());
  for (Eigen::Index j = 0; j < upper.outerSize(); ++j) {
    const int column = gauge.kept[static_cast<std::size_t>(j)];
    if (column < 0) continue;
    result.startVec(column);
    for (Eigen::SparseMatrix<double>::InnerIterator it(upper, j); it; ++it)
      if (const int row = gauge.kept[static_cast<std::size_t>(it.row())]; row >= 0) result.insertBack(row, column) = it.value();
  }
  result.finalize();
  return result;
}

// Orthonormal bases of the rigid modes, per shell (columns over its block).
std::vector<Eigen::MatrixXd> orthonormal(const std::vector<Eigen::MatrixXd>& bases) {
  std::vector<Eigen::MatrixXd> result;
  for (const Eigen::MatrixXd& basis : bases) {
    if (basis.cols() == 0) {
      result.emplace_back(basis.rows(), 0);
      continue;
    }
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(basis);
    result.push_back(Eigen::MatrixXd(qr.householderQ()).leftCols(qr.rank()));
  }
  return result;
}

}  // namespace

Eigenpair lowest_eigenpair(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& multiply,
                           const std::function<void(Eigen::VectorXd&)>& project, Eigen::Index size,
                           int max_iterations, double tolerance) {
  const int steps = static_cast<int>(std::min<Eigen::Index>(max_iterations, size));
  Eigen::MatrixXd basis(size, steps);
  std::vector<double> alpha, beta;
  std::mt19937 generator(12345);
  std::normal_distribution<double> normal;
  Eigen::VectorXd q(size), w;
  for (Eigen::Index i = 0; i < size; ++i) q[i] = normal(generator);
  project(q);
  Eigenpair pair;
  if (q.norm() == 0) return pair;
  q /= q.norm();
  Eigen::VectorXd ritz;
  for (int j = 0; j < steps; ++j) {
    basis.col(j) = q;
    multiply(q, w);
    alpha.push_back(q.dot(w));
    for (int pass = 0; pass < 2; ++pass) {  // full reorthogonalisation, twice is enough
      w -= basis.leftCols(j + 1) * (basis.leftCols(j + 1).transpose() * w);
      project(w);
    }
    const double next = w.norm();
    pair.iterations = j + 1;
    // The lowest Ritz pair of the tridiagonal T_{j+1}.
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> tridiagonal;
    tridiagonal.computeFromTridiagonal(Eigen::Map<Eigen::VectorXd>(alpha.data(), j + 1),
                                       Eigen::Map<Eigen::VectorXd>(beta.data(), j), Eigen::ComputeEigenvectors);
    pair.value = tridiagonal.eigenvalues()[0];
    ritz = tridiagonal.eigenvectors().col(0);
    pair.residual = next * std::abs(ritz[j]);
    const double scale = tridiagonal.eigenvalues().cwiseAbs().maxCoeff();
    if (pair.residual <= tolerance * scale || next <= 1e-14 * scale || j + 1 == steps) break;
    beta.push_back(next);
    q = w / next;
  }
  pair.vector = basis.leftCols(pair.iterations) * ritz;
  pair.vector /= pair.vector.norm();
  return pair;
}

SecondOrderCheck check_second_order(SolveMonitor& monitor, const Eigen::VectorXd& x) {
  struct Timed {  // however the check ends
    SolveMonitor& monitor;
    std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
    ~Timed() {
      monitor.summary().timings.second_order_check +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    }
  } timed{monitor};
  SecondOrderCheck check;
  if (x.size() == 0) {
    check.minimum = true;
    check.negative_eigenvalues = 0;
    check.description = "no unknowns";
    return check;
  }
  PathEnergy& path = monitor.path();
  const std::vector<Eigen::MatrixXd> bases = rigid_mode_bases(path, x);
  Eigen::SparseMatrix<double> hessian;
  Eigen::VectorXd grad;
  path.hessian(x, hessian, &grad);  // not in the backend's counts: timings.second_order_check has it
  const Gauge gauge = rigid_mode_gauge(bases, x.size());
  check.rigid_modes = gauge.dropped;
  // Without rigid modes the matrix is the path Hessian itself, whose analysis
  // a backend may have left in the monitor's path factor.
  check.shift = resolved_eigenvalue(hessian);
  Eigen::SparseMatrix<double> restricted_hessian;
  if (gauge.dropped > 0) restricted_hessian = restricted(hessian, gauge);
  const Eigen::SparseMatrix<double>& gauged = gauge.dropped > 0 ? restricted_hessian : hessian;
  const std::string matrix = "H + " + format(check.shift) + " I over the free unknowns less " +
                             std::to_string(check.rigid_modes) + " rigid modes";
  if (gauged.cols() == 0) {
    check.minimum = true;
  } else {
    // The gauged matrix has another pattern: its own factor, and the path
    // factor's memory freed meanwhile.
    SparseCholesky gauged_cholesky;
    if (gauge.dropped > 0) monitor.release_path_cholesky();
    SparseCholesky& cholesky = gauge.dropped > 0 ? gauged_cholesky : monitor.path_cholesky();
    std::string does_not_fit;
    try {
      if (!cholesky.analysed()) cholesky.analyze(gauged);
      does_not_fit = cholesky.factor_does_not_fit(monitor.options().factor_memory_limit);
    } catch (const InputError& too_large) {  // past CHOLMOD's 32-bit indices, or out of memory
      does_not_fit = too_large.what();
    }
    if (!does_not_fit.empty()) {
      check.checked = false;
      check.description = "not checked for a minimum: " + does_not_fit;
      return check;
    }
    check.minimum = cholesky.factorize(gauged, check.shift);
  }
  if (check.minimum) {
    check.negative_eigenvalues = 0;
    check.description = "a verified minimum: " + matrix + " is positive definite";
  } else {
    std::string index = "its inertia is unknown (a zero pivot in its LDL^T)";
    SparseLdlt ldlt;
    ldlt.analyze(gauged);
    if (ldlt.factorize(gauged, check.shift)) {
      check.negative_eigenvalues = ldlt.negative_pivots();
      index = "index " + std::to_string(check.negative_eigenvalues) + " (negative pivots of its LDL^T)";
    }
    // Lanczos on P H P over all free unknowns (P removes each shell's modes).
    const std::vector<Eigen::MatrixXd> modes = orthonormal(bases);
    const Eigen::Index block = x.size() / std::max<Eigen::Index>(1, static_cast<Eigen::Index>(bases.size()));
    const auto project = [&](Eigen::VectorXd& v) {
      for (std::size_t s = 0; s < modes.size(); ++s) {
        auto segment = v.segment(static_cast<Eigen::Index>(s) * block, block);
        if (modes[s].cols() > 0) segment -= modes[s] * (modes[s].transpose() * segment);
      }
    };
    const auto multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
      out.noalias() = hessian.selfadjointView<Eigen::Upper>() * in;
    };
    const Eigenpair lowest = lowest_eigenpair(multiply, project, x.size(), kLanczosIterations, kLanczosTolerance);
    check.lowest_eigenvalue = lowest.value;
    check.lanczos_residual = lowest.residual;
    check.direction = lowest.vector;
    if (check.negative_eigenvalues == 0) {  // Cholesky's failure was round-off at the edge of definiteness
      check.minimum = true;
      check.description = "a verified minimum: " + matrix + " has no negative pivot in its LDL^T";
    } else
    check.description = "not a minimum: " + matrix + " is not positive definite; " + index +
                        "; most negative eigenvalue " + format(lowest.value) + " (Lanczos, " +
                        std::to_string(lowest.iterations) + " iterations, residual " + format(lowest.residual) + ")";
  }
  return check;
}

}  // namespace shellnewton::detail
