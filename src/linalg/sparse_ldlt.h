#pragma once
// Sparse symmetric-indefinite LDLᵀ factorisation with pivoting (MUMPS,
// sequential, multifrontal, SYM = 2) of a symmetric matrix given by its
// upper triangle, interface as SparseCholesky: the ordering and symbolic
// analysis once per sparsity pattern, then numeric factorisations of
// A + shift·I and solves. Also gives the inertia (negative pivots).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

namespace shellnewton::detail {

/// MUMPS' fill-reducing orderings (ICNTL(7)) in Debian's sequential build
/// (no METIS). PORD is the default by measurement on the finger Hessian
/// (bench_ldlt, 1 thread): 46 GFlop and 2.1 CPU s a factorisation; AMF 62
/// and 2.6, SCOTCH 68 and 2.9, AMD and QAMD 86 GFlop. Below 1000 unknowns
/// kPord orders by AMD (PORD can end the process on small dense patterns).
enum class LdltOrdering { kAmd = 0, kAmf = 2, kScotch = 3, kPord = 4, kQamd = 6, kAutomatic = 7 };

class SparseLdlt {
 public:
  explicit SparseLdlt(LdltOrdering ordering = LdltOrdering::kPord);
  ~SparseLdlt();
  SparseLdlt(const SparseLdlt&) = delete;
  SparseLdlt& operator=(const SparseLdlt&) = delete;

  /// Symbolic analysis of `upper`'s pattern (diagonal entries need not be
  /// stored). Throws InternalError when MUMPS fails.
  void analyze(const Eigen::SparseMatrix<double>& upper);
  /// Numeric factorisation of upper + shift·I in the analysed pattern.
  /// Returns false when that matrix is singular (a zero pivot); throws
  /// InternalError (one-line message with MUMPS' INFOG(1), INFOG(2)) on any
  /// other failure, after retrying with more workspace when it was too small.
  bool factorize(const Eigen::SparseMatrix<double>& upper, double shift);
  /// x = (A + shift·I)⁻¹ b with the last successful factorisation.
  Eigen::VectorXd solve(const Eigen::VectorXd& b);

  /// Negative pivots (= negative eigenvalues) of the last factorisation.
  int negative_pivots() const;
  double factor_nonzeros() const;  ///< entries of the factors (INFOG(29))
  double flop_count() const;       ///< of the last factorisation (RINFOG(3))
  int delayed_pivots() const;      ///< of the last factorisation, by pivoting (INFOG(13))

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shellnewton::detail
