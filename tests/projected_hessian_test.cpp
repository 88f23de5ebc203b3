// The semidefinite Hessian approximation PathEnergy::projected_hessian and
// its building blocks kernels::psd_projection (hessians/psd_projection.h) and
// the closed form for the Gram entries' curvature (hessians/gram.h):
// the projection is the nearest semidefinite matrix and leaves semidefinite
// ones alone; the projected path Hessian is semidefinite on real meshes where
// the exact one is not, keeps the exact pattern, value and gradient, keeps
// the translations of a shell in its null space, and equals the exact
// Hessian on a path that does not deform.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <shellnewton/path_energy.h>
#include <string>
#include <vector>

#include "gram.h"
#include "psd_projection.h"
#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;
using kernels::Mat;

// ---------------------------------------------------------------------------
// psd_projection

double smallest_eigenvalue(const Mat<6, 6>& m) { return Eigen::SelfAdjointEigenSolver<Mat<6, 6>>(m).eigenvalues()[0]; }

template <int N>
Mat<N, N> random_symmetric(Rng& rng) {
  Mat<N, N> m;
  for (int j = 0; j < N; ++j) m.col(j) = random_vector<N>(rng, 1.0);
  return m + m.transpose();
}

TEST(PsdProjection, LeavesSemidefiniteMatricesUnchanged) {
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    Mat<6, 6> b;
    for (int j = 0; j < 6; ++j) b.col(j) = random_vector<6>(rng, 1.0);
    const Mat<6, 6> m = b * b.transpose();
    ASSERT_GT(smallest_eigenvalue(m), 0.0);
    EXPECT_EQ(kernels::psd_projection(m), m);
  }
}

// The nearest semidefinite matrix in the Frobenius norm keeps the eigenvectors
// and the non-negative eigenvalues and zeroes the negative ones: it is
// semidefinite, P − m is semidefinite of the negative part's norm, and the two
// commute.
TEST(PsdProjection, ZeroesTheNegativeEigenvaluesOfIndefiniteMatrices) {
  Rng rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const Mat<6, 6> m = random_symmetric<6>(rng);
    const Eigen::VectorXd eigenvalues = Eigen::SelfAdjointEigenSolver<Mat<6, 6>>(m).eigenvalues();
    ASSERT_LT(eigenvalues[0], 0.0);
    const Mat<6, 6> p = kernels::psd_projection(m);
    const double scale = m.norm();
    EXPECT_LE((p - p.transpose()).norm(), 1e-14 * scale);
    EXPECT_GE(smallest_eigenvalue(p), -1e-14 * scale);
    EXPECT_GE(smallest_eigenvalue(p - m), -1e-14 * scale);
    EXPECT_NEAR((p - m).norm(), eigenvalues.cwiseMin(0.0).norm(), 1e-13 * scale);
    EXPECT_LE((p * m - m * p).norm(), 1e-13 * scale * scale);
  }
}

// The Gram entries' curvature V(w) (gram.h): its closed-form projection is the
// eigen-decomposition's, for weights of either sign (V definite, semidefinite
// of rank 1 or 2, indefinite, negative), and V itself when V is semidefinite.
TEST(PsdProjection, ClosedFormForTheGramCurvatureMatchesTheEigenDecomposition) {
  Rng rng(7);
  int indefinite = 0, semidefinite = 0, negative = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 w = trial == 0 ? Vec3(1, 0, 0) : trial == 1 ? Vec3(-1, 0, 0) : random_vector<3>(rng, 1.0);
    const Mat3 v = kernels::Gram::vertex_weights(w), expected = kernels::psd_projection(v);
    const Mat3 projected = kernels::Gram::projected_vertex_weights(w);
    EXPECT_LE((projected - expected).norm(), 1e-14 * v.norm()) << w.transpose();
    const Eigen::Vector3d eigenvalues = Eigen::SelfAdjointEigenSolver<Mat3>(v).eigenvalues();
    const double scale = v.norm();
    if (eigenvalues[0] >= -1e-14 * scale) {
      ++semidefinite;
      EXPECT_LE((projected - v).norm(), 1e-14 * scale);
    } else if (eigenvalues[2] <= 1e-14 * scale) {
      ++negative;
      EXPECT_LE(projected.norm(), 1e-14 * scale);
    } else {
      ++indefinite;
    }
  }
  EXPECT_GT(indefinite, 0);
  EXPECT_GT(semidefinite, 0);
  EXPECT_GT(negative, 0);
}

// ---------------------------------------------------------------------------
// The projected path Hessian

Eigen::MatrixXd dense(const Eigen::SparseMatrix<double>& upper) {
  return Eigen::MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
}

Eigen::VectorXd eigenvalues(const Eigen::SparseMatrix<double>& upper) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(dense(upper), Eigen::EigenvaluesOnly).eigenvalues();
}

