// The newton-cg backend (src/solvers/newton_cg.cpp): trust-region Newton
// with Steihaug–Toint CG. Its parts first (the truncated CG on small dense
// problems, the Hessian product, the preconditioner), then solves: agreement
// with the newton backend with fixed vertices, an indefinite start where the
// first step follows negative curvature, the preconditioner's saving in CG
// iterations, and the round-off floor. (The interface every backend shares,
// rigid motions of the start and the small scenes included, is tested in
// backend_interface_test.)
//
// Every solve runs on one thread; random data have fixed seeds.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <cstdio>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"
#include "solvers/monitor.h"
#include "solvers/shell_preconditioner.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton {
namespace {

using namespace test_support;
using detail::CgStop;
using detail::PreconditionerKind;
using detail::steihaug_cg;
using detail::TrustRegionStep;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::VectorXd;

// ---------------------------------------------------------------------------
// 1. Truncated CG on small dense problems, M = diag(m) explicit

struct DenseProblem {
  MatrixXd hessian;
  VectorXd preconditioner_diagonal, gradient;

  detail::LinearMap multiply() const {
    return [this](const VectorXd& in, VectorXd& out) { out = hessian * in; };
  }
  detail::LinearMap precondition() const {
    return [this](const VectorXd& in, VectorXd& out) { out = in.cwiseQuotient(preconditioner_diagonal); };
  }
  double m_norm(const VectorXd& s) const { return std::sqrt(s.dot(preconditioner_diagonal.cwiseProduct(s))); }
  double model(const VectorXd& s) const { return gradient.dot(s) + 0.5 * s.dot(hessian * s); }
};

// H = Q diag(eigenvalues) Qᵀ with a random orthogonal Q.
DenseProblem dense_problem(const VectorXd& eigenvalues, unsigned seed) {
  Rng rng(seed);
  const Eigen::Index n = eigenvalues.size();
  const Eigen::HouseholderQR<MatrixXd> qr(MatrixXd(random_vector(rng, n * n, 1.0).reshaped(n, n)));
  const MatrixXd q = qr.householderQ();
  DenseProblem p{q * eigenvalues.asDiagonal() * q.transpose(),
                 (random_vector(rng, n, 1.0).array().abs() + 0.5).matrix(), random_vector(rng, n, 1.0)};
  return p;
}

VectorXd positive_spectrum(int n) { return VectorXd::LinSpaced(n, 1.0, 100.0); }

TEST(SteihaugCg, LargeRegionGivesTheNewtonStep) {
  const DenseProblem p = dense_problem(positive_spectrum(30), 1);
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 1e-12, 100);
  EXPECT_EQ(s.stop, CgStop::kResidual);
  const VectorXd newton = -p.hessian.ldlt().solve(p.gradient);
  EXPECT_LE((s.step - newton).norm(), 1e-9 * newton.norm());
  EXPECT_NEAR(s.norm, p.m_norm(s.step), 1e-10 * s.norm);
  EXPECT_NEAR(s.model, p.model(s.step), 1e-10 * std::abs(s.model));
  EXPECT_LE(s.iterations, 40);  // n = 30 in exact arithmetic; round-off costs a few more
}

TEST(SteihaugCg, LooseToleranceStopsEarlyWithAResidualBelowIt) {
  const DenseProblem p = dense_problem(positive_spectrum(30), 2);
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 0.1, 100);
  EXPECT_EQ(s.stop, CgStop::kResidual);
  const VectorXd r = p.gradient + p.hessian * s.step;
  const auto inverse_norm = [&](const VectorXd& v) { return std::sqrt(v.dot(v.cwiseQuotient(p.preconditioner_diagonal))); };
  EXPECT_LE(inverse_norm(r), 0.1 * inverse_norm(p.gradient) * (1 + 1e-12));
  EXPECT_LT(s.iterations, 15);
  EXPECT_LT(s.model, 0.0);
}

