#include "solvers/second_order_check.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <shellnewton/errors.h>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "linalg/sparse_ldlt.h"
#include "solvers/rigid_modes.h"
#include "solvers/shell_preconditioner.h"

namespace shellnewton::detail {
namespace {

constexpr int kLanczosIterations = 200;     // at most (memory: this many vectors of the unknowns)
constexpr double kLanczosTolerance = 1e-8;  // relative residual of the lowest Ritz pair
// The estimate: at most this many steps (each a product and a preconditioner
// solve), until the lowest Ritz value's residual is below this fraction of it.
constexpr int kEstimateIterations = 300;
constexpr double kEstimateTolerance = 1e-2;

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
    // The thin Q: the full one would be a dense square of the shell's unknowns.
    result.push_back(qr.householderQ() * Eigen::MatrixXd::Identity(basis.rows(), qr.rank()));
  }
  return result;
}

// The lowest Ritz pair of a Lanczos tridiagonal T (diagonal `alpha`, off
// diagonal `beta`, one shorter) whose next off-diagonal entry is `next`:
// its value, its eigenvector of T, the residual next·|last component| and the
// largest |Ritz value| (the scale tolerances are relative to).
struct RitzPair {
  double value = 0.0, residual = 0.0, scale = 0.0;
  Eigen::VectorXd coefficients;
};
RitzPair lowest_ritz_pair(const std::vector<double>& alpha, const std::vector<double>& beta, double next) {
  const auto j = static_cast<Eigen::Index>(alpha.size());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> tridiagonal;
  tridiagonal.computeFromTridiagonal(Eigen::Map<const Eigen::VectorXd>(alpha.data(), j),
                                     Eigen::Map<const Eigen::VectorXd>(beta.data(), j - 1), Eigen::ComputeEigenvectors);
  RitzPair pair;
  pair.value = tridiagonal.eigenvalues()[0];
  pair.coefficients = tridiagonal.eigenvectors().col(0);
  pair.residual = next * std::abs(pair.coefficients[j - 1]);
  pair.scale = tridiagonal.eigenvalues().cwiseAbs().maxCoeff();
  return pair;
}

}  // namespace

Eigenpair lowest_eigenpair(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& multiply,
                           const std::function<void(Eigen::VectorXd&)>& project, Eigen::Index size,
                           int max_iterations, double tolerance, double accept_below) {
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
    const RitzPair lowest = lowest_ritz_pair(alpha, beta, next);
    pair.value = lowest.value;
    pair.residual = lowest.residual;
    ritz = lowest.coefficients;
    const bool converged = pair.residual <= tolerance * lowest.scale && pair.value < accept_below;
    if (converged || next <= 1e-14 * lowest.scale || j + 1 == steps) break;
    beta.push_back(next);
    q = w / next;
  }
  pair.vector = basis.leftCols(pair.iterations) * ritz;
  pair.vector /= pair.vector.norm();
  return pair;
}

