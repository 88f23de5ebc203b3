#include <gtest/gtest.h>

#include "solver_support.h"

namespace shellnewton {
namespace {
using namespace test_support;

TEST(NewtonCgDraft, SmallScenes) {
  for (const SmallScene& c : small_scenes()) {
    PathEnergy e = make_energy(c.scene, c.steps);
    VectorXd x = e.linear_interpolation();
    SolverOptions o;
    o.backend = Backend::kNewtonCG;
    o.gradient_tolerance = 1e-9 * gradient_norm(e, x);
    o.max_iterations = 200;
    o.threads = 1;
    const SolverSummary s = solve_and_print(c.label, e, o, x);
    std::printf("krylov %ld solves %ld factorizations %ld hessians %ld\n", s.krylov_iterations, s.linear_solves,
                s.factorizations, s.hessian_evaluations);
    EXPECT_EQ(s.status, Status::kConverged);
  }
}
}  // namespace
}  // namespace shellnewton
