// Every backend against the newton backend on the small scenes (issue "The
// other second-order backends"): each reaches its tolerance, and the
// second-order ones agree with newton on the path energy within 1e-8
// relative and on every shell within 1e-6 after rigid alignment; the
// quasi-Newton ones (issue "The reference methods") reach newton's path
// energy within 1e-6 relative. All three scenes have no fixed vertices, so
// each backend's treatment of the rigid motions is exercised.
//
// One thread per solve (ctest runs two test processes at once).

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;

struct BackendCase {
  std::string label;
  Backend backend;
  KinsolLinearSolver kinsol_linear_solver = KinsolLinearSolver::kDirect;
  bool second_order = true;
};

void PrintTo(const BackendCase& c, std::ostream* os) { *os << c.label; }

const BackendCase kBackends[] = {
    {"newton_cg", Backend::kNewtonCG},
    {"kinsol_direct", Backend::kKinsol},
    {"kinsol_krylov", Backend::kKinsol, KinsolLinearSolver::kKrylov},
    {"ipopt", Backend::kIpopt},
    {"dfp", Backend::kDfp, KinsolLinearSolver::kDirect, false},
    {"lbfgs", Backend::kLbfgs, KinsolLinearSolver::kDirect, false},
};

// Second-order backends to 1e-9 ‖∇E₀‖ (as in newton_test); the quasi-Newton
// ones to 1e-6 ‖∇E₀‖: their energy error is O(‖∇E‖²/λ_min), far below the
// 1e-6 asked, and a tighter gradient costs thousands of iterations.
constexpr double kSecondOrderTolerance = 1e-9, kQuasiNewtonTolerance = 1e-6;

struct Reference {
  double path_energy = 0.0;
  std::vector<Vertices> shells;
};

// The newton solution of each small scene, computed once.
const Reference& newton_reference(const SmallScene& s) {
  static std::map<std::string, Reference> solved;
  if (auto found = solved.find(s.label); found != solved.end()) return found->second;
  PathEnergy e = make_energy(s.scene, s.steps);
  VectorXd x = e.linear_interpolation();
  SolverOptions o;
  o.gradient_tolerance = kSecondOrderTolerance * gradient_norm(e, x);
  o.threads = 1;
  const SolverSummary summary = solve_and_print(s.label + " newton", e, o, x);
  EXPECT_TRUE(summary.converged()) << summary.message;
  return solved[s.label] = {summary.path_energy, e.shells(x)};
}

class BackendAgreement : public ::testing::TestWithParam<BackendCase> {};

TEST_P(BackendAgreement, ReachesItsToleranceAndAgreesWithNewton) {
  const BackendCase& c = GetParam();
  for (const SmallScene& s : small_scenes()) {
    SCOPED_TRACE(s.label);
    const Reference& reference = newton_reference(s);
    PathEnergy e = make_energy(s.scene, s.steps);
    VectorXd x = e.linear_interpolation();
    SolverOptions o;
    o.backend = c.backend;
    o.kinsol_linear_solver = c.kinsol_linear_solver;
    o.gradient_tolerance =
        (c.second_order ? kSecondOrderTolerance : kQuasiNewtonTolerance) * gradient_norm(e, x);
    o.max_iterations = c.second_order ? 200 : 20000;
    o.threads = 1;
    const SolverSummary summary = solve_and_print(s.label + " " + c.label, e, o, x);
    ASSERT_TRUE(summary.converged()) << to_string(summary.status) << ": " << summary.message;
    EXPECT_LE(summary.gradient_norm, o.gradient_tolerance);
    EXPECT_NEAR(gradient_norm(e, x), summary.gradient_norm, 1e-12 * summary.initial_gradient_norm);
    const double relative = std::abs(summary.path_energy - reference.path_energy) / reference.path_energy;
    EXPECT_LE(relative, c.second_order ? 1e-8 : 1e-6)
        << "E = " << summary.path_energy << ", newton " << reference.path_energy;
    if (!c.second_order) continue;
    const std::vector<Vertices> shells = e.shells(x);
    for (std::size_t k = 1; k + 1 < shells.size(); ++k)
      EXPECT_LE(aligned_distance(shells[k], reference.shells[k]), 1e-6) << "shell " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, BackendAgreement, ::testing::ValuesIn(kBackends),
                         [](const ::testing::TestParamInfo<BackendCase>& param) { return param.param.label; });

}  // namespace
}  // namespace shellnewton
