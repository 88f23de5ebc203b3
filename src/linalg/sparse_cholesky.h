#pragma once
// Sparse Cholesky factorisation of a symmetric matrix given by its upper
// triangle, with CHOLMOD (supernodal). The fill-reducing ordering and the
// symbolic analysis are computed once per sparsity pattern and reused by
// every numeric factorisation (and can be shared by factors of matrices with
// the same pattern).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <string>

namespace shellnewton::detail {

class SparseCholesky {
 public:
  SparseCholesky();
  ~SparseCholesky();
  SparseCholesky(const SparseCholesky&) = delete;
  SparseCholesky& operator=(const SparseCholesky&) = delete;

  enum class Ordering {
    kAutomatic,         ///< CHOLMOD's choice: AMD, or METIS if AMD's fill is large
    kNestedDissection,  ///< METIS
    /// METIS on the graph of the unknowns' consecutive triples (a vertex's
    /// coordinates), each triple kept together: a ninth of the edges to
    /// partition for the fill of METIS on the unknowns (docs/backends.md,
    /// "CHOLMOD: the ordering and its OpenMP regions"). kNestedDissection
    /// where n is not a multiple of 3.
    kVertexNestedDissection,
  };
  bool analysed() const;  ///< whether analyze() or analyze_like() has run
  /// Symbolic analysis of `upper`'s pattern (ordering, elimination tree, supernodes).
  void analyze(const Eigen::SparseMatrix<double>& upper, Ordering ordering = Ordering::kAutomatic);
  /// The analysis of `analysed` (same pattern): factors that must be
  /// comparable, like the shell blocks coupled in time, share its ordering.
  void analyze_like(const SparseCholesky& analysed);
  /// Numeric factorisation of upper + shift·I in the analysed pattern.
  /// Returns false when that matrix is not positive definite.
  bool factorize(const Eigen::SparseMatrix<double>& upper, double shift);
  /// x = (A + shift·I)⁻¹ b with the last successful factorisation.
  Eigen::VectorXd solve(const Eigen::VectorXd& b);
  /// The halves of solve(): with P (A + shift·I) Pᵀ = L Lᵀ, lower_solve is
  /// y = L⁻¹ P b and upper_solve is x = Pᵀ L⁻ᵀ y.
  Eigen::VectorXd lower_solve(const Eigen::VectorXd& b);
  Eigen::VectorXd upper_solve(const Eigen::VectorXd& y);
  /// The same for several right-hand sides at once (one pass over the factor).
  Eigen::MatrixXd lower_solve(const Eigen::MatrixXd& b);
  Eigen::MatrixXd upper_solve(const Eigen::MatrixXd& y);

  /// Whether factorize() outside a parallel region runs CHOLMOD's own OpenMP
  /// regions serially (the default; see sparse_cholesky.cpp), for every
  /// factor; false leaves them as CHOLMOD was compiled (bench_cholmod compares).
  static void set_serial_openmp_regions(bool serial);

  double factor_nonzeros() const;  ///< nnz(L)
  /// The bytes the numeric factor takes (values and row indices of its
  /// supernodes, padding included), known from the analysis.
  double factor_bytes() const;
  double flop_count() const;       ///< of the last factorisation
  /// Empty when the analysed factor fits in `limit` bytes (0: this
  /// machine's physical memory), else why not ("the Cholesky factor of the
  /// n by n matrix would take … GB, more than the … GB allowed"): a clear
  /// refusal before the numeric factorisation, not an exhausted machine.
  std::string factor_does_not_fit(double limit = 0.0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shellnewton::detail
