// The MUMPS LDLᵀ wrapper (src/linalg/sparse_ldlt.h): solves symmetric
// indefinite sparse systems to round-off, counts negative eigenvalues
// (inertia) exactly, with and without a shift, and reports a singular matrix.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "linalg/sparse_ldlt.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using detail::LdltOrdering;
using detail::SparseLdlt;
using test_support::kPi;
using test_support::relative_residual;
using test_support::Rng;
using test_support::VectorXd;
using SparseMatrix = Eigen::SparseMatrix<double>;

SparseMatrix upper_of(const SparseMatrix& symmetric) {
  SparseMatrix upper = symmetric.triangularView<Eigen::Upper>();
  upper.makeCompressed();
  return upper;
}

// ‖(A + shift·I) x − b‖∞ / (‖A + shift·I‖∞ ‖x‖∞ + ‖b‖∞): ~ε for a backward-stable solve.
double backward_error(const SparseMatrix& upper, double shift, const VectorXd& x, const VectorXd& b) {
  SparseMatrix full = upper.selfadjointView<Eigen::Upper>();
  for (Eigen::Index j = 0; j < full.rows(); ++j) full.coeffRef(j, j) += shift;
  double norm = 0.0;
  for (Eigen::Index j = 0; j < full.outerSize(); ++j) norm = std::max(norm, full.col(j).cwiseAbs().sum());
  return (full * x - b).lpNorm<Eigen::Infinity>() / (norm * x.lpNorm<Eigen::Infinity>() + b.lpNorm<Eigen::Infinity>());
}

// A random symmetric sparse matrix, ~`per_column` entries a column in
// [−1, 1] and a diagonal of random sign with |a_jj| in [0, 1): indefinite,
// and with small diagonal entries that need pivoting.
SparseMatrix random_symmetric(Rng& rng, int n, int per_column) {
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::uniform_int_distribution<int> row(0, n - 1);
  std::vector<Eigen::Triplet<double>> entries;
  for (int j = 0; j < n; ++j) {
    entries.emplace_back(j, j, value(rng));
    for (int k = 0; k < per_column; ++k) {
      const int i = row(rng);
      const double a = value(rng);
      entries.emplace_back(i, j, a);
      entries.emplace_back(j, i, a);
    }
  }
  SparseMatrix a(n, n);
  a.setFromTriplets(entries.begin(), entries.end());
  return a;
}

// The 1-D Dirichlet Laplacian tridiag(−1, 2, −1): eigenvalues
// 2 − 2 cos(kπ / (n + 1)), k = 1, …, n.
SparseMatrix laplacian(int n) {
  std::vector<Eigen::Triplet<double>> entries;
  for (int j = 0; j < n; ++j) {
    entries.emplace_back(j, j, 2.0);
    if (j + 1 < n) entries.emplace_back(j, j + 1, -1.0);
  }
  SparseMatrix upper(n, n);
  upper.setFromTriplets(entries.begin(), entries.end());
  return upper;
}

TEST(SparseLdlt, SolvesARandomIndefiniteSystemToRoundOff) {
  Rng rng(3);
  const SparseMatrix a = random_symmetric(rng, 400, 4), upper = upper_of(a);
  const Eigen::VectorXd eigenvalues = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(a)).eigenvalues();
  const int negative = static_cast<int>((eigenvalues.array() < 0).count());
  const double condition = eigenvalues.cwiseAbs().maxCoeff() / eigenvalues.cwiseAbs().minCoeff();
  std::printf("%d negative eigenvalues of %td, condition number %.2e\n", negative, a.rows(), condition);
  ASSERT_GT(negative, 50);
  ASSERT_LT(negative, 350);
  for (LdltOrdering ordering : {LdltOrdering::kAmd, LdltOrdering::kScotch, LdltOrdering::kPord}) {
    SCOPED_TRACE(static_cast<int>(ordering));
    SparseLdlt ldlt(ordering);
    ldlt.analyze(upper);
    // Two factorisations in one analysis: without and with a shift.
    for (double shift : {0.0, 0.3}) {
      ASSERT_TRUE(ldlt.factorize(upper, shift));
      const VectorXd b = test_support::random_vector(rng, a.rows(), 1.0);
      const VectorXd x = ldlt.solve(b);
      const double residual = relative_residual(upper, shift, x, b), backward = backward_error(upper, shift, x, b);
      std::printf("ordering %d, shift %.1f: relative residual %.2e, backward error %.2e\n", static_cast<int>(ordering),
                  shift, residual, backward);
      // Round-off: the condition number (~1e3) times ε times the growth
      // that threshold pivoting allows.
      EXPECT_LE(residual, 5e-12);
      EXPECT_LE(backward, 1e-13);
      const int expected = static_cast<int>((eigenvalues.array() + shift < 0).count());
      EXPECT_EQ(ldlt.negative_pivots(), expected);
    }
  }
}

