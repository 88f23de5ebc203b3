// The ipopt backend (src/solvers/ipopt.cpp) through solve(): on scenes with
// fixed vertices it reaches a tight tolerance and agrees with the newton
// backend; its gauge keeps each shell aligned with the start; Ipopt option
// pass-through and its errors; inertia corrections on an indefinite start
// (with the exact Hessian throughout), and the Hessian phases: projected
// there, exact in the superlinear tail, to the same limit with fewer
// factorisations. (The interface every backend shares, rigid motions of the
// start and the small scenes included, is tested in backend_interface_test.)
//
// Every solve runs on one thread; random starts and motions have fixed seeds.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <cmath>
#include <cstdio>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <utility>
#include <vector>

#include "solver_support.h"
#include "solvers/indefiniteness_probe.h"
#include "solvers/monitor.h"

namespace shellnewton {
namespace {

using namespace test_support;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::VectorXd;

// The tight tolerance (solver_support.h) is reached by Ipopt on every scene
// here: its last steps are quadratic, e.g. 9.9e-6 → 3.5e-9 on the plate.

// The summary agrees with its history and with ipopt's counts
// (counts_consistent), and x holds its end state.
::testing::AssertionResult consistent(const SolverSummary& s, const PathEnergy& e, const VectorXd& x) {
  const ::testing::AssertionResult counts = counts_consistent(s, e.steps() - 1);
  return counts ? holds_the_end_state(s, e, x) : counts;
}

// Both backends converge from `start`; E agrees within 1e-8 relative and
// every interior shell within 1e-6 after rigid alignment.
void expect_agrees_with_newton(const std::string& label, PathEnergy& e, const VectorXd& start) {
  VectorXd x = start, y = start;
  const SolverSummary s = solve_and_print(label + " ipopt", e, tight_options(e, start, Backend::kIpopt), x);
  const SolverSummary n = solve_and_print(label + " newton", e, tight_options(e, start, Backend::kNewton), y);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_EQ(n.status, Status::kConverged) << n.message;
  std::printf("ipopt: %d iterations, %ld factorisations, %ld inertia corrections; newton: %d iterations, %ld "
              "factorisations\n",
              s.iterations, s.factorizations, s.inertia_corrections, n.iterations, n.factorizations);
  EXPECT_EQ(s.backend, Backend::kIpopt);
  EXPECT_LE(s.gradient_norm, s.gradient_tolerance);
  EXPECT_TRUE(consistent(s, e, x));
  EXPECT_NEAR(s.path_energy, n.path_energy, 1e-8 * n.path_energy);
  const std::vector<Vertices> a = e.shells(x), b = e.shells(y);
  for (std::size_t k = 1; k + 1 < a.size(); ++k) {
    std::printf("shell %zu: aligned distance %.3e\n", k, aligned_distance(a[k], b[k]));
    EXPECT_LE(aligned_distance(a[k], b[k]), 1e-6) << "shell " << k;
  }
}

// ---------------------------------------------------------------------------
// 1. Convergence and agreement with newton

// Fixed vertices: three or more non-collinear ones pin every shell (no gauge),
// one leaves the rotations about it (3 constraints per shell), two the
// rotation about their axis (1 constraint per shell).
struct FixedCase {
  std::string label;
  Scene scene;
  int steps = 0;
};

void PrintTo(const FixedCase& c, std::ostream* os) { *os << c.label; }

Scene plate_fixed_at(std::vector<int> fixed) {
  Scene s = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  s.fixed = std::move(fixed);
  return s;
}

class IpoptFixedVertices : public ::testing::TestWithParam<FixedCase> {};

TEST_P(IpoptFixedVertices, ReachesTheToleranceAndAgreesWithNewton) {
  const FixedCase& c = GetParam();
  PathEnergy e = make_energy(c.scene, c.steps);
  expect_agrees_with_newton(c.label, e, e.linear_interpolation());
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, IpoptFixedVertices,
    ::testing::Values(FixedCase{"bumps_fixed_K3", bundled_scene("bumps/bumps_0.ply", "bumps/bumps_1.ply",
                                                                "bumps/bumps_fixed.txt"), 3},
                      FixedCase{"plate_one_fixed_K3", plate_fixed_at({60}), 3},
                      FixedCase{"plate_two_fixed_K3", plate_fixed_at({0, 120}), 3}),
    [](const ::testing::TestParamInfo<FixedCase>& c) { return c.param.label; });

// ---------------------------------------------------------------------------
// 2. The gauge

class IpoptGauge : public ::testing::Test {
 protected:
  Scene scene_ = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy energy_ = make_energy(scene_, 3);
};

// The rotation constraints are the stationarity condition of the Kabsch
// alignment onto the start, the translation ones fix the centroid: the best
// rigid motion of each solution shell onto its start shell is the identity.
TEST_F(IpoptGauge, EveryShellStaysAlignedWithTheStart) {
  const VectorXd start = energy_.linear_interpolation();
  VectorXd x = start;
  const SolverSummary s = solve(energy_, tight_options(energy_, start, Backend::kIpopt), x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  const std::vector<Vertices> from = energy_.shells(start), to = energy_.shells(x);
  for (std::size_t k = 1; k + 1 < to.size(); ++k) {
    const Alignment a = kabsch(to[k], from[k]);
    std::printf("shell %zu: |R - I| = %.3e, |t| = %.3e, moved by up to %.3f\n", k,
                (a.rotation - Mat3::Identity()).norm(), a.translation.norm(), max_vertex_distance(to[k], from[k]));
    EXPECT_LE((a.rotation - Mat3::Identity()).norm(), 1e-9) << "shell " << k;
    EXPECT_LE(a.translation.norm(), 1e-9) << "shell " << k;
    EXPECT_GT(max_vertex_distance(to[k], from[k]), 0.1) << "shell " << k;  // the shells did move
  }
}

// ---------------------------------------------------------------------------
// 3. The solver interface

class IpoptInterface : public ::testing::Test {
 protected:
  Scene scene_ = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy energy_ = make_energy(scene_, 3);
  VectorXd start_ = energy_.linear_interpolation();

  SolverOptions options() const { return tight_options(energy_, start_, Backend::kIpopt); }
};

// ---------------------------------------------------------------------------
// 4. Ipopt options

TEST_F(IpoptInterface, IpoptsOwnOptionsOverrideOurs) {
  SolverOptions o = options();
  o.ipopt_options = {{"max_iter", "3"}};  // an integer, after shellnewton's max_iter = max_iterations
  VectorXd x = start_;
  const SolverSummary s = solve(energy_, o, x);
  EXPECT_EQ(s.status, Status::kMaxIterations) << s.message;
  EXPECT_EQ(s.iterations, 3);
}

// With its own tolerance loosened (a number), Ipopt declares success before
// ‖∇E‖ reaches ours: that is not convergence.
TEST_F(IpoptInterface, IpoptsOwnSuccessIsNotConvergence) {
  SolverOptions o = options();
  o.ipopt_options = {{"tol", "1e-2"}};
  VectorXd x = start_;
  const SolverSummary s = solve(energy_, o, x);
  EXPECT_EQ(s.status, Status::kError) << s.message;
  EXPECT_NE(s.message.find("Solve_Succeeded"), std::string::npos) << s.message;
  EXPECT_GT(s.gradient_norm, o.gradient_tolerance);
  EXPECT_TRUE(consistent(s, energy_, x));
}

// Ipopt prints nothing by default; print_level (an integer) brings its log back.
TEST_F(IpoptInterface, SilentUnlessPrintLevelIsGiven) {
  SolverOptions o = options();
  o.max_iterations = 2;
  VectorXd x = start_;
  ::testing::internal::CaptureStdout();
  solve(energy_, o, x);
  const std::string silent = ::testing::internal::GetCapturedStdout();
  o.ipopt_options = {{"print_level", "5"}};
  x = start_;
  ::testing::internal::CaptureStdout();
  solve(energy_, o, x);
  const std::string verbose = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(silent, "");
  EXPECT_NE(verbose.find("iter    objective"), std::string::npos) << verbose.substr(0, 2000);
}

// A string option naming a linear solver this Ipopt lacks fails before the
// first iteration, instead of falling back to MUMPS.
TEST_F(IpoptInterface, UnavailableLinearSolverThrows) {
  SolverOptions o = options();
  o.ipopt_options = {{"linear_solver", "ma27"}};
  VectorXd x = start_;
  try {
    solve(energy_, o, x);
    ADD_FAILURE() << "no exception";
  } catch (const InputError& error) {
    std::printf("%s\n", error.what());
    const std::string what = error.what();
    EXPECT_NE(what.find("MA27 not available"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  EXPECT_EQ(x, start_);
}

TEST_F(IpoptInterface, UnknownOptionsAndBadValuesThrowBeforeSolving) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"no_such_option", "1"},       {"max_iter", "three"},      {"max_iter", "-1"},  {"max_iter", "2.5"},
      {"tol", "0"},                  {"tol", "1e-8x"},           {"mu_strategy", "sideways"},
  };
  for (const auto& [name, value] : bad) {
    SCOPED_TRACE(name + "=" + value);
    SolverOptions o = options();
    int records = 0;
    o.progress = [&records](const IterationRecord&) { return ++records > 0; };
    o.ipopt_options = {{name, value}};
    VectorXd x = start_;
    try {
      solve(energy_, o, x);
      ADD_FAILURE() << "no exception";
    } catch (const InputError& error) {
      const std::string what = error.what();
      std::printf("%s\n", what.c_str());
      EXPECT_NE(what.find("'" + name + "'"), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
    EXPECT_EQ(records, 0);
    EXPECT_EQ(x, start_);
  }
}

// ---------------------------------------------------------------------------
// 5. An indefinite start (the set-up of newton_test): Ipopt must regularise
// the Hessian for the right inertia, and needs no regularisation at the end.

TEST(IpoptIndefinite, IndefiniteStartNeedsInertiaCorrections) {
  const Scene scene = pinned_plate();  // no gauge
  PathEnergy e = make_energy(scene, 3);
  VectorXd x = perturbed_interpolation(e, scene, 0.1, 51);
  ASSERT_LT(smallest_eigenvalue(e, x), 0.0);

  SolverOptions o = tight_options(e, x, Backend::kIpopt);
  o.ipopt_options = {{"shellnewton_hessian", "exact"}};  // the projected phase would need no correction
  const SolverSummary s = solve_and_print("plate K=3, indefinite start", e, o, x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_GE(s.history.size(), 2u);
  EXPECT_GT(s.history[1].regularization, 0.0);
  EXPECT_GT(s.inertia_corrections, 0);
  long regularised = 0;
  for (const IterationRecord& r : s.history) regularised += r.regularization > 0;
  EXPECT_EQ(s.inertia_corrections, regularised);
  EXPECT_GT(s.factorizations, s.iterations);  // the corrections refactorise
  EXPECT_EQ(s.history.back().regularization, 0.0);
  EXPECT_GT(smallest_eigenvalue(e, x), 0.0);
  EXPECT_TRUE(consistent(s, e, x));
}

// ---------------------------------------------------------------------------
// 6. The Hessian phases: projected (with the shift β = 1e-8 max |diag H|)
// far from the minimiser, exact near it.

class IpoptHessianPhases : public ::testing::Test {
 protected:
  void SetUp() override {
    start_ = perturbed_interpolation(energy_, scene_, 0.1, 51);  // as IpoptIndefinite
  }
  SolverSummary solve_with(const std::string& hessian, VectorXd& x) {
    SolverOptions o = tight_options(energy_, start_, Backend::kIpopt);
    if (!hessian.empty()) o.ipopt_options = {{"shellnewton_hessian", hessian}};
    x = start_;
    return solve_and_print("plate K=3, indefinite start, Hessian " + (hessian.empty() ? "default" : hessian), energy_,
                           o, x);
  }
  Scene scene_ = pinned_plate();  // no gauge
  PathEnergy energy_ = make_energy(scene_, 3);
  VectorXd start_;
};

// The first step is on the projected Hessian: its shift is β at the start
// and no inertia correction is needed, where the exact Hessian needs one
// (IpoptIndefinite). The last steps are on the exact Hessian (no shift at
// all) and converge superlinearly; the limit is the exact-Hessian run's,
// which needs more factorisations. Every indefinite exact Hessian on the
// way was caught by the probe (it ran, rejected some, and no step needed an
// inertia correction), so there is one factorisation per iteration.
TEST_F(IpoptHessianPhases, ProjectedFarFromTheMinimiserExactNearIt) {
  Eigen::SparseMatrix<double> projected;
  energy_.projected_hessian(start_, projected);
  const double beta = 1e-8 * projected.diagonal().cwiseAbs().maxCoeff();
  ASSERT_LT(smallest_eigenvalue(energy_, start_), 0.0);

  VectorXd x, y;
  const SolverSummary s = solve_with("", x);
  const SolverSummary exact = solve_with("exact", y);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_EQ(exact.status, Status::kConverged) << exact.message;
  EXPECT_TRUE(consistent(s, energy_, x));
  std::printf("projected then exact: %d iterations, %ld factorisations, %ld inertia corrections; exact: %d, %ld, %ld\n",
              s.iterations, s.factorizations, s.inertia_corrections, exact.iterations, exact.factorizations,
              exact.inertia_corrections);
  ASSERT_GE(s.history.size(), 4u);
  EXPECT_NEAR(s.history[1].regularization, beta, 1e-12 * beta);
  EXPECT_LT(s.factorizations, exact.factorizations);
  EXPECT_GT(s.krylov_iterations, 0);
  EXPECT_GT(s.hessian_evaluations, s.iterations);
  EXPECT_EQ(s.inertia_corrections, 0);
  EXPECT_EQ(s.factorizations, s.iterations);
  const std::size_t last = s.history.size() - 1;
  for (std::size_t k = last - 1; k <= last; ++k) EXPECT_EQ(s.history[k].regularization, 0.0) << "iteration " << k;
  // Superlinear: the last exact steps cut ‖∇E‖ by more than 100 each; the
  // projected steps here cut it by 3 to 5.
  for (std::size_t k = last - 1; k <= last; ++k)
    EXPECT_LT(s.history[k].gradient_norm, 1e-2 * s.history[k - 1].gradient_norm) << "iteration " << k;
  EXPECT_NEAR(s.path_energy, exact.path_energy, 1e-10 * exact.path_energy);
  const std::vector<Vertices> a = energy_.shells(x), b = energy_.shells(y);
  for (std::size_t k = 1; k + 1 < a.size(); ++k) EXPECT_LE(max_vertex_distance(a[k], b[k]), 1e-6) << "shell " << k;
}

// shellnewton_hessian is checked like Ipopt's own string options, before
// anything is solved; both of its values are accepted.
TEST_F(IpoptInterface, HessianOptionValueIsChecked) {
  SolverOptions o = options();
  for (const char* valid : {"projected-then-exact", "exact"}) {
    o.ipopt_options = {{"shellnewton_hessian", valid}};
    EXPECT_EQ(o.validate(), "") << valid;
  }
  o.ipopt_options = {{"shellnewton_hessian", "projected"}};
  const std::string why = o.validate();
  std::printf("%s\n", why.c_str());
  EXPECT_NE(why.find("'shellnewton_hessian' (expected one of projected-then-exact exact)"), std::string::npos) << why;
  VectorXd x = start_;
  EXPECT_THROW(solve(energy_, o, x), InputError);
  EXPECT_EQ(x, start_);
}

// ---------------------------------------------------------------------------
// 7. The indefiniteness probe (solvers/indefiniteness_probe.h), which keeps
// indefinite exact Hessians away from Ipopt: it finds the negative curvature
// of an indefinite Hessian, and cannot claim any for a definite one (nor for
// the rigid modes of free shells, which it projects out).

// Whether the probe calls the exact Hessian of `e` at x indefinite.
bool probe_says_indefinite(PathEnergy& e, const VectorXd& x) {
  SolverOptions o;
  o.backend = Backend::kIpopt;
  SolverSummary summary;
  detail::SolveMonitor monitor(e, o, summary);
  Eigen::SparseMatrix<double> upper;
  VectorXd gradient;
  EXPECT_TRUE(std::isfinite(monitor.hessian(x, upper, gradient)));
  detail::IndefinitenessProbe probe(e.hessian_pattern(), e.steps() - 1, e.fixed_vertices().empty(), 1);
  const bool indefinite = probe.indefinite(monitor, upper, x, gradient);
  EXPECT_GT(summary.krylov_iterations, 0);
  EXPECT_LE(summary.krylov_iterations, detail::IndefinitenessProbe::kMaxIterations);
  return indefinite;
}

TEST(IndefinitenessProbe, FindsNegativeCurvatureAndNoneAtAMinimiser) {
  const Scene scene = pinned_plate();
  PathEnergy e = make_energy(scene, 3);
  ASSERT_FALSE(e.fixed_vertices().empty());
  const VectorXd start = perturbed_interpolation(e, scene, 0.1, 51);
  ASSERT_LT(smallest_eigenvalue(e, start), 0.0);
  EXPECT_TRUE(probe_says_indefinite(e, start));

  VectorXd x = start;
  ASSERT_EQ(solve(e, tight_options(e, start, Backend::kNewton), x).status, Status::kConverged);
  ASSERT_GT(smallest_eigenvalue(e, x), 0.0);
  EXPECT_FALSE(probe_says_indefinite(e, x));
}

// The smallest eigenvalue of the dense Hessian on the complement of the
// interior shells' rigid motions at x (translations e_c, rotations e_c × p).
double smallest_eigenvalue_without_rigid_modes(const PathEnergy& e, const VectorXd& x) {
  const Eigen::Index n = x.size(), points = e.num_free_vertices(), shells = e.steps() - 1;
  MatrixXd modes = MatrixXd::Zero(n, 6 * shells);
  for (Eigen::Index k = 0; k < shells; ++k)
    for (Eigen::Index j = 0; j < points; ++j) {
      const Eigen::Vector3d p = x.segment<3>(3 * (k * points + j));
      for (int c = 0; c < 3; ++c) {
        modes(3 * (k * points + j) + c, 6 * k + c) = 1.0;
        modes.block<3, 1>(3 * (k * points + j), 6 * k + 3 + c) = Eigen::Vector3d::Unit(c).cross(p);
      }
    }
  const MatrixXd q = Eigen::HouseholderQR<MatrixXd>(modes).householderQ();
  const MatrixXd complement = q.rightCols(n - 6 * shells);
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  const MatrixXd dense = MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
  const MatrixXd restricted = complement.transpose() * dense * complement;
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(restricted, Eigen::EigenvaluesOnly).eigenvalues()[0];
}

// Near the minimiser of the free sphere pair the Hessian is indefinite only
// through the rigid modes (their Rayleigh quotients are O(‖∇E‖) of either
// sign): without their projection the probe calls it indefinite.
TEST(IndefinitenessProbe, IgnoresTheRigidModesOfFreeShells) {
  const SmallScene sphere = small_scenes()[2];
  PathEnergy e = make_energy(sphere.scene, sphere.steps);
  ASSERT_TRUE(e.fixed_vertices().empty());
  VectorXd x = e.linear_interpolation();
  ASSERT_EQ(solve(e, tight_options(e, x, Backend::kNewton), x).status, Status::kConverged);
  Rng rng(52);
  const double edge = mean_edge_length(sphere.scene.topology, sphere.scene.start);
  const VectorXd near = x + random_vector(rng, x.size(), 1e-3 * edge);
  ASSERT_LT(smallest_eigenvalue(e, near), 0.0);
  ASSERT_GT(smallest_eigenvalue_without_rigid_modes(e, near), 0.0);
  EXPECT_FALSE(probe_says_indefinite(e, near));
}
}  // namespace
}  // namespace shellnewton
