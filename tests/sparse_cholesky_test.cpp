// The CHOLMOD wrapper (src/linalg/sparse_cholesky.h): its two half solves
// compose to the solve and are the factor's (‖L⁻¹Pb‖² = bᵀA⁻¹b), an analysis
// shared by a second matrix of the same pattern, a matrix that is not
// positive definite, the ordering of vertices' triples, the OpenMP setting
// a factorisation leaves; and SerialBlas (src/solvers/monitor.h), which the
// shell block factors run under.

#include <gtest/gtest.h>

#include <dlfcn.h>
#include <omp.h>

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

// The grid Laplacian with three unknowns per node, coupled by an SPD 3 × 3
// block (a mesh's vertices' coordinates), upper triangle.
SparseMatrix grid_laplacian_of_triples(int n) {
  const SparseMatrix scalar = grid_laplacian(n, 1.0, 0.01);
  Eigen::Matrix3d coupling;
  coupling << 2.0, 0.5, 0.2, 0.5, 1.5, 0.3, 0.2, 0.3, 1.0;
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index j = 0; j < scalar.outerSize(); ++j)
    for (SparseMatrix::InnerIterator it(scalar, j); it; ++it)
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r)
          if (3 * it.row() + r <= 3 * j + c) entries.emplace_back(3 * it.row() + r, 3 * j + c, it.value() * coupling(r, c));
  SparseMatrix upper(3 * scalar.rows(), 3 * scalar.cols());
  upper.setFromTriplets(entries.begin(), entries.end());
  upper.makeCompressed();
  return upper;
}

TEST(SparseCholesky, VertexOrderingFillsAsMetisDoesAndSolves) {
  Rng rng(11);
  const SparseMatrix a = grid_laplacian_of_triples(40);
  SparseCholesky vertices, unknowns;
  vertices.analyze(a, SparseCholesky::Ordering::kVertexNestedDissection);
  unknowns.analyze(a, SparseCholesky::Ordering::kNestedDissection);
  ASSERT_TRUE(vertices.factorize(a, 0.0));
  const VectorXd rhs = test_support::random_vector(rng, a.rows(), 1.0);
  EXPECT_LE(relative_residual(a, 0.0, vertices.solve(rhs), rhs), 1e-12);
  EXPECT_LE(vertices.factor_nonzeros(), 1.1 * unknowns.factor_nonzeros());
  // A fill-reducing ordering at all: the natural (banded) ordering fills its
  // whole profile, the first row of each upper column on.
  double profile = 0;
  for (Eigen::Index j = 0; j < a.outerSize(); ++j) profile += static_cast<double>(j - SparseMatrix::InnerIterator(a, j).row() + 1);
  EXPECT_LT(vertices.factor_nonzeros(), 0.5 * profile);
  // Not a multiple of 3: METIS on the unknowns.
  const SparseMatrix odd = grid_laplacian(31, 1.0, 0.01);
  vertices.analyze(odd, SparseCholesky::Ordering::kVertexNestedDissection);
  unknowns.analyze(odd, SparseCholesky::Ordering::kNestedDissection);
  EXPECT_EQ(vertices.factor_nonzeros(), unknowns.factor_nonzeros());
  EXPECT_TRUE(vertices.factorize(odd, 0.0));
}

TEST(SparseCholesky, FactorisationLeavesTheOpenMpSettingAsItFoundIt) {
  const SparseMatrix a = grid_laplacian(30, 1.0, 0.01);
  const int levels = omp_get_max_active_levels();
  SparseCholesky serial;
  serial.analyze(a);
  ASSERT_TRUE(serial.factorize(a, 0.0));
  EXPECT_EQ(omp_get_max_active_levels(), levels);
  // Two at once in a parallel region of ours, as the shell blocks are.
  SparseCholesky first, second;
  first.analyze(a);
  second.analyze_like(first);
  int factorised = 0;
#pragma omp parallel num_threads(2) reduction(+ : factorised)
  factorised += (omp_get_thread_num() == 0 ? first : second).factorize(a, 0.0) ? 1 : 0;
  EXPECT_EQ(factorised, omp_get_max_threads() > 1 ? 2 : 1);
  EXPECT_EQ(omp_get_max_active_levels(), levels);
  // Our own regions still have their threads.
  int threads = 0;
#pragma omp parallel num_threads(2)
#pragma omp single
  threads = omp_get_num_threads();
  EXPECT_EQ(threads, std::min(2, omp_get_max_threads()));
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
