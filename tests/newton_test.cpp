// The line-search Newton backend (src/solvers/newton.cpp) through solve()
// (include/shellnewton/solver.h): convergence to a tight tolerance with a
// quadratic tail, reversal symmetry of a mirror-symmetric scene, the default
// options, an indefinite start, and the round-off floor. (The interface every
// backend shares, rigid motions of the start included, is tested in
// backend_interface_test.)
//
// Every solve runs on one thread (ctest runs two test processes at once);
// random starts and motions have fixed seeds.

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <utility>
#include <vector>

#include "solver_support.h"

namespace shellnewton {

namespace {

using namespace test_support;
using test_support::MatrixXd;
using test_support::VectorXd;
using kernels::Mat3;
using kernels::Vec3;


// The reflection through the plane z = 0: negating a coordinate is exact.
Vertices mirrored(const Vertices& v) {
  Vertices out = v;
  out.col(2) = -out.col(2);
  return out;
}

// A shell and its mirror image through z = 0 (see section 2).
Scene mirror_scene(const std::string& name, const Mesh& shell) {
  return {name + " -> its mirror", build_topology(shell.faces, static_cast<int>(shell.vertices.rows()), name),
          shell.vertices, mirrored(shell.vertices), {}};
}

// The unit plate arched along x: z = 0.3 · 4x(1 − x).
Mesh arched_plate() {
  Mesh m = test_support::load_mesh("plate/plate121.ply");
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    m.vertices(v, 2) = 1.2 * m.vertices(v, 0) * (1.0 - m.vertices(v, 0));
  return m;
}

Scene reversed(const Scene& s) { return {s.name + " (reversed)", s.topology, s.end, s.start, s.fixed}; }

// ---------------------------------------------------------------------------
// Judging a solve (decreases_monotonically, counts_consistent: solver_support.h)

// Quadratic convergence in the last step g_{n−1} → g_n of a converged solve:
// order p = log(g_n / g_{n−1}) / log(g_{n−1} / g_{n−2}) >= 1.8, or
// g_n <= C g_{n−1}² with C <= 100 (these scenes are of unit size with
// λ = μ = 1). An exact Newton step (eigen-decomposed Hessian, its rigid null
// space dropped) measured p = 2.9 to 6.6 and C = 0.25 to 5 from the same
// iterates; a shift that decays geometrically instead of with ‖∇E‖ gives
// linear convergence at the rate shift / λ_min: p ~ 1.3 to 1.6, C ~ 500 to
// 1100. If g_n is at the round-off floor the estimates are pessimistic.
constexpr double kMinOrder = 1.8;
constexpr double kMaxQuadraticConstant = 100.0;

::testing::AssertionResult converges_quadratically(const SolverSummary& s) {
  const std::size_t n = s.history.size();
  if (n < 3) return ::testing::AssertionFailure() << "too few iterations to judge (" << n - 1 << ")";
  const double g2 = s.history[n - 3].gradient_norm, g1 = s.history[n - 2].gradient_norm,
               g0 = s.history[n - 1].gradient_norm;
  const double order = std::log(g0 / g1) / std::log(g1 / g2), constant = g0 / (g1 * g1);
  std::printf("last steps |g| %.3e -> %.3e -> %.3e: order %.2f, constant %.3g\n", g2, g1, g0, order, constant);
  if (order >= kMinOrder || constant <= kMaxQuadraticConstant) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "linear tail: |g| " << g2 << " -> " << g1 << " -> " << g0 << " (order "
                                       << order << " < " << kMinOrder << ", |g_n| / |g_{n-1}|^2 = " << constant
                                       << " > " << kMaxQuadraticConstant << "), shifts "
                                       << s.history[n - 2].regularization << ", "
                                       << s.history[n - 1].regularization;
}

// ---------------------------------------------------------------------------
// 1. Convergence to a tight tolerance

struct ConvergenceCase {
  std::string label, start, end, fixed_file;
  int steps = 0;
  bool quadratic_tail = true;  // whether the tail is checked for quadratic convergence
};

void PrintTo(const ConvergenceCase& c, std::ostream* os) { *os << c.label; }

class NewtonConvergence : public ::testing::TestWithParam<ConvergenceCase> {};

TEST_P(NewtonConvergence, ConvergesQuadraticallyToATightTolerance) {
  const ConvergenceCase& c = GetParam();
  const Scene scene = bundled_scene(c.start, c.end, c.fixed_file);
  PathEnergy e = make_energy(scene, c.steps);
  VectorXd x = e.linear_interpolation();
  const SolverOptions o = tight_options(e, x);
  const SolverSummary s = solve_and_print(c.label, e, o, x);

  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_EQ(s.backend, Backend::kNewton);
  EXPECT_LE(s.gradient_norm, o.gradient_tolerance);
  EXPECT_EQ(s.gradient_tolerance, o.gradient_tolerance);
  EXPECT_TRUE(s.paper_criterion_met);
  EXPECT_TRUE(decreases_monotonically(s));
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1));
  if (c.quadratic_tail) {
    EXPECT_TRUE(converges_quadratically(s));
  }
  // x holds the reported minimiser.
  EXPECT_NEAR(e.energy(x), s.path_energy, 1e-13 * s.path_energy);
  EXPECT_NEAR(gradient_norm(e, x), s.gradient_norm, 1e-12 * s.initial_gradient_norm);
  EXPECT_LT(s.path_energy, s.history.front().path_energy);
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, NewtonConvergence,
    ::testing::Values(ConvergenceCase{"plate_K2", "plate/plate121.ply", "plate/plate121_rolledA.ply", "", 2},
                      ConvergenceCase{"plate_K4", "plate/plate121.ply", "plate/plate121_rolledA.ply", "", 4},
                      // Its interior shells crumple (near-coincident vertices): the last
                      // steps reduce |g| by only ~2e-3 each (C ~ 800), though the shift is
                      // down to 7e-7; it still converges to the round-off floor.
                      ConvergenceCase{"double_square_K3", "simple/double_square.ply",
                                      "simple/double_square_bent.ply", "", 3, false},
                      // K = 4 stalls at |g| ~ 12: two faces of the middle shell fold onto
                      // each other, where the averaged edge normal is singular.
                      ConvergenceCase{"hemisphere_fixed_K2", "hemisphere/hemisphere_0.ply",
                                      "hemisphere/hemisphere_1.ply", "hemisphere/hemisphere_fixed.txt", 2},
                      // Badly conditioned (C grows like |∇³E| ‖H⁻¹‖²): its unshifted final
                      // steps measure 3.6e-4 → 1.6e-6 → 7.0e-10 (p = 2.0, then 1.44 with
                      // C = 262), the last one landing on the floor 2.2e-13; the tail is
                      // superlinear but not within the bound above.
                      ConvergenceCase{"bumps_fixed_K4", "bumps/bumps_0.ply", "bumps/bumps_1.ply",
                                      "bumps/bumps_fixed.txt", 4, false}),
    [](const ::testing::TestParamInfo<ConvergenceCase>& param) { return param.param.label; });

