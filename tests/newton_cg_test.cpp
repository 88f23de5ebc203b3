// The newton-cg backend (src/solvers/newton_cg.cpp): trust-region Newton
// with Steihaug–Toint CG. Its parts first (the truncated CG on small dense
// problems, the Hessian product, the preconditioner), then solves: agreement
// with the newton backend on the small scenes and with fixed vertices,
// independence of rigid motions of the start, an indefinite start where the
// first step follows negative curvature, the preconditioner's saving in CG
// iterations, the solver interface and the round-off floor.
//
// Every solve runs on one thread; random data have fixed seeds.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <cstdio>
#include <iterator>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <sstream>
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

// ---------------------------------------------------------------------------
// 3. Solves


// The plate, K = 3, from the linear interpolation: far from converged after
// a few iterations.
struct Plate {
  SmallScene scene = small_scenes()[0];
  PathEnergy energy = make_energy(scene.scene, scene.steps);
  VectorXd start = energy.linear_interpolation();
  SolverOptions options() const { return tight_options(energy, start, Backend::kNewtonCG); }
};

// E never increases: rejected steps repeat the previous E; the slack is the
// round-off of E between evaluations (1e-13 |E|, as in newton_test).
::testing::AssertionResult decreases_monotonically(const SolverSummary& s) {
  const auto increase = std::adjacent_find(
      s.history.begin(), s.history.end(), [](const IterationRecord& a, const IterationRecord& b) {
        return !(b.path_energy <= a.path_energy + 1e-13 * std::abs(a.path_energy));
      });
  if (increase == s.history.end()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "E increases after iteration " << increase->iteration << ": "
                                       << increase->path_energy << " -> " << std::next(increase)->path_energy;
}

// The counts agree with the algorithm: one truncated CG solve per
// iteration, at least one CG iteration each, at most one Hessian per
// iteration (none after a rejected step), at least one block factorisation
// per shell and Hessian, a trial energy per iteration.
::testing::AssertionResult counts_consistent(const SolverSummary& s, int shells) {
  const long n = s.iterations;
  std::ostringstream why;
  if (static_cast<long>(s.history.size()) != n + 1) why << " " << s.history.size() << " records;";
  int k = 0;
  for (const IterationRecord& r : s.history) {
    // Numbered from 0, a positive radius after the start, no Hessian shift.
    const bool radius_ok = k == 0 ? r.step_length == 0.0 : r.step_length > 0.0;
    if (r.iteration != k || !radius_ok || r.regularization != 0.0)
      why << " record " << k << ": iteration " << r.iteration << ", radius " << r.step_length << ";";
    ++k;
  }
  if (s.linear_solves != n) why << " " << s.linear_solves << " CG solves;";
  if (s.krylov_iterations < n) why << " " << s.krylov_iterations << " CG iterations;";
  if (s.hessian_evaluations > n || (n > 0 && s.hessian_evaluations < 1)) why << " " << s.hessian_evaluations << " Hessians;";
  if (s.factorizations < s.hessian_evaluations * shells) why << " " << s.factorizations << " factorisations;";
  if (s.energy_evaluations < s.gradient_evaluations + n) why << " " << s.energy_evaluations << " energies;";
  if (!s.history.empty() && (s.path_energy != s.history.back().path_energy ||
                             s.gradient_norm != s.history.back().gradient_norm))
    why << " end state differs from the last record;";
  const Timings& t = s.timings;
  if (!(t.assembly + t.factorization + t.line_search <= t.total * (1 + 1e-9) + 1e-6)) why << " timings do not add up;";
  if (why.str().empty()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "after " << n << " iterations:" << why.str();
}

void print_counts(const SolverSummary& s) {
  std::printf("  CG iterations %ld, CG solves %ld, Hessians %ld, block factorisations %ld\n", s.krylov_iterations,
              s.linear_solves, s.hessian_evaluations, s.factorizations);
}

struct Comparison {
  SolverSummary cg, newton;
  std::vector<Vertices> cg_shells, newton_shells;
};

Comparison solve_with_both(const std::string& label, PathEnergy& e) {
  VectorXd x = e.linear_interpolation(), y = x;
  Comparison c{solve_and_print(label + " newton-cg", e, tight_options(e, x, Backend::kNewtonCG), x),
               solve_and_print(label + " newton", e, tight_options(e, y, Backend::kNewton), y), {}, {}};
  print_counts(c.cg);
  c.cg_shells = e.shells(x);
  c.newton_shells = e.shells(y);
  // x holds the reported minimiser.
  EXPECT_NEAR(e.energy(x), c.cg.path_energy, 1e-13 * c.cg.path_energy);
  EXPECT_NEAR(gradient_norm(e, x), c.cg.gradient_norm, 1e-12 * c.cg.initial_gradient_norm);
  return c;
}

void expect_converged_like_newton(const Comparison& c, int shells, bool rigid_freedom) {
  ASSERT_EQ(c.cg.status, Status::kConverged) << c.cg.message;
  ASSERT_EQ(c.newton.status, Status::kConverged) << c.newton.message;
  EXPECT_EQ(c.cg.backend, Backend::kNewtonCG);
  EXPECT_LE(c.cg.gradient_norm, c.cg.gradient_tolerance);
  EXPECT_TRUE(decreases_monotonically(c.cg));
  EXPECT_TRUE(counts_consistent(c.cg, shells));
  const double difference = std::abs(c.cg.path_energy - c.newton.path_energy) / c.newton.path_energy;
  std::printf("  relative energy difference to newton %.2e\n", difference);
  EXPECT_LE(difference, 1e-8);
  for (std::size_t k = 1; k + 1 < c.cg_shells.size(); ++k) {
    const double distance = rigid_freedom ? aligned_distance(c.cg_shells[k], c.newton_shells[k])
                                          : max_vertex_distance(c.cg_shells[k], c.newton_shells[k]);
    EXPECT_LE(distance, 1e-6) << "shell " << k;
    std::printf("  shell %zu: %.2e from newton's\n", k, distance);
  }
}

class NewtonCgSmallScenes : public ::testing::TestWithParam<SmallScene> {};

TEST_P(NewtonCgSmallScenes, AgreesWithNewton) {
  const SmallScene& c = GetParam();
  PathEnergy e = make_energy(c.scene, c.steps);
  expect_converged_like_newton(solve_with_both(c.label, e), c.steps - 1, true);
}

INSTANTIATE_TEST_SUITE_P(Scenes, NewtonCgSmallScenes, ::testing::ValuesIn(small_scenes()),
                         [](const ::testing::TestParamInfo<SmallScene>& p) { return p.param.label; });

// The bumps path has several local minima: with K = 2 and K = 4 newton and
// newton-cg end in different ones (E = 0.076211 vs 0.076082, 0.087554 vs
// 0.087905, both converged); with K = 3 they reach the same one.
TEST(NewtonCgFixedVertices, BumpsAgreeWithNewton) {
  const Scene scene = bundled_scene("bumps/bumps_0.ply", "bumps/bumps_1.ply", "bumps/bumps_fixed.txt");
  PathEnergy e = make_energy(scene, 3);
  expect_converged_like_newton(solve_with_both("bumps K=3, fixed", e), 2, false);
}

// Each interior shell moved by its own rigid motion: the same path up to
// those motions (tolerances as in newton_test).
TEST(NewtonCgRigidMotions, SolutionIndependentOfRigidMotionsOfTheStart) {
  Plate p;
  PathEnergy& e = p.energy;
  std::vector<Vertices> shells = e.shells(p.start);
  Rng rng(21);
  for (int k = 1; k < e.steps(); ++k) shells[k] = random_rigid_motion(rng, 1.0)(shells[k]);
  const SolverOptions o = p.options();
  VectorXd x = p.start, y = e.unknowns(shells);
  const SolverSummary a = solve(e, o, x), b = solve_and_print("plate K=3, moved start", e, o, y);
  ASSERT_EQ(a.status, Status::kConverged) << a.message;
  ASSERT_EQ(b.status, Status::kConverged) << b.message;
  EXPECT_NEAR(b.path_energy, a.path_energy, 1e-10 * a.path_energy);
  const std::vector<Vertices> shells_a = e.shells(x), shells_b = e.shells(y);
  for (int k = 1; k < e.steps(); ++k) EXPECT_LE(aligned_distance(shells_b[k], shells_a[k]), 1e-6) << "shell " << k;
}

// ---------------------------------------------------------------------------
// 4. An indefinite start: the plate (K = 3) from the linear interpolation,
// where the Hessian has negative eigenvalues beyond the (near-zero) rigid
// ones and the first CG direction already has negative curvature.

TEST(NewtonCgIndefinite, FirstStepFollowsNegativeCurvatureToTheBoundary) {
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

  VectorXd x = start;
  const SolverSummary s = solve_and_print("plate K=3, indefinite start", e, tight_options(e, start, Backend::kNewtonCG), x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  print_counts(s);
  // The solver's first iteration worked in that region (so with that step).
  ASSERT_GE(s.history.size(), 2u);
  EXPECT_NEAR(s.history[1].step_length, radius, 1e-12 * radius);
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
// 6. The solver interface

TEST(NewtonCgInterface, IterationLimitStopsWithTheIterate) {
  Plate p;
  for (int limit : {0, 1, 3}) {
    SCOPED_TRACE(limit);
    SolverOptions o = p.options();
    o.max_iterations = limit;
    VectorXd x = p.start;
    const SolverSummary s = solve(p.energy, o, x);
    EXPECT_EQ(s.status, Status::kMaxIterations);
    EXPECT_EQ(s.iterations, limit);
    EXPECT_TRUE(counts_consistent(s, 2));
    EXPECT_NEAR(s.path_energy, p.energy.energy(x), 1e-13 * s.path_energy);
    if (limit == 0) {
      EXPECT_EQ(x, p.start);
    }
    if (limit == 3) {
      EXPECT_LT(s.path_energy, p.energy.energy(p.start));
    }
  }
}

// The callback sees every record and false stops after that iteration, with
// the iterate of a solve limited to as many iterations.
TEST(NewtonCgInterface, ProgressCallbackInterrupts) {
  Plate p;
  constexpr int kStopAt = 2;
  int calls = 0;
  SolverOptions o = p.options();
  o.progress = [&calls](const IterationRecord& r) {
    ++calls;
    return r.iteration < kStopAt;
  };
  VectorXd x = p.start;
  const SolverSummary s = solve(p.energy, o, x);
  EXPECT_EQ(s.status, Status::kInterrupted);
  EXPECT_EQ(s.iterations, kStopAt);
  EXPECT_EQ(calls, kStopAt + 1);
  EXPECT_TRUE(counts_consistent(s, 2));
  SolverOptions limited = p.options();
  limited.max_iterations = kStopAt;
  VectorXd y = p.start;
  const SolverSummary l = solve(p.energy, limited, y);
  EXPECT_EQ(l.status, Status::kMaxIterations);
  EXPECT_EQ(x, y);

  o.progress = [](const IterationRecord&) { return false; };
  x = p.start;
  const SolverSummary at_start = solve(p.energy, o, x);
  EXPECT_EQ(at_start.status, Status::kInterrupted);
  EXPECT_EQ(at_start.iterations, 0);
  EXPECT_EQ(x, p.start);
}

// A vertex of a face of shell 2 moved to the midpoint of the opposite edge:
// the triangle is degenerate (det A = 0), E = +inf.
TEST(NewtonCgInterface, CollapsedStartThrows) {
  Plate p;
  std::vector<Vertices> shells = p.energy.shells(p.start);
  const auto face = p.energy.topology().faces.row(5);
  shells[2].row(face[0]) = 0.5 * (shells[2].row(face[1]) + shells[2].row(face[2]));
  VectorXd x = p.energy.unknowns(shells);
  ASSERT_FALSE(std::isfinite(p.energy.energy(x)));
  const VectorXd degenerate = x;
  EXPECT_THROW(solve(p.energy, p.options(), x), InputError);
  EXPECT_EQ(x, degenerate);
}

// K = 1: no unknowns, converged at once.
TEST(NewtonCgSingleStep, NoUnknownsConvergeAtOnce) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 1);
  VectorXd x = e.linear_interpolation();
  SolverOptions o;
  o.backend = Backend::kNewtonCG;
  o.threads = 1;
  const SolverSummary s = solve(e, o, x);
  EXPECT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_EQ(s.iterations, 0);
}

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
  // The last trial was rejected (its record repeats the one before), well before the iteration limit.
  EXPECT_LT(s.iterations, 100);
  ASSERT_GE(s.history.size(), 2u);
  EXPECT_EQ(s.history.back().path_energy, s.history[s.history.size() - 2].path_energy);
  EXPECT_EQ(s.history.back().gradient_norm, s.history[s.history.size() - 2].gradient_norm);
}

}  // namespace
}  // namespace shellnewton
