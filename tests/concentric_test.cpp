// The Newton backend against the independent concentric optimum
// (bench/concentric.h, docs/accuracy.md) on the icosahedron, where the
// concentric optimum is an exact stationary point of the full path problem:
// the rotation group acts transitively on the 12 vertices with a 5-fold axis
// through each, so the gradient at a concentric path is radial and the same
// at every vertex, and dE/dr_k = 0 makes it vanish. On finer icospheres it
// is not, not even on the 42-vertex one whose vertices all lie on rotation
// axes (docs/accuracy.md measures by how much).
//
// Why the 1e-8 match sees the bending term: on scaled copies
// W[r̄S, rS] = r̄² |S| w(r/r̄) + η c_b (r/r̄ − 1)² with the membrane density
// w(s) = μ s² + λ/4 s⁴ − (2μ+λ) log s − μ − λ/4 and c_b = W_bend[S, 2S]
// (B scales with r/r̄², B̄ with 1/r̄, |T̄| with r̄²). On the icosahedron the
// bending part η K Σ W_bend is 2.3e-5 (r 2 → 1) to 4.8e-5 (r 1 → 2) of E in
// the cases below (printed), and the concentric optimum without it (η = 0)
// has an E lower by as much: both over 2000 times 1e-8; the test checks
// that the second is above 1e-6.

#include <gtest/gtest.h>

#include <Eigen/Geometry>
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
#include "icosphere.h"