// ---------------------------------------------------------------------------
// 2. Reversal of a mirror-symmetric scene
//
// W is not symmetric (W[M̄, M] ≠ W[M, M̄]), so E(A → B) ≠ E(B → A) in
// general. But W is invariant under a reflection R applied to both shells:
// the metrics are, and the discrete second fundamental form of each shell
// changes sign (normals N → −R N, edges e → R e), so ‖B − B̄‖ does not. For
// B = R A, R maps each path A = M_0, …, M_K = B onto R M_0 = B, …, R M_K =
// R² A = A, a path B → A of the same energy, and back: the minima are equal,
// E(A → B) = E(B → A), with minimiser R M_k. Here R is z → −z, exact in
// floating point; the linear interpolation B → A is the mirror of A → B and
// the iteration commutes with R, so both solves agree to round-off.

struct Reversal {
  SolverSummary forward, backward;
  std::vector<Vertices> forward_shells, backward_shells;
};

Reversal solve_both_ways(const Scene& scene, int steps) {
  PathEnergy forward = make_energy(scene, steps), backward = make_energy(reversed(scene), steps);
  VectorXd x = forward.linear_interpolation(), y = backward.linear_interpolation();
  // One tolerance for both, from the forward start.
  const SolverOptions o = tight_options(forward, x);
  Reversal r{solve_and_print(scene.name, forward, o, x), solve_and_print(scene.name + " reversed", backward, o, y),
             {}, {}};
  r.forward_shells = forward.shells(x);
  r.backward_shells = backward.shells(y);
  return r;
}