bool same_pattern(const Eigen::SparseMatrix<double>& a, const Eigen::SparseMatrix<double>& b) {
  return a.rows() == b.rows() && a.nonZeros() == b.nonZeros() &&
         std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.cols() + 1, b.outerIndexPtr()) &&
         std::equal(a.innerIndexPtr(), a.innerIndexPtr() + a.nonZeros(), b.innerIndexPtr());
}

// Far from the minimiser (the linear interpolation, moved by noise of 10 %
// of the mean edge) the exact Hessian of every small scene is indefinite;
// the projected one is semidefinite, in the same pattern, with the same E and ∇E.
TEST(ProjectedHessian, SemidefiniteWhereTheExactOneIsIndefinite) {
  Rng rng(17);
  for (const SmallScene& s : small_scenes()) {
    SCOPED_TRACE(s.label);
    PathEnergy e = make_energy(s.scene, s.steps);
    const double edge = mean_edge_length(s.scene.topology, s.scene.start);
    const Eigen::VectorXd x = e.linear_interpolation() + random_vector(rng, e.num_unknowns(), 0.1 * edge);
    Eigen::SparseMatrix<double> exact, projected;
    Eigen::VectorXd exact_grad, projected_grad;
    const double exact_energy = e.hessian(x, exact, &exact_grad);
    const double projected_energy = e.projected_hessian(x, projected, &projected_grad);
    ASSERT_TRUE(std::isfinite(exact_energy));
    EXPECT_EQ(projected_energy, exact_energy);
    EXPECT_EQ(projected_grad, exact_grad);
    EXPECT_TRUE(same_pattern(projected, e.hessian_pattern()));

    const Eigen::VectorXd exact_eigenvalues = eigenvalues(exact), projected_eigenvalues = eigenvalues(projected);
    const double scale = projected_eigenvalues.cwiseAbs().maxCoeff();
    std::printf("%s: smallest eigenvalue exact %.3e, projected %.3e (largest %.3e)\n", s.label.c_str(),
                exact_eigenvalues[0], projected_eigenvalues[0], scale);
    EXPECT_LT(exact_eigenvalues[0], -1e-6 * scale);
    EXPECT_GE(projected_eigenvalues[0], -1e-12 * scale);
  }
}

// Each element's energy is invariant under translations, and so is each
// projected piece: translating one interior shell is in the null space
// (without fixed vertices), as it is for the exact Hessian.
TEST(ProjectedHessian, TranslationsOfAShellAreInTheNullSpace) {
  Rng rng(23);
  const SmallScene s = small_scenes().front();
  PathEnergy e = make_energy(s.scene, s.steps);
  const double edge = mean_edge_length(s.scene.topology, s.scene.start);
  const Eigen::VectorXd x = e.linear_interpolation() + random_vector(rng, e.num_unknowns(), 0.1 * edge);
  Eigen::SparseMatrix<double> projected;
  ASSERT_TRUE(std::isfinite(e.projected_hessian(x, projected)));
  const Eigen::MatrixXd h = dense(projected);
  const int per_shell = 3 * e.num_free_vertices();
  for (int shell = 0; shell + 1 < e.steps(); ++shell)
    for (int c = 0; c < 3; ++c) {
      Eigen::VectorXd translation = Eigen::VectorXd::Zero(e.num_unknowns());
      for (int j = 0; j < e.num_free_vertices(); ++j) translation[per_shell * shell + 3 * j + c] = 1.0;
      EXPECT_LE((h * translation).norm(), 1e-12 * h.norm() * translation.norm()) << "shell " << shell + 1;
    }
}

// On a path that does not deform (start = end, every shell the same) each
// density is at its minimum 0, so its Hessian is semidefinite, and its
// gradient and ∂W_bend/∂Δ vanish: the projection changes nothing but round-off.
TEST(ProjectedHessian, EqualsTheExactOneOnAPathThatDoesNotDeform) {
  for (const SmallScene& s : small_scenes()) {
    SCOPED_TRACE(s.label);
    Scene still = s.scene;
    still.end = still.start;
    PathEnergy e = make_energy(still, s.steps);
    const Eigen::VectorXd x = e.linear_interpolation();
    Eigen::SparseMatrix<double> exact, projected;
    ASSERT_TRUE(std::isfinite(e.hessian(x, exact)));
    ASSERT_TRUE(std::isfinite(e.projected_hessian(x, projected)));
    ASSERT_TRUE(same_pattern(projected, exact));
    const double difference = (dense(projected) - dense(exact)).norm() / dense(exact).norm();
    std::printf("%s: relative difference %.2e\n", s.label.c_str(), difference);
    EXPECT_LE(difference, 1e-12);
  }
}

}  // namespace
}  // namespace shellnewton