// The absolute tolerance stops CG once ‖g + Hs‖ (Euclidean) is below it,
// before the relative one would, and not before.
TEST(SteihaugCg, AbsoluteToleranceStopsAtThatResidualNorm) {
  const DenseProblem p = dense_problem(positive_spectrum(30), 6);
  const TrustRegionStep tight = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 1e-12, 100);
  const double enough = 1e-3 * p.gradient.norm();
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 1e-12, 100, enough);
  EXPECT_EQ(s.stop, CgStop::kResidual);
  EXPECT_LT(s.iterations, tight.iterations);
  EXPECT_LE((p.gradient + p.hessian * s.step).norm(), enough);
  // One iteration fewer had not got there.
  ASSERT_GE(s.iterations, 2);
  const TrustRegionStep before = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 1e-12, s.iterations - 1);
  EXPECT_EQ(before.stop, CgStop::kIterationLimit);
  EXPECT_GT((p.gradient + p.hessian * before.step).norm(), enough);
}

TEST(SteihaugCg, SmallRegionStopsOnTheBoundary) {
  const DenseProblem p = dense_problem(positive_spectrum(30), 3);
  const double newton_norm = p.m_norm(p.hessian.ldlt().solve(p.gradient));
  const double radius = 0.3 * newton_norm;
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, radius, 1e-12, 100);
  EXPECT_EQ(s.stop, CgStop::kBoundary);
  EXPECT_NEAR(p.m_norm(s.step), radius, 1e-12 * radius);
  EXPECT_NEAR(s.model, p.model(s.step), 1e-10 * std::abs(s.model));
  EXPECT_LT(s.model, 0.0);
}

// Two negative eigenvalues: CG meets negative curvature and goes to the
// boundary along it, to a lower model value than any interior CG iterate.
TEST(SteihaugCg, NegativeCurvatureIsFollowedToTheBoundary) {
  VectorXd eigenvalues = positive_spectrum(30);
  eigenvalues[0] = -5.0;
  eigenvalues[7] = -0.5;
  const DenseProblem p = dense_problem(eigenvalues, 4);
  const double radius = 3.0;
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, radius, 1e-12, 100);
  EXPECT_EQ(s.stop, CgStop::kNegativeCurvature);
  EXPECT_NEAR(p.m_norm(s.step), radius, 1e-12 * radius);
  EXPECT_NEAR(s.model, p.model(s.step), 1e-10 * std::abs(s.model));
  // The Cauchy point (the model's minimiser along −M⁻¹g in the region) is no better.
  const VectorXd descent = -p.gradient.cwiseQuotient(p.preconditioner_diagonal);
  const double curvature = descent.dot(p.hessian * descent), to_boundary = radius / p.m_norm(descent);
  const double t = curvature > 0 ? std::min(-p.gradient.dot(descent) / curvature, to_boundary) : to_boundary;
  EXPECT_LE(s.model, p.model(t * descent) * (1 - 1e-12));
}

TEST(SteihaugCg, IterationLimitKeepsTheLastIterate) {
  const DenseProblem p = dense_problem(positive_spectrum(30), 5);
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, 1e6, 1e-12, 3);
  EXPECT_EQ(s.stop, CgStop::kIterationLimit);
  EXPECT_EQ(s.iterations, 3);
  EXPECT_NEAR(s.model, p.model(s.step), 1e-10 * std::abs(s.model));
  EXPECT_LT(s.model, 0.0);
}

// radius = +∞ is plain PCG (the newton backend's solves on a reused
// factorisation): it solves a positive definite system like a large region
// does, and on negative curvature it stops where it is instead of moving off
// to infinity: the step is the last interior iterate, finite, with the
// model value of the recurrences and a descent direction for g.
TEST(SteihaugCg, UnboundedRegionSolvesOrStopsAtNegativeCurvature) {
  const double unbounded = std::numeric_limits<double>::infinity();
  const DenseProblem positive = dense_problem(positive_spectrum(30), 6);
  const TrustRegionStep solved = steihaug_cg(positive.multiply(), positive.precondition(), positive.gradient, unbounded,
                                             1e-12, 100);
  EXPECT_EQ(solved.stop, CgStop::kResidual);
  const VectorXd newton = -positive.hessian.ldlt().solve(positive.gradient);
  EXPECT_LE((solved.step - newton).norm(), 1e-9 * newton.norm());

  VectorXd eigenvalues = positive_spectrum(30);
  eigenvalues[3] = -2.0;
  const DenseProblem p = dense_problem(eigenvalues, 7);
  const TrustRegionStep s = steihaug_cg(p.multiply(), p.precondition(), p.gradient, unbounded, 1e-12, 100);
  EXPECT_EQ(s.stop, CgStop::kNegativeCurvature);
  ASSERT_TRUE(s.step.allFinite());
  EXPECT_NEAR(s.model, p.model(s.step), 1e-10 * std::abs(s.model));
  ASSERT_GT(s.iterations, 1);  // so that there is an interior iterate to keep
  EXPECT_LT(s.model, 0.0);
  EXPECT_LT(p.gradient.dot(s.step), 0.0);
  // The same iterations with the limit set just before negative curvature
  // give the same step: nothing was added when it was met.
  const TrustRegionStep before = steihaug_cg(p.multiply(), p.precondition(), p.gradient, unbounded, 1e-12,
                                             s.iterations - 1);
  EXPECT_EQ(before.stop, CgStop::kIterationLimit);
  EXPECT_EQ((before.step - s.step).norm(), 0.0);
}

