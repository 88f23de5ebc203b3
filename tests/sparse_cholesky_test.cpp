// The CHOLMOD wrapper (src/linalg/sparse_cholesky.h): its two half solves
// compose to the solve and are the factor's (‖L⁻¹Pb‖² = bᵀA⁻¹b), an analysis
// shared by a second matrix of the same pattern, a matrix that is not
// positive definite; and SerialBlas (src/solvers/monitor.h), which the shell
// block factors run under.

#include <gtest/gtest.h>

#include <dlfcn.h>

#include <tuple>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "solvers/monitor.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using detail::SparseCholesky;
using test_support::relative_residual;
using test_support::Rng;
using test_support::VectorXd;
using SparseMatrix = Eigen::SparseMatrix<double>;

// The upper triangle of the 5-point Laplacian on an n × n grid (Dirichlet),
// scaled by `scale`, plus `diagonal`·I: positive definite, a 2-D mesh's pattern.
SparseMatrix grid_laplacian(int n, double scale, double diagonal) {
  std::vector<Eigen::Triplet<double>> entries;
  const auto index = [n](int i, int j) { return i * n + j; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      entries.emplace_back(index(i, j), index(i, j), 4.0 * scale + diagonal);
      if (i + 1 < n) entries.emplace_back(index(i, j), index(i + 1, j), -scale);
      if (j + 1 < n) entries.emplace_back(index(i, j), index(i, j + 1), -scale);
    }
  SparseMatrix upper(n * n, n * n);
  upper.setFromTriplets(entries.begin(), entries.end());
  upper.makeCompressed();
  return upper;
}

TEST(SparseCholesky, HalfSolvesComposeToTheSolveAndAnAnalysisIsShared) {
  Rng rng(5);
  const SparseMatrix a = grid_laplacian(30, 1.0, 0.01), b_matrix = grid_laplacian(30, 3.0, 0.5);
  const double shift = 0.2;
  for (const auto ordering : {SparseCholesky::Ordering::kAutomatic, SparseCholesky::Ordering::kNestedDissection}) {
    SCOPED_TRACE(static_cast<int>(ordering));
    SparseCholesky first, second;
    first.analyze(a, ordering);
    second.analyze_like(first);
    ASSERT_TRUE(first.factorize(a, shift));
    ASSERT_TRUE(second.factorize(b_matrix, 0.0));
    const VectorXd rhs = test_support::random_vector(rng, a.rows(), 1.0);
    for (auto [factor, upper, s] : {std::tuple{&first, &a, shift}, std::tuple{&second, &b_matrix, 0.0}}) {
      const VectorXd x = factor->solve(rhs);
      EXPECT_LE(relative_residual(*upper, s, x, rhs), 1e-12);
      const VectorXd half = factor->lower_solve(rhs);
      EXPECT_NEAR(half.squaredNorm(), rhs.dot(x), 1e-12 * rhs.dot(x));  // ‖L⁻¹Pb‖² = bᵀ(PᵀLLᵀP)⁻¹b
      EXPECT_LE((factor->upper_solve(half) - x).norm(), 1e-12 * x.norm());
    }
    // One analysis, so one ordering: the same matrix gives the same half solve
    // in both (a factor with another ordering gives another).
    ASSERT_TRUE(second.factorize(a, shift));
    const VectorXd half = first.lower_solve(rhs);
    EXPECT_LE((second.lower_solve(rhs) - half).norm(), 1e-13 * half.norm());
    EXPECT_EQ(second.factor_nonzeros(), first.factor_nonzeros());
    SparseCholesky other;
    other.analyze(a, ordering == SparseCholesky::Ordering::kAutomatic ? SparseCholesky::Ordering::kNestedDissection
                                                                      : SparseCholesky::Ordering::kAutomatic);
    ASSERT_TRUE(other.factorize(a, shift));
    EXPECT_GT((other.lower_solve(rhs) - half).norm(), 0.1 * half.norm());
  }
}

TEST(SparseCholesky, EachAnalysisUsesItsOwnOrdering) {
  const SparseMatrix a = grid_laplacian(30, 1.0, 0.01);
  SparseCholesky automatic, nested, reused;
  automatic.analyze(a);
  nested.analyze(a, SparseCholesky::Ordering::kNestedDissection);
  ASSERT_NE(automatic.factor_nonzeros(), nested.factor_nonzeros());  // AMD's and METIS' fill differ here
  reused.analyze(a, SparseCholesky::Ordering::kNestedDissection);
  reused.analyze(a);
  EXPECT_EQ(reused.factor_nonzeros(), automatic.factor_nonzeros());
}

TEST(SparseCholesky, ReportsAMatrixThatIsNotPositiveDefinite) {
  const SparseMatrix a = grid_laplacian(20, 1.0, 0.0);  // eigenvalues in (0, 8)
  SparseCholesky factor;
  factor.analyze(a, SparseCholesky::Ordering::kNestedDissection);
  EXPECT_TRUE(factor.factorize(a, 0.0));
  EXPECT_FALSE(factor.factorize(a, -0.1));  // the smallest eigenvalue is 8 sin²(π/42) ≈ 0.022
  EXPECT_TRUE(factor.factorize(a, 0.0));    // and the factor recovers
}

TEST(SerialBlas, OneOpenBlasThreadInItsScopeAndThePreviousCountAfter) {
  using GetThreads = int (*)();
  const auto get = reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  if (!get) GTEST_SKIP() << "the BLAS loaded is not OpenBLAS";
  detail::set_blas_threads(2);
  ASSERT_EQ(get(), 2);
  {
    const detail::SerialBlas outer;
    EXPECT_EQ(get(), 1);
    {
      const detail::SerialBlas inner;
      EXPECT_EQ(get(), 1);
    }
    EXPECT_EQ(get(), 1);  // the inner scope found one thread and leaves it
  }
  EXPECT_EQ(get(), 2);
}

}  // namespace
}  // namespace shellnewton