PencilEigenpair lowest_pencil_eigenpair(const LinearMap& multiply, const LinearMap& precondition,
                                        const std::function<void(Eigen::VectorXd&)>& project, Eigen::Index size,
                                        int max_iterations, double tolerance) {
  // One pass of the recurrence. With `ritz` (the pencil's T's eigenvector
  // from a first pass) it only sums the Ritz vector Σ ritz_j q_j: no basis
  // is kept, so the vector costs a second pass, made only at a saddle.
  std::vector<double> alpha, beta;
  PencilEigenpair pair;
  const auto run = [&](const Eigen::VectorXd* ritz) {
    std::mt19937 generator(12345);
    std::normal_distribution<double> normal;
    Eigen::VectorXd r(size), z, w, q, p, p_previous = Eigen::VectorXd::Zero(size);
    for (Eigen::Index i = 0; i < size; ++i) r[i] = normal(generator);
    project(r);
    precondition(r, z);
    double norm = std::sqrt(std::max(r.dot(z), 0.0));
    if (!(norm > 0)) return;
    q = z / norm;  // q_j: M-orthonormal; p_j = M q_j
    p = r / norm;
    if (ritz) pair.vector = Eigen::VectorXd::Zero(size);
    const int steps = ritz ? static_cast<int>(ritz->size()) : static_cast<int>(std::min<Eigen::Index>(max_iterations, size));
    for (int j = 0; j < steps; ++j) {
      if (ritz) {
        pair.vector += (*ritz)[j] * q;
        if (j + 1 == steps) return;
      }
      multiply(q, w);
      if (j > 0) w -= beta[static_cast<std::size_t>(j - 1)] * p_previous;
      const double a = q.dot(w);
      w -= a * p;
      project(w);
      precondition(w, z);
      norm = std::sqrt(std::max(w.dot(z), 0.0));
      if (ritz) {
        p_previous = p;
        p = w / norm;
        q = z / norm;
        continue;
      }
      alpha.push_back(a);
      const RitzPair lowest = lowest_ritz_pair(alpha, beta, norm);
      pair.iterations = j + 1;
      pair.value = lowest.value;
      pair.coefficients = lowest.coefficients;
      pair.residual = lowest.residual;
      pair.converged = pair.residual <= tolerance * std::abs(pair.value) || norm <= 1e-14 * lowest.scale;
      if (pair.converged || !(norm > 0)) return;
      beta.push_back(norm);
      p_previous = p;
      p = w / norm;
      q = z / norm;
    }
  };
  run(nullptr);
  if (pair.value < 0) {
    const Eigen::VectorXd ritz = pair.coefficients;
    run(&ritz);
    if (pair.vector.norm() > 0) pair.vector /= pair.vector.norm();
  }
  return pair;
}

namespace {

struct Timed {  // the check's time, however it ends
  SolveMonitor& monitor;
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  ~Timed() {
    monitor.summary().timings.second_order_check +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  }
};

// P: removes each shell's rigid modes (orthonormal bases per shell, shell-major unknowns).
std::function<void(Eigen::VectorXd&)> projection(const std::vector<Eigen::MatrixXd>& modes, Eigen::Index unknowns) {
  const Eigen::Index block = unknowns / std::max<Eigen::Index>(1, static_cast<Eigen::Index>(modes.size()));
  return [&modes, block](Eigen::VectorXd& v) {
    for (std::size_t s = 0; s < modes.size(); ++s) {
      auto segment = v.segment(static_cast<Eigen::Index>(s) * block, block);
      if (modes[s].cols() > 0) segment -= modes[s] * (modes[s].transpose() * segment);
    }
  };
}

// The estimate: the lowest eigenvalue of the pencil (P (H + δI) P, M) on the
// range of P, M newton-cg's preconditioner (the shell blocks' factors coupled
// in time). By Sylvester's law its eigenvalues have the signs of P (H + δI) P's
// there; they cluster about 1, so Lanczos finds the lowest in tens of steps,
// each a product and a preconditioner solve, in a few vectors of memory.
// A Ritz value bounds the lowest eigenvalue from above: a negative one is a
// certain direction of negative curvature, a positive one an estimate.
void estimate(SolveMonitor& monitor, const Eigen::VectorXd& x, const Eigen::SparseMatrix<double>& hessian,
              const std::vector<Eigen::MatrixXd>& bases, std::unique_ptr<ShellPreconditioner> preconditioner,
              SecondOrderCheck& check) {
  PathEnergy& path = monitor.path();
  const int threads = path.threads();
  const std::string matrix = "H + " + format(check.shift) + " I over the free unknowns less " +
                             std::to_string(check.rigid_modes) + " rigid modes";
  // newton-cg's, from its last iterate, or one made here at x. Either projects
  // with the modes of the point it was made at: P on both sides keeps M⁻¹
  // symmetric on the range of P at x. Factors that newton-cg kept over
  // iterates are made anew at x, in their analysis: older ones make Lanczos
  // take several times the steps.
  const bool made_here = !preconditioner;
  if (made_here)
    preconditioner = std::make_unique<ShellPreconditioner>(PreconditionerKind::kTimeCoupled, hessian, path);
  if (made_here || preconditioner->kept() > 0) {
    long factorizations = 0;  // not the backend's: the check's time has them
    if (!preconditioner->update(hessian, x, threads, factorizations)) {
      check.checked = false;
      check.description = "not checked for a minimum: a shell block of " + matrix + " could not be factorised";
      return;
    }
  }
  SymmetricProduct product(hessian);
  product.set_values(hessian);
  const std::vector<Eigen::MatrixXd> modes = orthonormal(bases);
  const auto project = projection(modes, x.size());
  const double shift = check.shift;
  const LinearMap multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    product.apply(in, out, threads);
    out += shift * in;
  };
  Eigen::VectorXd projected;
  const LinearMap precondition = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    projected = in;
    project(projected);
    preconditioner->apply(projected, out, threads);
    project(out);
  };
  const PencilEigenpair lowest =
      lowest_pencil_eigenpair(multiply, precondition, project, x.size(), kEstimateIterations, kEstimateTolerance);
  check.estimated = true;
  const std::string how = " (Lanczos, M newton-cg's preconditioner, " + std::to_string(lowest.iterations) +
                          (lowest.iterations == 1 ? " iteration" : " iterations") + ", residual " +
                          format(lowest.residual) + ")";
  if (lowest.value < 0) {
    check.minimum = false;
    check.negative_eigenvalues = -1;
    check.direction = lowest.vector;
    Eigen::VectorXd image;
    multiply(check.direction, image);
    check.lowest_eigenvalue = check.direction.dot(image) - shift;  // the Rayleigh quotient of H: an upper bound
    check.description = "not a minimum: " + matrix + " has negative curvature: the eigenvalue " +
                        format(lowest.value) + " of M^-1 times it" + how + "; H's Rayleigh quotient there " +
                        format(check.lowest_eigenvalue);
  } else if (lowest.converged && lowest.value - lowest.residual > 0) {
    check.minimum = true;
    check.negative_eigenvalues = 0;
    check.description = "a minimum by estimate: the lowest eigenvalue of M^-1 (" + matrix + ") is " +
                        format(lowest.value) + how;
  } else {
    check.checked = false;
    check.description = "not checked for a minimum: the lowest eigenvalue of M^-1 (" + matrix + ") is not resolved, " +
                        format(lowest.value) + how;
  }
}

}  // namespace