namespace shellnewton {

void PrintTo(Status status, std::ostream* os) { *os << to_string(status); }

namespace {

const Material kMaterial{1.0, 1.0, 1e-4};  // the paper's Table 2

struct Icosahedron {
  Mesh mesh = bench::icosphere(0);
  Topology topology = build_topology(mesh.faces, 12, "icosahedron");
};
const Icosahedron& icosahedron() {
  static const Icosahedron ico;
  return ico;
}

double area(const Mesh& mesh) {
  double a = 0;
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d p = mesh.vertices.row(mesh.faces(f, 0)), q = mesh.vertices.row(mesh.faces(f, 1)),
                          r = mesh.vertices.row(mesh.faces(f, 2));
    a += 0.5 * (q - p).cross(r - p).norm();
  }
  return a;
}

// The closed form of the path energy of concentric shells (header comment).
double closed_form_path_energy(const std::vector<double>& radii, double unit_area, double bending_constant,
                               const Material& m) {
  double sum = 0;
  for (std::size_t k = 1; k < radii.size(); ++k) {
    const double s = radii[k] / radii[k - 1];
    const double w = m.mu * s * s + 0.25 * m.lambda * std::pow(s, 4) - (2 * m.mu + m.lambda) * std::log(s) - m.mu -
                     0.25 * m.lambda;
    sum += radii[k - 1] * radii[k - 1] * unit_area * w + m.eta * bending_constant * (s - 1) * (s - 1);
  }
  return static_cast<double>(radii.size() - 1) * sum;
}

// The library's energy on concentric shells follows the scaling law that
// makes E a function of the radii (and the bending share computable).
TEST(Concentric, PathEnergyOfScaledShellsHasTheClosedForm) {
  const Icosahedron& ico = icosahedron();
  const double c_b = deformation_energy(ico.topology, kMaterial, ico.mesh.vertices, 2.0 * ico.mesh.vertices).bending;
  ASSERT_GT(c_b, 0.0);
  for (const std::vector<double>& radii : {std::vector<double>{2.0, 1.7, 1.2, 1.0},
                                           std::vector<double>{1.0, 1.1, 1.9, 2.0, 2.0, 1.5}}) {
    const int steps = static_cast<int>(radii.size()) - 1;
    const PathEnergy path(ico.topology, radii.front() * ico.mesh.vertices, radii.back() * ico.mesh.vertices, steps,
                          kMaterial);
    const double library = path.energy(bench::concentric_unknowns(path, ico.mesh.vertices, radii));
    const double closed = closed_form_path_energy(radii, area(ico.mesh), c_b, kMaterial);
    EXPECT_NEAR(library, closed, 1e-12 * closed);
  }
}

struct Case {
  int steps = 2;
  bool shrinking = true;
};
void PrintTo(const Case& c, std::ostream* os) { *os << "K=" << c.steps << (c.shrinking ? " r=2->1" : " r=1->2"); }

class ConcentricOptimum : public ::testing::TestWithParam<Case> {};

// The concentric optimum is converged to round-off and is a stationary point
// of the full problem; a tight Newton solve from the linear interpolation
// ends there, converged, to 1e-8 of E.
TEST_P(ConcentricOptimum, NewtonSolveMatchesIt) {
  const Case& c = GetParam();
  const Icosahedron& ico = icosahedron();
  const double r0 = c.shrinking ? 2.0 : 1.0, rK = c.shrinking ? 1.0 : 2.0;
  const bench::ConcentricPath concentric =
      bench::concentric_optimum(ico.topology, ico.mesh.vertices, r0, rK, c.steps, kMaterial);
  EXPECT_LT(concentric.gradient_norm, 1e-12 * concentric.path_energy);
  EXPECT_LT(concentric.gradient_norm, 1e-6 * concentric.initial_gradient_norm);

  PathEnergy path(ico.topology, r0 * ico.mesh.vertices, rK * ico.mesh.vertices, c.steps, kMaterial);
  const Eigen::VectorXd x_concentric = bench::concentric_unknowns(path, ico.mesh.vertices, concentric.radii);
  Eigen::VectorXd g;
  std::vector<EnergyTerms> terms;
  path.gradient(x_concentric, g);
  EXPECT_LT(g.norm(), 1e-11 * concentric.path_energy) << "the symmetry argument fails";

  path.energy(x_concentric, &terms);
  double bending = 0;
  for (const EnergyTerms& t : terms) bending += c.steps * kMaterial.eta * t.bending;
  Material membrane_only = kMaterial;
  membrane_only.eta = 0;
  const double without_bending =
      bench::concentric_optimum(ico.topology, ico.mesh.vertices, r0, rK, c.steps, membrane_only).path_energy;
  const double bending_effect = std::abs(concentric.path_energy - without_bending) / concentric.path_energy;
  EXPECT_GT(bending_effect, 100 * 1e-8) << "a 1e-8 match would not see the bending term";

  SolverOptions o;
  o.gradient_tolerance = 1e-10;
  o.threads = 1;
  Eigen::VectorXd x = path.linear_interpolation();
  const SolverSummary s = solve(path, o, x);
  const double gap = (s.path_energy - concentric.path_energy) / concentric.path_energy;
  std::printf("%s, K = %d: concentric E = %.15g (|dE/dr| %.1e, %d Newton steps), bending %.2e of E, "
              "effect on E %.2e; newton %s after %d iterations, E = %.15g, |g| = %.1e, gap %+.1e\n",
              c.shrinking ? "r 2 -> 1" : "r 1 -> 2", c.steps, concentric.path_energy, concentric.gradient_norm,
              concentric.iterations, bending / concentric.path_energy, bending_effect, to_string(s.status).c_str(),
              s.iterations, s.path_energy, s.gradient_norm, gap);
  EXPECT_EQ(s.status, Status::kConverged) << s.message;
  EXPECT_NEAR(s.path_energy, concentric.path_energy, 1e-8 * concentric.path_energy);
}

// Why only the icosahedron: on concentric shells the membrane gradient of
// every shell is one multiple of its area gradient (the deformation is the
// same scaling on every triangle), so dE/dr_k = 0 cancels it on any mesh;
// the bending gradient is not such a multiple where vertices differ (here
// the level-2 icosphere, 162 vertices in four orbits of the rotation group).
// So the concentric optimum is stationary without bending and not with it.
TEST(Concentric, OptimumIsStationaryOnAFinerSphereOnlyWithoutBending) {
  const Mesh mesh = bench::icosphere(2);
  const Topology topology = build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), "icosphere");
  for (const double eta : {0.0, kMaterial.eta}) {
    const Material material{kMaterial.lambda, kMaterial.mu, eta};
    const bench::ConcentricPath c = bench::concentric_optimum(topology, mesh.vertices, 2.0, 1.0, 3, material);
    const PathEnergy path(topology, 2.0 * mesh.vertices, mesh.vertices, 3, material);
    Eigen::VectorXd g;
    path.gradient(bench::concentric_unknowns(path, mesh.vertices, c.radii), g);
    std::printf("eta = %g: |grad E| at the concentric optimum %.2e (E = %.12f)\n", eta, g.norm(), c.path_energy);
    if (eta == 0)
      EXPECT_LT(g.norm(), 1e-11 * c.path_energy);
    else
      EXPECT_GT(g.norm(), 1e-7 * c.path_energy);  // measured 5.0e-5 = 1.0e-6 E
  }
}

INSTANTIATE_TEST_SUITE_P(Icosahedron, ConcentricOptimum,
                         ::testing::Values(Case{2, true}, Case{2, false}, Case{3, true}, Case{3, false}),
                         [](const ::testing::TestParamInfo<Case>& param) {
                           return "K" + std::to_string(param.param.steps) +
                                  (param.param.shrinking ? "_shrinking" : "_growing");
                         });

}  // namespace
}  // namespace shellnewton
