// The paper's Table 2 (Heeren, Rumpf, Wardetzky, Wirth 2012): path energies
// of discrete geodesics between concentric spheres of radius 2 and 1 for
// K + 1 = 2, 3, 5, 9 shells, in both directions, computed with the Newton
// backend, against the paper's values and against our own independent
// reference, the best concentric path (bench/concentric.h, docs/accuracy.md).
// Labelled "slow": five Newton iterations per case to ‖∇E‖ <= 1e-10. On the
// shared 2-core machine bench_table2's solves of these cases (one thread)
// took 16–17 minutes for each direction of K + 1 = 9 and at most 90 s for
// each other case (bench/results/table2.json, wall_seconds); this test (two
// threads, same machine) 18 and 6 minutes for the two directions of
// K + 1 = 9, 3 minutes for the rest.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "concentric.h"
#include "test_support.h"

namespace shellnewton {

void PrintTo(Status status, std::ostream* os) { *os << to_string(status); }

namespace {

using test_support::VectorXd;

// λ = μ = 1, η = 1e-4, no fixed vertices (the paper's setting).
const Material kMaterial{1.0, 1.0, 1e-4};
constexpr double kRelativeTolerance = 5e-4;  // 0.05 % of the paper's value

// Our solve against the concentric optimum. This sphere is not symmetric
// enough for the concentric path to be stationary (docs/accuracy.md: only
// the icosahedron is; here most vertices lie on no rotation axis, and the
// bending gradient is not the same multiple of the area gradient at every
// vertex), so the optimum lies slightly below it: bench_table2 measured
// 1.0e-11 to 3.8e-11 of E for K + 1 = 3, 5, 9, both directions
// (bench/results/table2.json; the shells move 1.9e-6 to 2.7e-6 of the radius).
// The bound is ten times the largest gap, far below the paper's four
// decimals (1e-6), and the solve may not end above the concentric optimum
// beyond round-off.
constexpr double kConcentricGap = 4e-10;
constexpr double kRoundOff = 1e-12;

// The paper's four decimals are 1e-6 of these values. Ours are 1e-4 above
// them, already for K = 1 where no solver is involved, as if the paper's
// sphere had 1e-4 less area: W of a uniformly scaled sphere is its area
// times a density (the membrane part, analytic here, is 99.99 % of W).
struct Table2Row {
  int shells;         // K + 1
  double shrinking;   // r = 2 → r = 1
  double growing;     // r = 1 → r = 2
};
constexpr Table2Row kTable2[] = {
    {2, 55.0227, 58.6711}, {3, 51.5990, 52.0550}, {5, 50.6144, 50.6688}, {9, 50.3408, 50.3480}};

struct Table2Case {
  Table2Row row;
  bool shrinking = true;
};

void PrintTo(const Table2Case& c, std::ostream* os) {
  *os << "K+1=" << c.row.shells << (c.shrinking ? " r=2->1" : " r=1->2");
}

// The unit icosphere (10 242 vertices) and its topology, loaded once.
struct UnitSphere {
  Mesh mesh;
  Topology topology;
};
const UnitSphere& unit_sphere() {
  static const UnitSphere sphere = [] {
    UnitSphere s{test_support::load_mesh("sphere/sphere_PLY_0.ply"), {}};
    s.topology = build_topology(s.mesh.faces, static_cast<int>(s.mesh.vertices.rows()), "sphere_PLY_0.ply");
    return s;
  }();
  return sphere;
}

class Table2 : public ::testing::TestWithParam<Table2Case> {};

// The paper stops at ‖∇E‖² < 1e-8·K·n, which the linear interpolation
// already meets for K >= 4 (‖∇E₀‖ ~ 1e-3 to 9e-3 against 2e-2 to 3e-2); it
// ends up to 2.6e-5 above the minimum's E (bench_table2's
// paper_criterion_vs_tight). Far tighter here, as for the concentric
// comparison: ‖∇E‖ <= 1e-10, which five Newton iterations reach.
TEST_P(Table2, PathEnergyMatchesThePaperAndTheConcentricOptimum) {
  const Table2Case& c = GetParam();
  const UnitSphere& sphere = unit_sphere();
  const double r_start = c.shrinking ? 2.0 : 1.0, r_end = c.shrinking ? 1.0 : 2.0;
  const int steps = c.row.shells - 1;
  PathEnergy e(sphere.topology, r_start * sphere.mesh.vertices, r_end * sphere.mesh.vertices, steps, kMaterial);
  e.set_threads(2);
  VectorXd x = e.linear_interpolation();

  SolverOptions o;
  o.threads = 2;
  o.max_iterations = 20;
  o.gradient_tolerance = 1e-10;
  const auto start = std::chrono::steady_clock::now();
  const SolverSummary s = solve(e, o, x);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double concentric =
      bench::concentric_optimum(sphere.topology, sphere.mesh.vertices, r_start, r_end, steps, kMaterial).path_energy;

  const double expected = c.shrinking ? c.row.shrinking : c.row.growing;
  const double error = (s.path_energy - expected) / expected;
  const double gap = (s.path_energy - concentric) / concentric;
  std::printf("K+1 = %d, r = %g -> %g: E = %.12f (paper %.4f, relative error %+.2e; concentric %.12f, %+.2e); "
              "%s after %d iterations, "
              "|g| %.3e -> %.3e (paper's threshold %.3e), %ld factorisations, %.1f s (assembly %.1f, "
              "factorisation %.1f, line search %.1f)\n",
              c.row.shells, r_start, r_end, s.path_energy, expected, error, concentric, gap,
              to_string(s.status).c_str(), s.iterations,
              s.initial_gradient_norm, s.gradient_norm, paper_gradient_tolerance(e), s.factorizations, seconds,
              s.timings.assembly, s.timings.factorization, s.timings.line_search);
  ASSERT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_TRUE(s.paper_criterion_met);
  EXPECT_NEAR(s.path_energy, expected, kRelativeTolerance * expected);
  EXPECT_NEAR(s.path_energy, e.energy(x), 1e-12 * s.path_energy);
  EXPECT_LE(gap, kRoundOff) << "the solve ends above the best concentric path";
  EXPECT_GE(gap, -kConcentricGap);
}

std::vector<Table2Case> table2_cases() {
  std::vector<Table2Case> cases;
  for (const Table2Row& row : kTable2)
    for (bool shrinking : {true, false}) cases.push_back({row, shrinking});
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Paper, Table2, ::testing::ValuesIn(table2_cases()),
                         [](const ::testing::TestParamInfo<Table2Case>& param) {
                           return "K" + std::to_string(param.param.row.shells - 1) +
                                  (param.param.shrinking ? "_shrinking" : "_growing");
                         });

}  // namespace
}  // namespace shellnewton
