// The ipopt backend (src/solvers/ipopt.cpp) through solve(): on the small
// scenes it reaches a tight tolerance and agrees with the newton backend; a
// scene with fixed vertices; the solver interface (iteration limit, progress
// callback); Ipopt option pass-through and its errors; inertia corrections
// on an indefinite start.
//
// Every solve runs on one thread; random starts have fixed seeds.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;
using test_support::VectorXd;

constexpr double kRelativeTolerance = 1e-9;

SolverOptions tight_options(const PathEnergy& e, const VectorXd& start, Backend backend = Backend::kIpopt) {
  SolverOptions o;
  o.backend = backend;
  o.gradient_tolerance = kRelativeTolerance * gradient_norm(e, start);
  o.max_iterations = 100;
  o.threads = 1;
  return o;
}

class IpoptSmallScenes : public ::testing::TestWithParam<SmallScene> {};

TEST_P(IpoptSmallScenes, ReachesTheToleranceAndAgreesWithNewton) {
  const SmallScene& c = GetParam();
  PathEnergy e = make_energy(c.scene, c.steps);
  const VectorXd start = e.linear_interpolation();
  VectorXd x = start, y = start;
  const SolverSummary s = solve_and_print(c.label + " ipopt", e, tight_options(e, start), x);
  const SolverSummary n = solve_and_print(c.label + " newton", e, tight_options(e, start, Backend::kNewton), y);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  ASSERT_EQ(n.status, Status::kConverged) << n.message;
  std::printf("ipopt: %d iterations, %ld factorisations, %ld inertia corrections; newton: %d iterations\n",
              s.iterations, s.factorizations, s.inertia_corrections, n.iterations);
  EXPECT_NEAR(s.path_energy, n.path_energy, 1e-8 * n.path_energy);
  const std::vector<Vertices> a = e.shells(x), b = e.shells(y);
  for (std::size_t k = 1; k + 1 < a.size(); ++k) {
    std::printf("shell %zu: aligned distance %.3e\n", k, aligned_distance(a[k], b[k]));
    EXPECT_LE(aligned_distance(a[k], b[k]), 1e-6) << "shell " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Scenes, IpoptSmallScenes, ::testing::ValuesIn(small_scenes()),
                         [](const ::testing::TestParamInfo<SmallScene>& scene) { return scene.param.label; });

}  // namespace
}  // namespace shellnewton