// ---------------------------------------------------------------------------
// 2. The Hessian product and the preconditioner on a path Hessian

Eigen::SparseMatrix<double> path_hessian(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  return upper;
}

TEST(NewtonCgParts, ProductUsesBothTriangles) {
  const Scene scene = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy e = make_energy(scene, 4);
  const Eigen::SparseMatrix<double> upper = path_hessian(e, e.linear_interpolation());
  detail::SymmetricProduct product(upper);
  product.set_values(upper);
  Rng rng(7);
  const VectorXd v = random_vector(rng, e.num_unknowns(), 1.0);
  VectorXd y;
  product.apply(v, y, 1);
  const VectorXd expected = upper.selfadjointView<Eigen::Upper>() * v;
  EXPECT_LE((y - expected).norm(), 1e-13 * expected.norm());
}

// Without fixed vertices, P M⁻¹ P is symmetric, annihilates every shell's
// rigid motions and is positive on their complement, for each kind.
TEST(NewtonCgParts, PreconditionerIsSymmetricAndBlindToRigidMotions) {
  const Scene scene = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy e = make_energy(scene, 4);
  const VectorXd x = e.linear_interpolation();
  const Eigen::SparseMatrix<double> upper = path_hessian(e, x);
  const std::vector<Vertices> shells = e.shells(x);
  Rng rng(8);
  const VectorXd a = random_vector(rng, x.size(), 1.0), b = random_vector(rng, x.size(), 1.0);
  for (PreconditionerKind kind :
       {PreconditionerKind::kTimeCoupled, PreconditionerKind::kShellBlocks, PreconditionerKind::kDiagonal}) {
    SCOPED_TRACE(static_cast<int>(kind));
    detail::ShellPreconditioner m(kind, upper, e.steps() - 1, true);
    long factorizations = 0;
    ASSERT_TRUE(m.update(upper, x, 1, factorizations));
    VectorXd za, zb;
    m.apply(a, za, 1);
    m.apply(b, zb, 1);
    EXPECT_NEAR(b.dot(za), a.dot(zb), 1e-10 * za.norm() * b.norm());
    EXPECT_GT(a.dot(za), 0.0);
    // An infinitesimal rigid motion of shell 2, t + ω × p_j, is annihilated.
    VectorXd motion = VectorXd::Zero(x.size());
    const Eigen::Vector3d t(0.3, -0.2, 0.5), omega(0.7, 0.1, -0.4);
    const Eigen::Index f = e.num_free_vertices();
    for (Eigen::Index j = 0; j < f; ++j)
      motion.segment<3>(3 * (2 * f + j)) = t + omega.cross(Eigen::Vector3d(shells[3].row(j).transpose()));
    VectorXd zm;
    m.apply(motion, zm, 1);
    EXPECT_LE(zm.norm(), 1e-9 * za.norm() * motion.norm() / a.norm());
  }
}