// The shift moves a known spectrum across zero: L − sI has exactly the
// eigenvalues of L below s negative, though its diagonal 2 − s stays
// positive.
TEST(SparseLdlt, CountsNegativeEigenvaluesOfAShiftedLaplacian) {
  const int n = 200;
  const SparseMatrix upper = laplacian(n);
  SparseLdlt ldlt;
  ldlt.analyze(upper);
  for (double s : {0.0, 0.05, 0.5, 1.3, 1.7, 3.99}) {
    SCOPED_TRACE(s);
    int below = 0;
    for (int k = 1; k <= n; ++k) below += 2.0 - 2.0 * std::cos(k * kPi / (n + 1)) < s;
    ASSERT_TRUE(ldlt.factorize(upper, -s));
    EXPECT_EQ(ldlt.negative_pivots(), below);
    const VectorXd b = VectorXd::LinSpaced(n, -1.0, 2.0);
    EXPECT_LE(relative_residual(upper, -s, ldlt.solve(b), b), 1e-12);
  }
}

// Sylvester: SᵀDS (S unit upper triangular) has D's inertia; with zero
// diagonal 2×2 blocks [[0, 1], [1, 0]] (eigenvalues ±1) inside, no pivot
// order without 2×2 pivots or off-diagonal choices would do.
TEST(SparseLdlt, CountsTheInertiaOfACongruentMatrixWithZeroDiagonalBlocks) {
  const int blocks = 60, n = 3 * blocks;
  Rng rng(11);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Eigen::Triplet<double>> d_entries, s_entries;
  int negative = 0;
  for (int b = 0; b < blocks; ++b) {
    const int j = 3 * b;
    d_entries.emplace_back(j, j + 1, 1.0);  // the ±1 pair
    d_entries.emplace_back(j + 1, j, 1.0);
    const double last = b % 3 == 0 ? 2.0 : -0.5;
    d_entries.emplace_back(j + 2, j + 2, last);
    negative += 1 + (last < 0);
  }
  for (int j = 0; j < n; ++j) {
    s_entries.emplace_back(j, j, 1.0);
    if (j + 7 < n) s_entries.emplace_back(j, j + 7, value(rng));
  }
  SparseMatrix d(n, n), s(n, n);
  d.setFromTriplets(d_entries.begin(), d_entries.end());
  s.setFromTriplets(s_entries.begin(), s_entries.end());
  const SparseMatrix a = SparseMatrix(s.transpose()) * d * s;
  const SparseMatrix upper = upper_of(a);
  SparseLdlt ldlt;
  ldlt.analyze(upper);
  ASSERT_TRUE(ldlt.factorize(upper, 0.0));
  EXPECT_EQ(ldlt.negative_pivots(), negative);
  const VectorXd b = VectorXd::Ones(n);
  EXPECT_LE(relative_residual(upper, 0.0, ldlt.solve(b), b), 1e-12);
}

// A zero column, and a rank-deficient block [[1, 1], [1, 1]] whose
// elimination leaves an exact zero: factorize() returns false. The
// diagonal need not be stored.
TEST(SparseLdlt, ReportsASingularMatrix) {
  const int n = 50;
  SparseMatrix zero_column = laplacian(n);
  zero_column.prune([](Eigen::Index i, Eigen::Index j, double) { return i != 20 && j != 20; });
  zero_column.makeCompressed();
  std::vector<Eigen::Triplet<double>> entries;
  for (int j = 0; j + 1 < n; j += 2) {
    entries.emplace_back(j, j, 1.0);
    entries.emplace_back(j, j + 1, 1.0);
    entries.emplace_back(j + 1, j + 1, j == 10 ? 1.0 : 3.0);
  }
  SparseMatrix rank_deficient(n, n);
  rank_deficient.setFromTriplets(entries.begin(), entries.end());
  for (const SparseMatrix* upper : {&zero_column, &rank_deficient}) {
    SparseLdlt ldlt;
    ldlt.analyze(*upper);
    EXPECT_FALSE(ldlt.factorize(*upper, 0.0));
    EXPECT_TRUE(ldlt.factorize(*upper, 0.25));  // the shift lifts the zero eigenvalue
    const VectorXd b = VectorXd::Ones(n);
    EXPECT_LE(relative_residual(*upper, 0.25, ldlt.solve(b), b), 1e-12);
  }
}

}  // namespace
}  // namespace shellnewton
