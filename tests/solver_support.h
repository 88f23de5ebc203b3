#pragma once
/// @file
/// Helpers shared by the solver tests: scenes (a start and an end shell, fixed
/// vertices), the small scenes every backend is tested on, printing a solve's
/// history, and rigid alignment of shells (Kabsch).

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <utility>
#include <vector>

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


/// The small scenes every backend is tested on (issue 4): a plate rolled up
/// (no fixed vertices), a bent double square (no fixed vertices), and a
/// sphere deformed along x (no fixed vertices): all three have the rigid
/// near-null space of SPEC §2.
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

}  // namespace test_support
}  // namespace shellnewton