// Kept factors: with fixed vertices (no projection) M is exactly the last
// update's wherever it is kept; without them it projects with the rigid
// modes of the new point. kept() counts the iterates since the update.
TEST(NewtonCgParts, KeptFactorsAreTheLastUpdatesProjectedAtTheNewPoint) {
  Rng rng(10);
  struct Case {
    Scene scene;
    bool rigid;
  };
  for (const Case& c : {Case{bundled_scene("bumps/bumps_0.ply", "bumps/bumps_1.ply", "bumps/bumps_fixed.txt"), false},
                        Case{bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), true}}) {
    SCOPED_TRACE(c.rigid ? "plate, rigid modes" : "bumps, fixed vertices");
    PathEnergy e = make_energy(c.scene, 4);
    const VectorXd x = e.linear_interpolation();
    const Eigen::SparseMatrix<double> upper = path_hessian(e, x);
    detail::ShellPreconditioner kept(PreconditionerKind::kTimeCoupled, upper, e);
    detail::ShellPreconditioner reference(PreconditionerKind::kTimeCoupled, upper, e);
    long factorizations = 0;
    ASSERT_TRUE(kept.update(upper, x, 1, factorizations));
    ASSERT_TRUE(reference.update(upper, x, 1, factorizations));
    EXPECT_EQ(kept.kept(), 0);
    // The next point: every shell turned a little about the z axis and moved.
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    VectorXd next = x;
    for (Eigen::Index j = 0; j < next.size() / 3; ++j)
      next.segment<3>(3 * j) = turn * next.segment<3>(3 * j) + Eigen::Vector3d(0.01, 0.0, 0.0);
    kept.keep_factors(next, 1);
    kept.keep_factors(next, 1);
    EXPECT_EQ(kept.kept(), 2);
    const VectorXd r = random_vector(rng, x.size(), 1.0);
    VectorXd z, z_reference;
    kept.apply(r, z, 1);
    reference.apply(r, z_reference, 1);
    if (!c.rigid) {
      EXPECT_EQ(z, z_reference);
      continue;
    }
    // A rigid motion of shell 2 at the new point is annihilated; at the old one it was not.
    const std::vector<Vertices> shells = e.shells(next);
    VectorXd motion = VectorXd::Zero(x.size());
    const Eigen::Index f = e.num_free_vertices();
    for (Eigen::Index j = 0; j < f; ++j)
      motion.segment<3>(3 * (f + j)) =
          Eigen::Vector3d(0.3, -0.2, 0.5) + Eigen::Vector3d(0.7, 0.1, -0.4).cross(Eigen::Vector3d(shells[2].row(j).transpose()));
    VectorXd zm, zm_reference;
    kept.apply(motion, zm, 1);
    reference.apply(motion, zm_reference, 1);
    EXPECT_LE(zm.norm(), 1e-9 * z.norm() * motion.norm() / r.norm());
    EXPECT_GT(zm_reference.norm(), 1e-6 * z.norm() * motion.norm() / r.norm());
    ASSERT_TRUE(kept.update(upper, x, 1, factorizations));
    EXPECT_EQ(kept.kept(), 0);
  }
}

// Eisenstat & Walker's choice 2 (γ = 0.9, α = 2): 0.9 · reduction², not
// below 0.9 · forcing² while that exceeds 0.1, and capped.
TEST(NewtonCgParts, EisenstatWalkerForcing) {
  EXPECT_DOUBLE_EQ(detail::eisenstat_walker_forcing(0.2, 0.1, 0.5), 0.9 * 0.01);      // safeguard off: 0.036 <= 0.1
  EXPECT_DOUBLE_EQ(detail::eisenstat_walker_forcing(0.5, 0.1, 0.5), 0.9 * 0.25);      // safeguard on
  EXPECT_DOUBLE_EQ(detail::eisenstat_walker_forcing(0.5, 0.9, 0.5), 0.5);             // capped
  EXPECT_DOUBLE_EQ(detail::eisenstat_walker_forcing(0.01, 1e-4, 0.5), 0.9 * 1e-8);  // the quadratic tail
}

TEST(NewtonCgParts, CgIterationsPerDigit) {
  EXPECT_DOUBLE_EQ(detail::cg_iterations_per_digit(12, 1e-4), 3.0);
  EXPECT_DOUBLE_EQ(detail::cg_iterations_per_digit(3, 0.5), 3.0);  // less than a digit counts as one
  EXPECT_DOUBLE_EQ(detail::cg_iterations_per_digit(0, 1e-3), 0.0);
}

// ---------------------------------------------------------------------------
// 3. Solves (judged by decreases_monotonically, counts_consistent and
// expect_agrees_with_newton: solver_support.h)

