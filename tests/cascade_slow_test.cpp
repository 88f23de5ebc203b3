// The cascade against the single-level solve at a tight tolerance (label
// slow: each case solves a bundled scene twice): the plate rolled up
// (scenes/plate.toml) and the finger with fixed base (scenes/finger.toml),
// newton, K = 8, ‖∇E‖ <= 1e-9·‖∇E₀‖. Both must reach the same path energy
// within 1e-7 relative; where they do not, the test says so and checks that
// both ends are minima (stationary, and the exact Hessian, shifted by
// newton's negligible β that lifts the rigid motions' zeros, has a Cholesky
// factorisation).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <shellnewton/cascade.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>

#include "linalg/sparse_cholesky.h"
#include "solvers/monitor.h"
#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;

bool positive_definite(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  detail::SparseCholesky cholesky;
  cholesky.analyze(upper);
  return cholesky.factorize(upper, detail::negligible_shift(upper));  // as newton: the rigid modes' zeros lifted
}

void expect_cascade_reaches_single_level(const Scene& scene, const Material& material, int levels) {
  PathEnergy single = make_energy(scene, 8, material);
  single.set_threads(2);
  VectorXd x = single.linear_interpolation();
  SolverOptions options = tight_options(single, x);
  options.threads = 2;
  const SolverSummary direct = solve(single, options, x);
  ASSERT_TRUE(direct.converged()) << direct.message;

  DecimationOptions decimation;
  decimation.levels = levels;
  CascadeOptions cascade;
  cascade.steps = 8;
  cascade.base = options;
  const CascadeResult r = solve_cascade(
      cascade_levels(Hierarchy::build(scene.topology, scene.start, scene.end, scene.fixed, decimation)), material,
      cascade);
  ASSERT_TRUE(r.summary.converged()) << r.summary.message;
  ASSERT_EQ(r.per_level.size(), static_cast<std::size_t>(levels));
  for (const LevelSummary& l : r.per_level)
    std::printf("level: %d vertices, K = %d, %d iterations (+ %d refinement), E = %.15g, %.2f s\n", l.vertices, l.steps,
                l.iterations, l.refinement_iterations, l.path_energy, l.seconds);
  std::printf("single level: %d iterations, E = %.15g, %.2f s\n", direct.iterations, direct.path_energy,
              direct.timings.total);
  const double relative = std::abs(r.summary.path_energy - direct.path_energy) / direct.path_energy;
  if (relative <= 1e-7) return;
  std::printf("the cascade and the single level end in different minima (E differs by %.3e relative)\n", relative);
  const VectorXd y = single.unknowns(r.shells);
  EXPECT_LE(gradient_norm(single, y), options.gradient_tolerance);
  EXPECT_TRUE(positive_definite(single, x)) << "single level";
  EXPECT_TRUE(positive_definite(single, y)) << "cascade";
}

TEST(CascadeSlow, PlateReachesTheSingleLevelEnergy) {
  expect_cascade_reaches_single_level(bundled_scene("plate/plate4SD.ply", "plate/plate4SD_rolledA.ply"), kMaterial, 3);
}

TEST(CascadeSlow, FingerWithFixedBaseReachesTheSingleLevelEnergy) {
  Material material = kMaterial;
  material.eta = 1e-4;
  expect_cascade_reaches_single_level(
      bundled_scene("finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt"), material, 3);
}

}  // namespace
}  // namespace shellnewton
