#pragma once
// Sparse Cholesky factorisation of a symmetric matrix given by its upper
// triangle, with CHOLMOD (supernodal). The fill-reducing ordering and the
// symbolic analysis are computed once per sparsity pattern and reused by
// every numeric factorisation.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

namespace shellnewton::detail {

class SparseCholesky {
 public:
  SparseCholesky();
  ~SparseCholesky();
  SparseCholesky(const SparseCholesky&) = delete;
  SparseCholesky& operator=(const SparseCholesky&) = delete;

  /// Symbolic analysis of `upper`'s pattern (ordering, elimination tree, supernodes).
  void analyze(const Eigen::SparseMatrix<double>& upper);
  /// Numeric factorisation of upper + shift·I in the analysed pattern.
  /// Returns false when that matrix is not positive definite.
  bool factorize(const Eigen::SparseMatrix<double>& upper, double shift);
  /// x = (A + shift·I)⁻¹ b with the last successful factorisation.
  Eigen::VectorXd solve(const Eigen::VectorXd& b);

  double factor_nonzeros() const;  ///< nnz(L)
  double flop_count() const;       ///< of the last factorisation

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shellnewton::detail