void print_counts(const SolverSummary& s) {
  std::printf("  CG iterations %ld, CG solves %ld, Hessians %ld, block factorisations %ld\n", s.krylov_iterations,
              s.linear_solves, s.hessian_evaluations, s.factorizations);
}

// The bumps path has several local minima: with K = 2 and K = 4 newton and
// newton-cg end in different ones (E = 0.076211 vs 0.076082, 0.087554 vs
// 0.087905, both converged); with K = 3 they reach the same one.
TEST(NewtonCgFixedVertices, BumpsAgreeWithNewton) {
  const Scene scene = bundled_scene("bumps/bumps_0.ply", "bumps/bumps_1.ply", "bumps/bumps_fixed.txt");
  PathEnergy e = make_energy(scene, 3);
  expect_agrees_with_newton(backend_case("newton_cg"), e, "bumps K=3, fixed", false);
}

// ---------------------------------------------------------------------------
// 4. An indefinite start: the plate (K = 3) from the linear interpolation,
// where the Hessian has negative eigenvalues beyond the (near-zero) rigid
// ones and the first CG direction already has negative curvature. The
// solver's first iteration models E by the projected Hessian instead
// (hessian_phase.h: on a compressed shell the negative curvature leads into
// folds, docs/stability.md), whose CG step has none to follow.

TEST(NewtonCgIndefinite, ExactModelFollowsNegativeCurvatureTheProjectedOneIsTheFirstStep) {
  const Scene scene = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy e = make_energy(scene, 3);
  const VectorXd start = e.linear_interpolation();
  const Eigen::SparseMatrix<double> upper = path_hessian(e, start);
  const MatrixXd dense = MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
  const VectorXd eigenvalues = Eigen::SelfAdjointEigenSolver<MatrixXd>(dense, Eigen::EigenvaluesOnly).eigenvalues();
  std::printf("Hessian eigenvalues at the start: %.3e, %.3e, ..., %.3e\n", eigenvalues[0], eigenvalues[1],
              eigenvalues[eigenvalues.size() - 1]);
  ASSERT_LT(eigenvalues[0], -1e-3 * eigenvalues[eigenvalues.size() - 1]);

  // The solver's first subproblem, rebuilt: the preconditioner at the start,
  // the initial radius Δ₀ = ‖M⁻¹∇E‖_M, and the CG solve in that region.
  VectorXd grad;
  ASSERT_TRUE(std::isfinite(e.gradient(start, grad)));
  detail::ShellPreconditioner m(PreconditionerKind::kTimeCoupled, upper, e.steps() - 1, true);
  long factorizations = 0;
  ASSERT_TRUE(m.update(upper, start, 1, factorizations));
  detail::SymmetricProduct product(upper);
  product.set_values(upper);
  VectorXd descent;
  m.apply(grad, descent, 1);
  const double radius = std::sqrt(grad.dot(descent));
  const TrustRegionStep first = steihaug_cg([&](const VectorXd& in, VectorXd& out) { product.apply(in, out, 1); },
                                            [&](const VectorXd& in, VectorXd& out) { m.apply(in, out, 1); }, grad,
                                            radius, std::min(0.5, std::sqrt(grad.norm())), 1000);
  EXPECT_EQ(first.stop, CgStop::kNegativeCurvature) << "after " << first.iterations << " CG iterations";
  EXPECT_EQ(first.norm, radius);
  EXPECT_NEAR(first.model, grad.dot(first.step) + 0.5 * first.step.dot(dense * first.step), 1e-9 * std::abs(first.model));

  // The same subproblem on the projected Hessian, the solver's first.
  Eigen::SparseMatrix<double> projected;
  ASSERT_TRUE(std::isfinite(e.projected_hessian(start, projected)));
  long projected_factorizations = 0;
  detail::ShellPreconditioner mp(PreconditionerKind::kTimeCoupled, projected, e.steps() - 1, true);
  ASSERT_TRUE(mp.update(projected, start, 1, projected_factorizations));
  product.set_values(projected);
  mp.apply(grad, descent, 1);
  const double projected_radius = std::sqrt(grad.dot(descent));
  const TrustRegionStep convex = steihaug_cg([&](const VectorXd& in, VectorXd& out) { product.apply(in, out, 1); },
                                             [&](const VectorXd& in, VectorXd& out) { mp.apply(in, out, 1); }, grad,
                                             projected_radius, std::min(0.5, std::sqrt(grad.norm())), 1000);
  EXPECT_NE(convex.stop, CgStop::kNegativeCurvature);

  VectorXd x = start;
  const SolverSummary s = solve_and_print("plate K=3, indefinite start", e, tight_options(e, start, Backend::kNewtonCG), x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  print_counts(s);
  // The solver's first iteration worked in the projected model's region.
  ASSERT_GE(s.history.size(), 2u);
  EXPECT_NEAR(s.history[1].step_length, projected_radius, 1e-12 * projected_radius);
  EXPECT_TRUE(decreases_monotonically(s));
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1));
  EXPECT_TRUE(s.paper_criterion_met);
}

