// The kinsol backend (src/solvers/kinsol.cpp) through solve(), in both
// variants (direct: CHOLMOD LLᵀ, MUMPS LDLᵀ when indefinite; krylov: SPGMR
// with a CHOLMOD preconditioner): with the exact Jacobian, at a stationary
// point that is not a minimum it ends, and the shared second-order check
// reports a saddle (the escape from it is off here: saddle_escape.h,
// stability_test), and the direct variant's indefinite systems go to LDLᵀ. (The interface every backend shares and the agreement with newton
// on the small scenes are tested in backend_interface_test.)
//
// Every solve runs on one thread (ctest runs two test processes at once).

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"

namespace shellnewton {

inline void PrintTo(KinsolLinearSolver solver, std::ostream* os) { *os << to_string(solver); }

namespace {

using namespace test_support;
using test_support::MatrixXd;
using test_support::VectorXd;

constexpr KinsolLinearSolver kVariants[] = {KinsolLinearSolver::kDirect, KinsolLinearSolver::kKrylov};

// ---------------------------------------------------------------------------
// 1. A saddle
//
// The flat plate and the same plate turned by 90° in its plane, the boundary
// fixed (K = 2): the fixed boundary of the middle shell is the chord of the
// turn, the plate shrunk by cos 45° ≈ 0.71, while the interior would keep
// its size (both ends are isometric to the plate), so it would rather buckle
// out of the plane. Both ends lie in z = 0 and the energy is even in z, so
// from the flat start every iterate stays flat: the flat stationary point
// is a saddle.

Scene turned_plate() {
  const Mesh plate = test_support::load_mesh("plate/plate121.ply");
  Vertices turned = plate.vertices;
  turned.col(0) = 1.0 - plate.vertices.col(1).array();
  turned.col(1) = plate.vertices.col(0);
  Scene s{"plate -> turned by 90 degrees", build_topology(plate.faces, static_cast<int>(plate.vertices.rows()), "plate"),
          plate.vertices, turned, {}};
  for (int v = 0; v < static_cast<int>(plate.vertices.rows()); ++v) {
    const double x = plate.vertices(v, 0), y = plate.vertices(v, 1);
    if (x == 0.0 || x == 1.0 || y == 0.0 || y == 1.0) s.fixed.push_back(v);
  }
  return s;
}

// The linear interpolation is itself stationary (by the plate's symmetry):
// start from it with the free vertices moved in the plane only, by a
// Gaussian of 5% of the mean edge.
VectorXd flat_start(const PathEnergy& e, const Scene& scene) {
  test_support::Rng rng(7);
  const double edge = test_support::mean_edge_length(scene.topology, scene.start);
  VectorXd x = e.linear_interpolation(), noise = test_support::random_vector(rng, x.size(), 0.05 * edge);
  for (Eigen::Index i = 2; i < x.size(); i += 3) noise[i] = 0.0;
  return x + noise;
}

// The eigenvalues of the dense Hessian, ascending (small problems only).
VectorXd hessian_eigenvalues(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  const MatrixXd dense = MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(dense, Eigen::EigenvaluesOnly).eigenvalues();
}

// tight_options for kinsol with the exact Jacobian throughout (the root
// finder), reporting a saddle instead of leaving it.
SolverOptions saddle_options(const PathEnergy& e, const VectorXd& x, KinsolLinearSolver variant) {
  SolverOptions o = tight_options(e, x, Backend::kKinsol, variant);
  o.max_saddle_escapes = 0;
  o.kinsol_jacobian = KinsolJacobian::kExact;
  return o;
}

double max_abs_z(const PathEnergy& e, const VectorXd& x) {
  double z = 0.0;
  for (const Vertices& shell : e.shells(x)) z = std::max(z, shell.col(2).cwiseAbs().maxCoeff());
  return z;
}

class KinsolSaddle : public ::testing::TestWithParam<KinsolLinearSolver> {};

TEST_P(KinsolSaddle, FlatStationaryPointOfABucklingPlateIsASaddle) {
  const Scene scene = turned_plate();
  PathEnergy e = make_energy(scene, 2);
  const VectorXd start = flat_start(e, scene);
  VectorXd x = start;
  ASSERT_EQ(max_abs_z(e, x), 0.0);
  const SolverSummary s =
      solve_and_print("turned plate, kinsol " + to_string(GetParam()), e, saddle_options(e, x, GetParam()), x);
  ASSERT_EQ(s.status, Status::kSaddle) << s.message;
  EXPECT_LE(s.gradient_norm, s.gradient_tolerance);
  EXPECT_NE(s.message.find("not a minimum"), std::string::npos) << s.message;
  EXPECT_TRUE(counts_consistent(s, e.steps() - 1, GetParam()));
  EXPECT_EQ(max_abs_z(e, x), 0.0) << "the iterates left the plane z = 0";

  // The inertia: negative eigenvalues well beyond round-off (there are no
  // rigid modes with the boundary fixed).
  const VectorXd eigenvalues = hessian_eigenvalues(e, x);
  int negative = 0;
  for (double value : eigenvalues) negative += value < -1e-6 * eigenvalues.cwiseAbs().maxCoeff();
  std::printf("smallest eigenvalues %.3e %.3e %.3e, largest %.3e: %d negative\n", eigenvalues[0], eigenvalues[1],
              eigenvalues[2], eigenvalues[eigenvalues.size() - 1], negative);
  EXPECT_GE(negative, 1);

  // Newton from the same start: the symmetry holds every descent method on
  // the plane too, up to the saddle; only the escape from it along
  // negative curvature (saddle_escape.h) leaves the plane.
  VectorXd same = start;
  const SolverSummary m = solve(e, tight_options(e, same, Backend::kNewton), same);
  std::printf("newton from the same start: %s after %d iterations, %d saddle escapes, E %.15g, |z| up to %.3g\n",
              to_string(m.status).c_str(), m.iterations, m.saddle_escapes, m.path_energy, max_abs_z(e, same));
  bool left_by_escape = false;
  for (const IterationRecord& r : m.history) {
    left_by_escape = left_by_escape || r.saddle_escape;
    if (!left_by_escape) {
      EXPECT_GE(r.path_energy, s.path_energy * (1 - 1e-12)) << "below the saddle before an escape";
    }
  }
  if (m.saddle_escapes == 0) {
    EXPECT_EQ(max_abs_z(e, same), 0.0);
  }

  // Break the plane by a bump of 1e-6 in the middle shell: newton descends to
  // a buckled path of much lower energy, a minimum; kinsol with the exact
  // Jacobian, Newton's iteration on ∇E = 0, is drawn back to the nearby
  // saddle.
  const std::vector<Vertices> flat = e.shells(start);
  std::vector<Vertices> bumped = flat;
  for (Eigen::Index v = 0; v < bumped[1].rows(); ++v)
    bumped[1](v, 2) = 1e-6 * std::sin(kPi * flat[0](v, 0)) * std::sin(kPi * flat[0](v, 1));
  const VectorXd bumped_start = e.unknowns(bumped);
  VectorXd y = bumped_start;
  const SolverSummary n = solve(e, tight_options(e, y, Backend::kNewton), y);
  ASSERT_EQ(n.status, Status::kConverged) << n.message;
  std::printf("bumped start: newton %s after %d iterations, E %.15g, |z| up to %.3g\n", to_string(n.status).c_str(),
              n.iterations, n.path_energy, max_abs_z(e, y));
  EXPECT_LT(n.path_energy, 0.5 * s.path_energy);
  EXPECT_GT(hessian_eigenvalues(e, y)[0], 0.0);
  VectorXd z = bumped_start;
  const SolverSummary k = solve(e, saddle_options(e, z, GetParam()), z);
  std::printf("bumped start: kinsol %s after %d iterations, E %.15g, |z| up to %.3g\n", to_string(k.status).c_str(),
              k.iterations, k.path_energy, max_abs_z(e, z));
  EXPECT_EQ(k.status, Status::kSaddle) << k.message;
  EXPECT_NEAR(k.path_energy, s.path_energy, 1e-10 * s.path_energy);
}

INSTANTIATE_TEST_SUITE_P(Variants, KinsolSaddle, ::testing::ValuesIn(kVariants));

// ---------------------------------------------------------------------------
// 4. The direct variant's indefinite branch (MUMPS LDLᵀ)
//
// From the linear interpolation of the plate (K = 3) J = H + σI is
// indefinite (dense eigenvalues): with the exact Jacobian the direct variant solves its Newton
// systems by LDLᵀ, says so in the message with the largest number of
// negative eigenvalues met, and still ends at newton's minimum.
TEST(KinsolDirectIndefinite, SolvesIndefiniteNewtonSystemsByLdltAndAgreesWithNewton) {
  const SmallScene c = small_scenes()[0];
  PathEnergy e = make_energy(c.scene, c.steps);
  const VectorXd start = e.linear_interpolation();
  VectorXd newton_x = start;
  const SolverSummary newton = solve(e, tight_options(e, newton_x, Backend::kNewton), newton_x);
  ASSERT_EQ(newton.status, Status::kConverged) << newton.message;
  const std::vector<Vertices> newton_shells = e.shells(newton_x);
  VectorXd x = start;
  SolverOptions o = tight_options(e, x, Backend::kKinsol, KinsolLinearSolver::kDirect);
  o.kinsol_jacobian = KinsolJacobian::kExact;
  const SolverSummary s = solve(e, o, x);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_GE(s.history.size(), 2u);

  // The first Newton system: H at the start shifted by the σ recorded for it.
  const double sigma = s.history[1].regularization;
  ASSERT_GT(sigma, 0.0);
  const VectorXd eigenvalues = hessian_eigenvalues(e, start).array() + sigma;
  const int negative = static_cast<int>((eigenvalues.array() < 0).count());
  std::printf("%s\nstart: %d negative eigenvalues of H + %.3e I (smallest %.3e)\n", s.message.c_str(), negative, sigma,
              eigenvalues[0]);
  ASSERT_GE(negative, 1);

  int indefinite = 0, systems = 0, most_negative = 0;
  const std::size_t at = s.message.find("J indefinite in ");
  ASSERT_NE(at, std::string::npos) << s.message;
  ASSERT_EQ(std::sscanf(s.message.c_str() + at, "J indefinite in %d of %d Newton systems (LDL^T; up to %d", &indefinite,
                        &systems, &most_negative),
            3)
      << s.message;
  EXPECT_GE(indefinite, 1);
  EXPECT_EQ(systems, s.iterations);
  // One LLᵀ attempt per system, one LDLᵀ per indefinite one (the shared end-point check is not counted).
  EXPECT_EQ(s.factorizations, systems + indefinite);
  EXPECT_GE(most_negative, negative);

  EXPECT_LE(std::abs(s.path_energy - newton.path_energy), 1e-8 * newton.path_energy);
  const std::vector<Vertices> shells = e.shells(x);
  for (std::size_t k = 1; k + 1 < shells.size(); ++k)
    EXPECT_LE(aligned_distance(shells[k], newton_shells[k]), 1e-6) << "shell " << k;
}


// At the turned plate's saddle (section 2) the summary and the message give
// the saddle's index: the negative eigenvalues of H + δI, δ = 1e-8 max|diag
// H| (no rigid modes, the boundary is fixed), by the LDLᵀ's inertia, and
// its lowest eigenvalue; dense eigenvalues agree.
TEST_P(KinsolSaddle, ReportsTheIndexOfTheSaddle) {
  const Scene scene = turned_plate();
  PathEnergy e = make_energy(scene, 2);
  VectorXd x = flat_start(e, scene);
  const SolverSummary s = solve(e, saddle_options(e, x, GetParam()), x);
  ASSERT_EQ(s.status, Status::kSaddle) << s.message;
  Eigen::SparseMatrix<double> upper;
  e.hessian(x, upper);
  const double delta = 1e-8 * upper.diagonal().cwiseAbs().maxCoeff();
  const VectorXd eigenvalues = hessian_eigenvalues(e, x).array() + delta;
  const int negative = static_cast<int>((eigenvalues.array() < 0).count());
  std::printf("%s\ndense: %d negative eigenvalues of H + %.3e I\n", s.message.c_str(), negative, delta);
  EXPECT_GE(negative, 1);
  EXPECT_EQ(s.negative_eigenvalues, negative);
  EXPECT_NE(s.message.find("index " + std::to_string(negative)), std::string::npos) << s.message;
  EXPECT_NEAR(s.lowest_eigenvalue, eigenvalues[0] - delta, 1e-6 * eigenvalues.cwiseAbs().maxCoeff());
}
}  // namespace
}  // namespace shellnewton
