#pragma once
// The check shared by quasi_newton_test and quasi_newton_slow_test: a
// quasi-Newton backend reaches Newton's path energy on a small scene.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <shellnewton/solver.h>
#include <string>

#include "solver_support.h"

namespace shellnewton::test_support {

// ‖∇E‖ <= this · ‖∇E₀‖ for dfp and lbfgs on each small scene. The energy
// error is O(‖∇E‖²); measured for dfp: on the plate 6e-6 relative at 1e-5,
// 6e-8 at 1e-6; on the double square 1.4e-7 at 1e-4; on the sphere 1e-11 at
// 1e-4, and there dfp stalls at 2e-6 (the round-off floor).
inline double agreement_tolerance(const std::string& label) {
  return label == "plate_K3" ? 2e-6 : label == "double_square_K3" ? 2e-5 : 1e-4;
}

// Solves `s` with newton (‖∇E‖ <= 1e-9 ‖∇E₀‖) and with `backend`, and checks
// that the path energies agree within 1e-6 relative and the counts are consistent.
inline void expect_newtons_path_energy(const SmallScene& s, Backend backend) {
  SCOPED_TRACE(s.label + " " + to_string(backend));
  PathEnergy e = make_energy(s.scene, s.steps);
  const double initial_norm = gradient_norm(e, e.linear_interpolation());
  SolverOptions newton;
  newton.gradient_tolerance = 1e-9 * initial_norm;
  VectorXd x_newton = e.linear_interpolation();
  const SolverSummary reference = solve(e, newton, x_newton);
  ASSERT_TRUE(reference.converged()) << reference.message;

  SolverOptions o;
  o.backend = backend;
  o.gradient_tolerance = agreement_tolerance(s.label) * initial_norm;
  o.max_iterations = 50000;
  VectorXd x = e.linear_interpolation();
  const SolverSummary r = solve(e, o, x);
  ASSERT_TRUE(r.converged()) << r.message;
  const double relative = std::abs(r.path_energy - reference.path_energy) / reference.path_energy;
  EXPECT_LT(relative, 1e-6);
  ASSERT_EQ(r.history.size(), std::size_t(r.iterations + 1));
  for (std::size_t k = 1; k < r.history.size(); ++k) {
    // At least one gradient (at the accepted point) and one energy per iteration.
    EXPECT_GE(r.history[k].gradient_evaluations, r.history[k - 1].gradient_evaluations + 1);
    EXPECT_GE(r.history[k].energy_evaluations, r.history[k - 1].energy_evaluations + 2);
  }
  EXPECT_EQ(r.gradient_evaluations, r.history.back().gradient_evaluations);
  EXPECT_EQ(r.skipped_updates, 0);  // the strong Wolfe conditions give yᵀs > 0
  EXPECT_EQ(r.hessian_evaluations, 0);
  std::printf("%-17s %-5s %6d iterations, %7ld energies, %6ld gradients, %.1f s: E = %.12g (newton %.12g, rel %.1e)\n",
              s.label.c_str(), to_string(backend).c_str(), r.iterations, r.energy_evaluations,
              r.gradient_evaluations, r.timings.total, r.path_energy, reference.path_energy, relative);
}

}  // namespace shellnewton::test_support
