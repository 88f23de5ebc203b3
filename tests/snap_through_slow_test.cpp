// The hemisphere turned inside out through its fixed rim (scenes/hemisphere.toml:
// K = 4, η = 1e-4, ‖∇E‖ <= 1e-6), every backend from the linear interpolation
// (docs/stability.md, "Snap-through"): newton, newton-cg, ipopt and kinsol
// (both variants, its phased Jacobian) end at a verified minimum where the path
// jumps to the mirror image in one step (two such minima, E within 1e-3 of
// each other); dfp and lbfgs end against the fold barrier and say so, and
// preconditioned by the projected Hessian (--precondition-every 10) end at a
// verified minimum too. About 25 s in all: labelled slow.

#include <gtest/gtest.h>

#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>

#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;

constexpr double kHemisphereEta = 1e-4;
constexpr double kHemisphereTolerance = 1e-6;

class Hemisphere : public ::testing::TestWithParam<BackendCase> {};

TEST_P(Hemisphere, EndsAtAVerifiedMinimumOrAgainstAFold) {
  const BackendCase& c = GetParam();
  const Scene s = bundled_scene("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply",
                                "hemisphere/hemisphere_fixed.txt");
  PathEnergy e = make_energy(s, 4, Material{1.0, 1.0, kHemisphereEta});
  const VectorXd start = e.linear_interpolation();
  VectorXd reference = start, x = start;
  SolverOptions o = c.options(e, start);
  o.gradient_tolerance = kHemisphereTolerance;
  o.max_iterations = 2000;
  const SolverSummary newton = solve(e, tight_options(e, start), reference);
  ASSERT_EQ(newton.status, Status::kConverged) << newton.message;
  const auto expect_minimum = [&](const SolverSummary& summary) {
    ASSERT_EQ(summary.status, Status::kConverged) << summary.message;
    EXPECT_EQ(summary.negative_eigenvalues, 0);
    EXPECT_NEAR(summary.path_energy, newton.path_energy, 1e-3 * newton.path_energy);
    EXPECT_GT(e.min_edge_normal_sum(x), 1.9);  // smooth shells
  };
  const SolverSummary summary = solve_and_print(c.label + ", hemisphere", e, o, x);
  if (!gradient_only(c.backend)) return expect_minimum(summary);
  EXPECT_EQ(summary.status, Status::kLineSearchFailed) << summary.message;
  EXPECT_NE(summary.message.find("were folds"), std::string::npos) << summary.message;
  EXPECT_GT(summary.barrier_steps, 0);  // and the message says what to try
  EXPECT_NE(summary.message.find("--precondition-every"), std::string::npos) << summary.message;
  EXPECT_LT(e.min_edge_normal_sum(x), 0.1);
  x = start;
  o.precondition_every = 10;
  expect_minimum(solve_and_print(c.label + " preconditioned, hemisphere", e, o, x));
}

INSTANTIATE_TEST_SUITE_P(Backends, Hemisphere, ::testing::ValuesIn(backend_cases()),
                         [](const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; });

}  // namespace
}  // namespace shellnewton