// Shell k of B → A is the mirror of shell k of A → B (up to a rigid motion without fixed vertices).
void expect_mirrored_paths(const Reversal& r, bool rigid_freedom) {
  ASSERT_EQ(r.forward.status, Status::kConverged) << r.forward.message;
  ASSERT_EQ(r.backward.status, Status::kConverged) << r.backward.message;
  const double difference = std::abs(r.backward.path_energy - r.forward.path_energy) / r.forward.path_energy;
  EXPECT_LE(difference, 1e-9) << "E(A -> B) = " << r.forward.path_energy << ", E(B -> A) = " << r.backward.path_energy;
  std::printf("E(A -> B) = %.15g, E(B -> A) = %.15g, relative difference %.2e\n", r.forward.path_energy,
              r.backward.path_energy, difference);
  for (std::size_t k = 1; k + 1 < r.forward_shells.size(); ++k) {
    const Vertices mirror = mirrored(r.forward_shells[k]);
    const double distance = rigid_freedom ? aligned_distance(mirror, r.backward_shells[k])
                                          : max_vertex_distance(mirror, r.backward_shells[k]);
    EXPECT_LE(distance, 1e-6) << "shell " << k;
    std::printf("shell %zu: mirrored forward and backward shells %.2e apart\n", k, distance);
  }
}

// The bundled pair is a hemisphere and its mirror through the rim plane; the
// fixed rim lies in that plane, so R fixes it.
TEST(NewtonReversal, MirroredHemisphereWithFixedRim) {
  const Scene scene = bundled_scene("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply",
                                    "hemisphere/hemisphere_fixed.txt");
  ASSERT_TRUE(scene.end == mirrored(scene.start)) << "hemisphere_1 is not the mirror image of hemisphere_0";
  for (int v : scene.fixed) ASSERT_EQ(scene.start(v, 2), 0.0) << "fixed vertex " << v << " off the mirror plane";
  expect_mirrored_paths(solve_both_ways(scene, 2), false);
}

// An arched plate flipping through the flat one, no fixed vertices. (The
// bundled bent double square flipped this way crumples instead: its
// interior shells fold up and the solve stalls, in both directions alike.)
TEST(NewtonReversal, MirroredArchedPlate) {
  expect_mirrored_paths(solve_both_ways(mirror_scene("arched plate", arched_plate()), 3), true);
}

// The control: without the symmetry the two directions differ.
TEST(NewtonReversal, AsymmetricSceneDiffers) {
  const Reversal r = solve_both_ways(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 2);
  ASSERT_EQ(r.forward.status, Status::kConverged) << r.forward.message;
  ASSERT_EQ(r.backward.status, Status::kConverged) << r.backward.message;
  const double difference = std::abs(r.backward.path_energy - r.forward.path_energy) / r.forward.path_energy;
  std::printf("flat -> rolled %.15g, rolled -> flat %.15g: relative difference %.3g\n", r.forward.path_energy,
              r.backward.path_energy, difference);
  EXPECT_GT(difference, 1e-3);
}

// ---------------------------------------------------------------------------
// 3. The default options (the interface every backend shares is tested in
// backend_interface_test)