// ---------------------------------------------------------------------------
// 5. The preconditioner pays for itself: CG iterations to solve H s = −b to
// a relative residual of 1e-6 at the minimiser of the plate, K = 6 (H
// positive definite there apart from the rigid modes; b = Hv is consistent),
// deterministic. (Wall-time figures on the finger are in the report.)

TEST(NewtonCgPreconditioner, FewerCgIterationsThanTheBaselines) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 6);
  VectorXd x = e.linear_interpolation();
  const SolverSummary solved = solve(e, tight_options(e, x, Backend::kNewtonCG), x);
  ASSERT_EQ(solved.status, Status::kConverged) << solved.message;
  const Eigen::SparseMatrix<double> upper = path_hessian(e, x);
  detail::SymmetricProduct product(upper);
  product.set_values(upper);
  const detail::LinearMap multiply = [&](const VectorXd& in, VectorXd& out) { product.apply(in, out, 1); };
  Rng rng(9);
  VectorXd b;
  multiply(random_vector(rng, x.size(), 1.0), b);
  std::vector<int> iterations;
  for (PreconditionerKind kind :
       {PreconditionerKind::kTimeCoupled, PreconditionerKind::kShellBlocks, PreconditionerKind::kDiagonal}) {
    detail::ShellPreconditioner m(kind, upper, e.steps() - 1, true);
    long factorizations = 0;
    ASSERT_TRUE(m.update(upper, x, 1, factorizations));
    const TrustRegionStep s = steihaug_cg(multiply, [&](const VectorXd& in, VectorXd& out) { m.apply(in, out, 1); },
                                          b, 1e30, 1e-6, 100000);
    EXPECT_EQ(s.stop, CgStop::kResidual);
    iterations.push_back(s.iterations);
    std::printf("preconditioner %d: %d CG iterations\n", static_cast<int>(kind), s.iterations);
  }
  // Both shell-block preconditioners need a small fraction of the diagonal's
  // iterations (measured 21, 13 and 465: here, at large rotations between
  // neighbouring shells, the time coupling does not help the count).
  EXPECT_LT(10 * std::max(iterations[0], iterations[1]), iterations[2]);
}

// ---------------------------------------------------------------------------
// 6. The round-off floor
//
// With tolerance 0 the solve can only end where a rejected step no longer
// changes x: line_search_failed, at the gradient's round-off floor.
TEST(NewtonCgRoundOffFloor, ReportsFailureAtTheFloor) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 2);
  VectorXd x = e.linear_interpolation();
  SolverOptions o = tight_options(e, x, Backend::kNewtonCG);
  o.gradient_tolerance = 0.0;
  const SolverSummary s = solve_and_print("plate K=2, tolerance 0", e, o, x);
  ASSERT_EQ(s.status, Status::kLineSearchFailed) << s.message;
  EXPECT_NE(s.message.find("round-off"), std::string::npos) << s.message;
  EXPECT_LE(s.gradient_norm, 1e-12);
  EXPECT_TRUE(decreases_monotonically(s));
  // Well before the iteration limit, and the rejected trial left x at the last recorded iterate.
  EXPECT_LT(s.iterations, 100);
  ASSERT_FALSE(s.history.empty());
  EXPECT_EQ(s.path_energy, s.history.back().path_energy);
  EXPECT_EQ(s.gradient_norm, s.history.back().gradient_norm);
  EXPECT_EQ(e.energy(x), s.path_energy);
}

}  // namespace
}  // namespace shellnewton