SecondOrderCheck check_second_order(SolveMonitor& monitor, const Eigen::VectorXd& x) {
  const Timed timed{monitor};
  SecondOrderCheck check;
  if (x.size() == 0) {
    check.minimum = true;
    check.negative_eigenvalues = 0;
    check.description = "no unknowns";
    return check;
  }
  PathEnergy& path = monitor.path();
  const std::vector<Eigen::MatrixXd> bases = rigid_mode_bases(path, x);
  Eigen::SparseMatrix<double> hessian;  // newton-cg's storage, if it left it: assembled anew at x unless it is H(x)
  std::unique_ptr<ShellPreconditioner> preconditioner;
  if (!monitor.take_left_for_the_check(hessian, preconditioner, x))
    path.hessian(x, hessian);  // not in the backend's counts: timings.second_order_check has it
  const Gauge gauge = rigid_mode_gauge(bases, x.size());
  check.rigid_modes = gauge.dropped;
  check.shift = resolved_eigenvalue(hessian);
  const SecondOrderMethod method = monitor.options().second_order_method;
  if (method == SecondOrderMethod::kEstimate) {
    estimate(monitor, x, hessian, bases, std::move(preconditioner), check);
    return check;
  }
  // Where newton-cg's shell blocks had to share factors (theirs passed its
  // budget), the path's factor, about 6.5 times theirs on the spheres of
  // docs/stability.md, would not be affordable either: auto does not spend
  // an analysis on finding that out.
  if (method == SecondOrderMethod::kAutomatic && preconditioner && preconditioner->factor_count() > 0 &&
      preconditioner->factor_count() < path.steps() - 1) {
    const int factors = preconditioner->factor_count();
    estimate(monitor, x, hessian, bases, std::move(preconditioner), check);
    check.description += "; not by inertia: newton-cg's " + std::to_string(path.steps() - 1) +
                         " shell blocks shared " + std::to_string(factors) + " factor" + (factors == 1 ? "" : "s") +
                         " within its budget, and the whole path's factor is several times theirs";
    return check;
  }
  // Without rigid modes the matrix is the path Hessian itself, whose analysis
  // a backend may have left in the monitor's path factor.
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
      // Dropped coordinates break the vertices' triples of unknowns.
      if (!cholesky.analysed())
        cholesky.analyze(gauged, gauge.dropped > 0 ? SparseCholesky::Ordering::kAutomatic
                                                   : SparseCholesky::Ordering::kVertexNestedDissection);
      does_not_fit = cholesky.factor_does_not_fit(monitor.options().factor_memory_limit);
    } catch (const InputError& too_large) {  // past CHOLMOD's 32-bit indices, or out of memory
      does_not_fit = too_large.what();
    }
    if (!does_not_fit.empty()) {
      if (method == SecondOrderMethod::kInertia) {
        check.checked = false;
        check.description = "not checked for a minimum: " + does_not_fit;
        return check;
      }
      Eigen::SparseMatrix<double>().swap(restricted_hessian);  // freed (resize keeps the storage)
      monitor.release_path_cholesky();
      estimate(monitor, x, hessian, bases, std::move(preconditioner), check);
      check.description += "; the inertia's factor does not fit: " + does_not_fit;
      return check;
    }
    preconditioner.reset();  // the factor needs the memory
    check.minimum = cholesky.factorize(gauged, check.shift);
  }
  if (check.minimum) {
    check.negative_eigenvalues = 0;
    check.description = "a verified minimum: " + matrix + " is positive definite";
    return check;
  }
  std::string index = "its inertia is unknown (a zero pivot in its LDL^T)";
  SparseLdlt ldlt;
  ldlt.analyze(gauged);
  if (ldlt.factorize(gauged, check.shift)) {
    check.negative_eigenvalues = ldlt.negative_pivots();
    index = "index " + std::to_string(check.negative_eigenvalues) + " (negative pivots of its LDL^T)";
  }
  // Lanczos on P H P over all free unknowns (P removes each shell's modes).
  const std::vector<Eigen::MatrixXd> modes = orthonormal(bases);
  const auto multiply = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) {
    out.noalias() = hessian.selfadjointView<Eigen::Upper>() * in;
  };
  const double accept_below = check.negative_eigenvalues > 0 ? 0.0 : std::numeric_limits<double>::infinity();
  Eigenpair lowest = lowest_eigenpair(multiply, projection(modes, x.size()), x.size(), kLanczosIterations,
                                      kLanczosTolerance, accept_below);
  std::string eigenvalue = "most negative eigenvalue " + format(lowest.value) + " (Lanczos, " +
                           std::to_string(lowest.iterations) + " iterations, residual " + format(lowest.residual) + ")";
  if (check.negative_eigenvalues > 0 && !(lowest.value < 0) && gauge.dropped == 0) {
    // Plain Lanczos resolves the low end of a spectrum spread over decades
    // slowly. On (H + δI)⁻¹, with the LDLᵀ at hand, the negative eigenvalue
    // nearest zero is the extreme one: its vector is the direction.
    const auto solve = [&](const Eigen::VectorXd& in, Eigen::VectorXd& out) { out = ldlt.solve(in); };
    const Eigenpair inverse = lowest_eigenpair(solve, [](Eigen::VectorXd&) {}, x.size(), kLanczosIterations,
                                               kLanczosTolerance, 0.0);
    if (inverse.value < 0) {
      lowest.vector = inverse.vector;
      Eigen::VectorXd product;
      multiply(lowest.vector, product);
      lowest.value = lowest.vector.dot(product);  // its Rayleigh quotient in H
      lowest.residual = (product - lowest.value * lowest.vector).norm();
      eigenvalue = "negative eigenvalue " + format(lowest.value) + ", the nearest zero (Lanczos on (H + " +
                   format(check.shift) + " I)^-1 after " + std::to_string(lowest.iterations) +
                   " plain steps found none below zero: " + std::to_string(inverse.iterations) +
                   " iterations, residual in H " + format(lowest.residual) + ")";
    }
  }
  check.lowest_eigenvalue = lowest.value;
  check.lanczos_residual = lowest.residual;
  check.direction = lowest.vector;
  if (check.negative_eigenvalues == 0) {  // Cholesky's failure was round-off at the edge of definiteness
    check.minimum = true;
    check.description = "a verified minimum: " + matrix + " has no negative pivot in its LDL^T";
  } else {
    check.description = "not a minimum: " + matrix + " is not positive definite; " + index + "; " + eigenvalue;
  }
  return check;
}

}  // namespace shellnewton::detail