// They select newton and, by a negative tolerance, the paper's criterion
// ‖∇E‖² < 1e-8·K·n.
TEST(NewtonDefaults, DefaultToleranceIsThePapers) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 3);
  SolverOptions o;
  o.threads = 1;
  VectorXd x = e.linear_interpolation();
  const SolverSummary s = solve(e, o, x);
  EXPECT_EQ(s.backend, Backend::kNewton);
  EXPECT_DOUBLE_EQ(s.gradient_tolerance, 1e-4 * std::sqrt(3.0 * e.num_vertices()));
  EXPECT_EQ(s.gradient_tolerance, paper_gradient_tolerance(e));
  EXPECT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_TRUE(s.paper_criterion_met);
  EXPECT_LT(s.gradient_norm * s.gradient_norm, 1e-8 * 3.0 * e.num_vertices());
}

// ---------------------------------------------------------------------------
// 4. An indefinite start
//
// Fixed vertices remove the rigid null space, so at the minimiser the
// Hessian is positive definite and the shift must return to 0: the solve
// starts on the projected Hessian and ends on the exact one, unshifted.

constexpr double kNoise = 0.1;  // 0.3 and 0.5 stall far from the minimum within 100 iterations

TEST(NewtonIndefinite, IndefiniteStartConvergesAndTheShiftVanishes) {
  const Scene scene = pinned_plate();
  PathEnergy e = make_energy(scene, 3);
  VectorXd x = perturbed_interpolation(e, scene, kNoise, 51);
  ASSERT_TRUE(std::isfinite(e.energy(x)));

  const double at_start = smallest_eigenvalue(e, x);
  EXPECT_LT(at_start, 0.0);

  const SolverSummary s = solve_and_print("plate K=3, indefinite start", e, tight_options(e, x), x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_GE(s.history.size(), 2u);
  EXPECT_GT(s.history[1].regularization, 0.0);
  // No shift is needed at the minimiser, so none that matters may be left at
  // the end: only the floor at the exact Hessian's resolution (1e-12 max |diag H|).
  const double at_end = smallest_eigenvalue(e, x);
  std::printf("smallest Hessian eigenvalue %.3e at the start, %.3e at the end; last shift %.3e\n", at_start, at_end,
              s.history.back().regularization);
  EXPECT_GT(at_end, 0.0);
  EXPECT_LT(s.history.back().regularization, 1e-8 * at_end);
  // With fixed vertices exact steps carry only that floor, so the shift β marks the
  // projected phase, which the solve starts in; and the only factorisations
  // that fail are exact Hessians found indefinite, each replaced by one
  // projected Hessian that factorises at once: at most one factorisation
  // per Hessian, fewer when CG on a reused factorisation did the solve.
  EXPECT_LE(s.factorizations, s.hessian_evaluations);
  EXPECT_TRUE(converges_quadratically(s));
  EXPECT_TRUE(decreases_monotonically(s));
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1));
  EXPECT_TRUE(s.paper_criterion_met);
}

// Stiff bending (newton.cpp, "Stiff bending"): on the bumps plate (boundary
// fixed, K = 2) with η = 10 the projected phase stalled (before the stall
// rule: the 200-iteration limit with ‖∇E‖ = 3.5, 6 factorisations); once it
// is detected the shifted exact Hessian takes over (measured: converged in
// 164 iterations, E = 384.62993).
TEST(NewtonStiff, ConvergesOnTheBumpsWithEtaTen) {
  const Scene scene = bundled_scene("bumps/bumps_0.ply", "bumps/bumps_1.ply", "bumps/bumps_fixed.txt");
  PathEnergy e = make_energy(scene, 2, Material{1.0, 1.0, 10.0});
  e.set_threads(2);
  VectorXd x = e.linear_interpolation();
  SolverOptions o;
  o.gradient_tolerance = 1e-7;
  o.max_iterations = 300;
  const SolverSummary s = solve_and_print("bumps K=2, eta 10", e, o, x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_LE(s.gradient_norm, 1e-7);
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1));
}

// ---------------------------------------------------------------------------
// 5. The round-off floor
//
// With tolerance 0 the solve can only end where no step decreases E, which
// solver.h documents as kLineSearchFailed ("no step decreased E (e.g. at
// the round-off floor of ‖∇E‖)"). The plate reaches its floor (‖∇E‖ ~
// 1.6e-14) in 24 iterations.

