#pragma once
/// @file
/// Helpers shared by the solver tests: scenes (a start and an end shell, fixed
/// vertices), the small scenes every backend is tested on, printing a solve's
/// history, and rigid alignment of shells (Kabsch); judging a solve (E
/// decreasing, the counts of each backend, x holding the end state); the
/// backends as the interface suite sees them (BackendCase) and the
/// agreement with newton every backend is held to.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <Eigen/SparseCore>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "solvers/indefiniteness_probe.h"
#include "test_support.h"

namespace shellnewton {

// Readable failure messages.
inline void PrintTo(Status status, std::ostream* os) { *os << to_string(status); }
inline void PrintTo(Backend backend, std::ostream* os) { *os << to_string(backend); }


namespace test_support {

const Material kMaterial{1.0, 1.0, 1e-3};

// Scenes: a start and an end shell with one connectivity, and fixed vertices

struct Scene {
  std::string name;
  Topology topology;
  Vertices start, end;
  std::vector<int> fixed;
};

inline Scene bundled_scene(const std::string& start, const std::string& end, const std::string& fixed_file = {}) {
  test_support::ShellPair pair = test_support::load_pair(start, end);
  Scene s{pair.name, std::move(pair.topology), std::move(pair.undeformed), std::move(pair.deformed), {}};
  if (!fixed_file.empty())
    s.fixed = read_vertex_indices(test_support::data_path(fixed_file), s.topology.num_vertices);
  return s;
}

inline PathEnergy make_energy(const Scene& s, int steps, const Material& material = kMaterial) {
  PathEnergy e(s.topology, s.start, s.end, steps, material, s.fixed);
  e.set_threads(1);
  return e;
}

inline double gradient_norm(const PathEnergy& e, const VectorXd& x) {
  VectorXd g;
  EXPECT_TRUE(std::isfinite(e.gradient(x, g)));
  return g.norm();
}

// The tight tolerance of the solver tests, relative to ‖∇E‖ at the start.
// Two floors lie below it. The gradient's round-off: with tolerance 0, ‖∇E‖
// stalls at 1e-14 to 2e-13 on the small scenes (1e-16 to 5e-13 of ‖∇E₀‖).
// And a line search comparing energies resolves the Newton decrease
// ~‖∇E‖²/λ only down to ‖∇E‖ ~ sqrt(ε E λ): newton on the plate with fixed
// vertices (K = 4) sat at 3.5e-10 for five iterations. 1e-9 ‖∇E₀‖ is reached
// on every scene of the tests by every second-order backend.
constexpr double kRelativeTolerance = 1e-9;
constexpr int kMaxIterations = 100;

/// Options for a solve to kRelativeTolerance · ‖∇E(start)‖ on one thread.
inline SolverOptions tight_options(const PathEnergy& e, const VectorXd& start, Backend backend = Backend::kNewton,
                                   KinsolLinearSolver variant = KinsolLinearSolver::kDirect) {
  SolverOptions o;
  o.backend = backend;
  o.kinsol_linear_solver = variant;
  o.gradient_tolerance = kRelativeTolerance * gradient_norm(e, start);
  o.max_iterations = kMaxIterations;
  o.threads = 1;
  return o;
}

inline void print_history(const std::string& name, const SolverSummary& s) {
  std::printf("%s: %s after %d iterations (%s), E = %.15g, |g| = %.3e (tolerance %.3e), %.3f s\n", name.c_str(),
              to_string(s.status).c_str(), s.iterations, s.message.c_str(), s.path_energy, s.gradient_norm,
              s.gradient_tolerance, s.timings.total);
  for (const IterationRecord& r : s.history)
    std::printf("  %3d  E %.15e  |g| %.3e  step %.3g  shift %.3e\n", r.iteration, r.path_energy, r.gradient_norm,
                r.step_length, r.regularization);
}

inline SolverSummary solve_and_print(const std::string& name, PathEnergy& e, const SolverOptions& o, VectorXd& x) {
  const SolverSummary s = solve(e, o, x);
  print_history(name, s);
  return s;
}

// Rigid alignment

struct Alignment {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();
};

// The proper rigid motion that best maps `from` onto `to` (Kabsch).
inline Alignment kabsch(const Vertices& from, const Vertices& to) {
  const Vec3 from_center = from.colwise().mean().transpose(), to_center = to.colwise().mean().transpose();
  const MatrixXd p = from.rowwise() - from_center.transpose(), q = to.rowwise() - to_center.transpose();
  const Eigen::JacobiSVD<MatrixXd> svd(p.transpose() * q, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 d = Mat3::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  Alignment a;
  a.rotation = svd.matrixV() * d * svd.matrixU().transpose();
  a.translation = to_center - a.rotation * from_center;
  return a;
}

inline double max_vertex_distance(const Vertices& a, const Vertices& b) { return (a - b).rowwise().norm().maxCoeff(); }

// max over vertices of |R a + t − b| for the rigid motion (R, t) that best maps a onto b.
inline double aligned_distance(const Vertices& a, const Vertices& b) {
  const Alignment m = kabsch(a, b);
  const Vertices moved = (a * m.rotation.transpose()).rowwise() + m.translation.transpose();
  return max_vertex_distance(moved, b);
}


/// The small scenes every backend is tested on: a plate rolled up
/// (no fixed vertices), a bent double square (no fixed vertices), and a
/// sphere deformed along x (no fixed vertices): all three have the rigid
/// near-null space of docs/model.md, "Rigid motions".
struct SmallScene {
  std::string label;
  Scene scene;
  int steps = 0;
};

inline std::vector<SmallScene> small_scenes() {
  return {{"plate_K3", bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 3},
          {"double_square_K3", bundled_scene("simple/double_square.ply", "simple/double_square_bent.ply"), 3},
          {"sphere_K2", bundled_scene("sphere/unitSphere1.ply", "sphere/unitSphere1_defX.ply"), 2}};
}


// The plate with its corners and centre fixed: no rigid motions.
inline Scene pinned_plate() {
  Scene s = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  s.fixed = {0, 10, 60, 110, 120};
  return s;
}

// The linear interpolation with every free coordinate moved by a Gaussian
// of `noise` × the mean edge of the start shell.
inline VectorXd perturbed_interpolation(const PathEnergy& e, const Scene& s, double noise, unsigned seed) {
  Rng rng(seed);
  return e.linear_interpolation() + random_vector(rng, e.num_unknowns(), noise * mean_edge_length(s.topology, s.start));
}

// The smallest eigenvalue of the dense Hessian (small problems only).
inline double smallest_eigenvalue(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  const MatrixXd dense = MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(dense, Eigen::EigenvaluesOnly).eigenvalues()[0];
}

// ---------------------------------------------------------------------------
// Judging a solve

// E never increases. Accepted steps satisfy a sufficient-decrease condition
// on the value-only evaluation, the history reports E from the gradient
// pass; the two agree to round-off (path_energy_test), hence a slack of
// 1e-13 |E|. (Rejected trust-region steps repeat the previous E.)
inline ::testing::AssertionResult decreases_monotonically(const SolverSummary& s) {
  for (std::size_t k = 1; k < s.history.size(); ++k) {
    const double before = s.history[k - 1].path_energy, after = s.history[k].path_energy;
    if (!(after <= before + 1e-13 * std::abs(before)))
      return ::testing::AssertionFailure() << "E increases at iteration " << k << ": " << before << " -> " << after;
  }
  return ::testing::AssertionSuccess();
}

// x holds the summary's end state: E(x) and ‖∇E(x)‖ are the reported ones,
// to the round-off between a value-only evaluation and the gradient pass.
inline ::testing::AssertionResult holds_the_end_state(const SolverSummary& s, const PathEnergy& e, const VectorXd& x) {
  const double energy = e.energy(x), norm = gradient_norm(e, x);
  if (std::abs(energy - s.path_energy) > 1e-13 * std::abs(s.path_energy))
    return ::testing::AssertionFailure() << "E(x) = " << energy << ", reported " << s.path_energy;
  if (std::abs(norm - s.gradient_norm) > 1e-12 * s.initial_gradient_norm)
    return ::testing::AssertionFailure() << "|g(x)| = " << norm << ", reported " << s.gradient_norm;
  return ::testing::AssertionSuccess();
}

// The summary agrees with its history, and its counts with the algorithm of
// its backend (s.backend; `variant` for kinsol). n iterations:
// - every backend (the second-order check at the end is not in the counts):
//   records 0, …, n (step 0 at the start), time never goes
//   back, the end state is the last record, at least one gradient per record,
//   the timings add up;
// - newton: per iteration one solve, a gradient after the step, at least one
//   trial energy, and one Hessian, or two when the exact one was rejected (by
//   a failed factorisation or negative curvature in CG) and the projected one
//   assembled instead; the first iteration factorises, every iteration that
//   does not runs CG on the last factorisation, at most 20 CG iterations per
//   Hessian; steps in (0, 1], shifts >= 0;
// - newton-cg: one truncated CG solve per iteration with at least one CG
//   iteration (two when the exact model was rejected and the projected one
//   solved instead), at most two Hessians per iteration (none after a
//   rejected step), at least one block factorisation per interior shell and Hessian,
//   a trial energy per iteration; the record's step is the radius (> 0), no
//   Hessian shift;
// - kinsol: per iteration one Newton system and one to two Hessians (two where
//   the phased Jacobian turns exact or an indefinite exact one falls back to
//   the projected one; +1 at the last iterate, where KINSOL's setup
//   assembles it before stopping); direct factorises at least
//   once per system (LLᵀ, then LDLᵀ if indefinite), krylov refreshes its
//   preconditioner now and then and iterates; steps in (0, 1], shifts >= 0;
// - ipopt: at most two Hessians per iteration (an exact one the probe
//   rejected and the projected one; at least one in all), at least one
//   factorisation per iteration, at most one inertia correction each, at
//   most IndefinitenessProbe::kMaxIterations probe CG iterations per Hessian;
// - dfp, lbfgs: per iteration at least one gradient (at the accepted point)
//   and two energies, the summary's gradients are the last record's, no
//   Hessian, no skipped update (the strong Wolfe conditions give yᵀs > 0).
inline ::testing::AssertionResult counts_consistent(const SolverSummary& s, int interior_shells,
                                                    KinsolLinearSolver variant = KinsolLinearSolver::kDirect,
                                                    int precondition_every = 0) {
  std::ostringstream why;
  const long n = s.iterations;
  const auto count = [&why](const char* what, long value, long low, long high) {
    if (value < low || value > high) why << " " << value << " " << what << ";";
  };
  constexpr long kAny = std::numeric_limits<long>::max();
  constexpr double kNoBound = std::numeric_limits<double>::infinity();
  const bool quasi_newton = s.backend == Backend::kDfp || s.backend == Backend::kLbfgs;
  count("barrier steps", s.barrier_steps, 0, quasi_newton ? n : 0);  // at most one per iteration
  // The range of the step (or radius) after the start, and whether the shift must be 0.
  double max_step = kNoBound;
  bool unshifted = false;
  switch (s.backend) {
    case Backend::kNewton:
      max_step = 1.0;
      count("Hessians", s.hessian_evaluations, n, 2 * n);
      count("solves", s.linear_solves, n, n);
      count("factorisations", s.factorizations, std::min(n, 1L), kAny);
      count("CG iterations", s.krylov_iterations, n - std::min(n, s.factorizations), 20 * s.hessian_evaluations);
      count("energies", s.energy_evaluations, s.gradient_evaluations + n, kAny);
      break;
    case Backend::kNewtonCG:
      unshifted = true;
      count("CG solves", s.linear_solves, n, 2 * n);
      count("CG iterations", s.krylov_iterations, n, kAny);
      count("Hessians", s.hessian_evaluations, std::min(n, 1L), 2 * n);
      // Every shell block at the first Hessian; later ones may keep the factors (newton_cg.cpp).
      count("factorisations", s.factorizations, std::min(n, 1L) * interior_shells, kAny);
      count("energies", s.energy_evaluations, s.gradient_evaluations + n, kAny);
      break;
    case Backend::kKinsol:
      max_step = 1.0 + 1e-9;
      count("Hessians", s.hessian_evaluations, n, 2 * n + 1);
      {
        // A restart (kinsol.cpp, at most one) solved a system in the iteration whose line search failed.
        const long restarts = s.message.find("started again") != std::string::npos ? 1 : 0;
        count("Newton systems", s.linear_solves, n, n + restarts);
      }
      if (variant == KinsolLinearSolver::kDirect) {
        count("factorisations", s.factorizations, n, kAny);
        count("Krylov iterations", s.krylov_iterations, 0, 0);
      } else {
        count("preconditioner factorisations", s.factorizations, std::min(n, 1L), kAny);
        count("Krylov iterations", s.krylov_iterations, n, kAny);
      }
      break;
    case Backend::kIpopt:
      count("Hessians", s.hessian_evaluations, std::min(n, 1L), 2 * n);
      count("factorisations", s.factorizations, n, kAny);
      count("inertia corrections", s.inertia_corrections, 0, n);
      count("probe CG iterations", s.krylov_iterations, 0,
            detail::IndefinitenessProbe::kMaxIterations * s.hessian_evaluations);
      break;
    case Backend::kDfp:
    case Backend::kLbfgs:
      // A preconditioner (projected Hessian) before iterations 1, 1 + every, ...
      if (precondition_every == 0) {
        count("Hessians", s.hessian_evaluations, 0, 0);
        count("factorisations", s.factorizations, 0, 0);
      } else {
        const long builds = (n + precondition_every - 1) / precondition_every;
        count("Hessians", s.hessian_evaluations, builds, builds);
        count("factorisations", s.factorizations, builds * interior_shells, kAny);
      }
      count("skipped updates", s.skipped_updates, 0, 0);
      if (!s.history.empty()) count("gradients", s.gradient_evaluations, s.history.back().gradient_evaluations,
                                    s.history.back().gradient_evaluations);
      break;
  }
  count("records", static_cast<long>(s.history.size()), n + 1, n + 1);
  count("gradients", s.gradient_evaluations, n + 1, kAny);
  for (std::size_t k = 0; k < s.history.size(); ++k) {
    const IterationRecord& r = s.history[k];
    if (r.iteration != static_cast<int>(k)) why << " record " << k << " is iteration " << r.iteration << ";";
    if (k == 0 ? r.step_length != 0.0 : !(r.step_length > 0.0 && r.step_length <= max_step))
      why << " step " << r.step_length << " at " << k << ";";
    if (unshifted ? r.regularization != 0.0 : !(r.regularization >= 0.0))
      why << " shift " << r.regularization << " at " << k << ";";
    if (k == 0) continue;
    const IterationRecord& before = s.history[k - 1];
    if (r.seconds < before.seconds) why << " time goes back at " << k << ";";
    if (quasi_newton && (r.gradient_evaluations < before.gradient_evaluations + 1 ||
                         r.energy_evaluations < before.energy_evaluations + 2))
      why << " " << r.energy_evaluations - before.energy_evaluations << " energies and "
          << r.gradient_evaluations - before.gradient_evaluations << " gradients in iteration " << k << ";";
  }
  if (!s.history.empty()) {
    if (s.path_energy != s.history.back().path_energy || s.gradient_norm != s.history.back().gradient_norm)
      why << " end state differs from the last record;";
    if (s.initial_gradient_norm != s.history.front().gradient_norm) why << " initial gradient norm differs;";
  }
  const Timings& t = s.timings;
  if (!(t.assembly >= 0 && t.factorization >= 0 && t.line_search >= 0 &&
        t.assembly + t.factorization + t.line_search <= t.total * (1 + 1e-9) + 1e-6))
    why << " timings do not add up;";
  if (why.str().empty()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << to_string(s.backend) << " after " << n << " iterations:" << why.str();
}

// ---------------------------------------------------------------------------
// The backends as the interface suite (backend_interface_test) sees them:
// what every backend must do alike is tested once over all of them; where
// one legitimately differs, that is a field here.

// ‖∇E‖ <= this · ‖∇E₀‖ for dfp and lbfgs on each small scene. The energy
// error is O(‖∇E‖²); measured for dfp: on the plate 6e-6 relative at 1e-5,
// 6e-8 at 1e-6; on the double square 1.4e-7 at 1e-4; on the sphere 1e-11 at
// 1e-4, and there dfp stalls at 2e-6 (the round-off floor).
inline double quasi_newton_tolerance(const std::string& scene) {
  return scene == "plate_K3" ? 2e-6 : scene == "double_square_K3" ? 2e-5 : 1e-4;
}

inline double second_order_tolerance(const std::string&) { return kRelativeTolerance; }

struct BackendCase {
  std::string label;  // in test names
  Backend backend = Backend::kNewton;
  KinsolLinearSolver variant = KinsolLinearSolver::kDirect;
  // Words in the message of a converged solve, and of one stopped by the
  // iteration limit (those of newton, newton-cg, dfp and lbfgs by default).
  std::string converged_word = "a verified minimum", limit_word = "stopped after";
  // E never increases (kinsol iterates on ∇E = 0 and Ipopt's filter line
  // search accepts increases: neither is a descent method).
  bool monotone = true;
  // Agreement with newton on the small scenes: ‖∇E‖ <= relative_tolerance ·
  // ‖∇E₀‖ within max_iterations; then E within energy_agreement relative and
  // every interior shell within shell_agreement (0: not compared).
  double (*relative_tolerance)(const std::string& scene) = second_order_tolerance;
  int max_iterations = kMaxIterations;
  double energy_agreement = 1e-8, shell_agreement = 1e-6;
  // The small scene whose agreement test is too slow for the unit tests
  // (it is in a test labelled slow).
  std::string slow_scene;
  // The rigid-motion test solves the plate with this many steps to the
  // tight tolerance, twice (0: not tested; dfp and lbfgs need thousands of
  // iterations, kinsol passes, 2e-16 in E with K = 4, but doubles the
  // suite's time).
  int rigid_motion_steps = 3;
  int precondition_every = 0;  // dfp, lbfgs: SolverOptions::precondition_every

  // Options for a solve on one thread to kRelativeTolerance · ‖∇E(start)‖.
  SolverOptions options(const PathEnergy& e, const VectorXd& start) const {
    SolverOptions o = tight_options(e, start, backend, variant);
    o.precondition_every = precondition_every;
    return o;
  }
};

inline void PrintTo(const BackendCase& c, std::ostream* os) { *os << c.label; }

inline std::vector<BackendCase> backend_cases() {
  std::vector<BackendCase> cases;
  BackendCase c;
  c.label = "newton";
  c.rigid_motion_steps = 4;
  cases.push_back(c);
  c.rigid_motion_steps = 3;
  c.label = "newton_cg";
  c.backend = Backend::kNewtonCG;
  cases.push_back(c);
  for (KinsolLinearSolver variant : {KinsolLinearSolver::kDirect, KinsolLinearSolver::kKrylov}) {
    BackendCase k;
    k.label = "kinsol_" + to_string(variant);
    k.backend = Backend::kKinsol;
    k.variant = variant;
    k.limit_word = "KIN_MAXITER_REACHED";
    k.monotone = false;
    k.rigid_motion_steps = 0;
    cases.push_back(k);
  }
  BackendCase ipopt;
  ipopt.label = "ipopt";
  ipopt.backend = Backend::kIpopt;
  ipopt.limit_word = "Maximum_Iterations_Exceeded";
  ipopt.monotone = false;
  cases.push_back(ipopt);
  // First order: tolerances per scene, thousands of iterations, E to 1e-6.
  for (Backend backend : {Backend::kDfp, Backend::kLbfgs}) {
    BackendCase q;
    q.label = to_string(backend);
    q.backend = backend;
    q.relative_tolerance = quasi_newton_tolerance;
    q.max_iterations = 50000;
    q.energy_agreement = 1e-6;
    q.shell_agreement = 0.0;
    q.rigid_motion_steps = 0;
    if (backend == Backend::kDfp) q.slow_scene = "plate_K3";  // ~25 000 iterations
    cases.push_back(q);
  }
  return cases;
}

inline BackendCase backend_case(const std::string& label) {
  for (const BackendCase& c : backend_cases())
    if (c.label == label) return c;
  ADD_FAILURE() << "no backend case " << label;
  return {};
}

// Solves `e` from the linear interpolation with newton (‖∇E‖ <= 1e-9 ‖∇E₀‖)
// and with `c` (its tolerance for `scene`): both converge, c's summary is
// consistent and x holds its end state, E agrees with newton's within
// c.energy_agreement relative, and each interior shell within
// c.shell_agreement (after rigid alignment if the shells have rigid freedom).
inline void expect_agrees_with_newton(const BackendCase& c, PathEnergy& e, const std::string& scene,
                                      bool rigid_freedom = true) {
  SCOPED_TRACE(scene + " " + c.label);
  const VectorXd start = e.linear_interpolation();
  VectorXd x = start, y = start;
  const SolverSummary reference = solve(e, tight_options(e, start), y);
  ASSERT_EQ(reference.status, Status::kConverged) << reference.message;

  SolverOptions o = c.options(e, start);
  o.gradient_tolerance = c.relative_tolerance(scene) * gradient_norm(e, start);
  o.max_iterations = c.max_iterations;
  const SolverSummary s = solve(e, o, x);
  const double difference = std::abs(s.path_energy - reference.path_energy) / reference.path_energy;
  std::printf("%s %s: %s after %d iterations (%s); %ld energies, %ld gradients, %ld Hessians, %ld factorisations, "
              "%ld Krylov iterations, %ld inertia corrections, %.2f s; E = %.15g, newton %.15g after %d "
              "iterations: relative difference %.2e\n",
              scene.c_str(), c.label.c_str(), to_string(s.status).c_str(), s.iterations, s.message.c_str(),
              s.energy_evaluations, s.gradient_evaluations, s.hessian_evaluations, s.factorizations,
              s.krylov_iterations, s.inertia_corrections, s.timings.total, s.path_energy, reference.path_energy,
              reference.iterations, difference);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_EQ(s.backend, c.backend);
  EXPECT_LE(s.gradient_norm, o.gradient_tolerance);
  EXPECT_EQ(s.gradient_tolerance, o.gradient_tolerance);
  ASSERT_FALSE(c.converged_word.empty());
  EXPECT_NE(s.message.find(c.converged_word), std::string::npos) << s.message;
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1, c.variant, c.precondition_every));
  EXPECT_TRUE(holds_the_end_state(s, e, x));
  if (c.monotone) {
    EXPECT_TRUE(decreases_monotonically(s));
  }
  EXPECT_LT(difference, c.energy_agreement);
  if (c.shell_agreement == 0.0) return;
  const std::vector<Vertices> a = e.shells(x), b = e.shells(y);
  for (std::size_t k = 1; k + 1 < a.size(); ++k) {
    const double distance = rigid_freedom ? aligned_distance(a[k], b[k]) : max_vertex_distance(a[k], b[k]);
    std::printf("  shell %zu: %.2e from newton's\n", k, distance);
    EXPECT_LE(distance, c.shell_agreement) << "shell " << k;
  }
}

}  // namespace test_support
}  // namespace shellnewton