TEST(NewtonRoundOffFloor, ReportsLineSearchFailureAtTheFloor) {
  const Scene scene = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy e = make_energy(scene, 2);
  VectorXd x = e.linear_interpolation();
  SolverOptions o;
  o.gradient_tolerance = 0.0;
  o.max_iterations = kMaxIterations;
  o.threads = 1;
  const SolverSummary s = solve(e, o, x);
  int unchanged = 0;
  for (std::size_t k = 1; k < s.history.size(); ++k)
    unchanged += s.history[k].path_energy == s.history[k - 1].path_energy;
  std::printf("%s after %d iterations, |g| = %.3e; %d accepted steps left E unchanged\n",
              to_string(s.status).c_str(), s.iterations, s.gradient_norm, unchanged);
  EXPECT_EQ(s.status, Status::kLineSearchFailed) << s.message;
  EXPECT_LT(s.iterations, 40);
  EXPECT_LE(s.gradient_norm, 1e-12);
  EXPECT_TRUE(decreases_monotonically(s));
}

// ---------------------------------------------------------------------------
// 7. Reused factorisations
//
// Most systems are solved by CG preconditioned with an earlier iterate's
// factorisation (newton.cpp, "Reusing factorisations"); the convergence
// tests above show that this keeps the tail quadratic. Here: it does happen,
// and each reused solve is cheap.

TEST(NewtonReuse, AFactorisationServesSeveralIterations) {
  const Scene scene = bundled_scene("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply",
                                    "hemisphere/hemisphere_fixed.txt");
  PathEnergy e = make_energy(scene, 2);
  VectorXd x = e.linear_interpolation();
  const SolverSummary s = solve_and_print("hemisphere K=2", e, tight_options(e, x), x);
  std::printf("%d iterations, %ld factorisations, %ld CG iterations\n", s.iterations, s.factorizations,
              s.krylov_iterations);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_LE(2 * s.factorizations, s.iterations);
  EXPECT_GE(s.krylov_iterations, s.iterations - s.factorizations);
  EXPECT_LE(s.krylov_iterations, 10 * s.iterations);
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1));
}

// A warm start (a path solved on this mesh: SolverOptions::warm_start)
// factorises the exact Hessian first, and its first step solves the
// projected system by CG on that factor; the factor then serves the exact
// systems near the minimiser. A cold start factorises the projected Hessian
// and solves its first system directly.
TEST(NewtonWarmStart, FactorisesTheExactHessianFirst) {
  const Scene scene = bundled_scene("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply",
                                    "hemisphere/hemisphere_fixed.txt");
  PathEnergy e = make_energy(scene, 2);
  VectorXd minimum = e.linear_interpolation();
  const SolverSummary solved = solve(e, tight_options(e, minimum), minimum);
  ASSERT_EQ(solved.status, Status::kConverged) << solved.message;
  // Near the minimiser, a hundredth of the way back to the linear interpolation.
  const VectorXd near = minimum + 1e-2 * (e.linear_interpolation() - minimum);
  const auto run = [&](bool warm, int max_iterations) {
    SolverOptions options = tight_options(e, near);
    options.warm_start = warm;
    options.max_iterations = max_iterations;
    VectorXd x = near;
    const SolverSummary s = solve(e, options, x);
    std::printf("warm start %d, at most %d iterations: %s, %d iterations, %ld factorisations, %ld CG\n", warm,
                max_iterations, to_string(s.status).c_str(), s.iterations, s.factorizations, s.krylov_iterations);
    return s;
  };
  EXPECT_GT(run(true, 1).krylov_iterations, 0) << "the first system by CG on the exact factor";
  EXPECT_EQ(run(false, 1).krylov_iterations, 0) << "the first system by its own factor";
  const SolverSummary warm = run(true, 200), cold = run(false, 200);
  ASSERT_EQ(warm.status, Status::kConverged) << warm.message;
  EXPECT_LE(warm.factorizations, cold.factorizations);
  EXPECT_NEAR(warm.path_energy, solved.path_energy, 1e-12 * solved.path_energy);
}

}  // namespace
}  // namespace shellnewton
