// The membrane kernel (hessians/membrane.h) against finite differences, the
// paper's formula (12), its invariances and the edge of its domain.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <shellnewton/mesh.h>

#include "membrane.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using kernels::Mat;
using kernels::Mat3;
using kernels::Vec;
using kernels::Vec3;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::VectorXd;

// Distinct Lamé constants, so a λ/μ mix-up cannot cancel out.
constexpr double kLambda = 1.3;
constexpr double kMu = 0.7;

double energy(const VectorXd& x) { return kernels::membrane_energy(x, kLambda, kMu, nullptr, nullptr); }

VectorXd gradient(const VectorXd& x) {
  Vec<18> g;
  kernels::membrane_energy(x, kLambda, kMu, &g, nullptr);
  return g;
}

const std::vector<std::pair<std::string, int>> kParts{{"undeformed", 9}, {"deformed", 9}};

// A random well-shaped triangle of size ~1 and a random deformation of it
// (strains of tens of per cent, plus a rigid motion, so A is far from Id).
Vec<18> random_pair(Rng& rng) {
  const Vec<9> triangle = test_support::random_stencil(rng).head<9>();
  const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 1.0);
  Vec<18> x;
  x << triangle, motion(VectorXd(triangle + test_support::random_vector<9>(rng, 0.2)));
  return x;
}

Vec<18> pair_of(const Vec<9>& undeformed, const Vec<9>& deformed) {
  Vec<18> x;
  x << undeformed, deformed;
  return x;
}

// Membrane stencils cut out of real meshes: sampled faces of each pair (the
// bundled deformed mesh, and a random perturbation of the undeformed one).
std::vector<std::pair<std::string, Vec<18>>> mesh_pairs() {
  Rng rng(20120701);
  const std::vector<test_support::ShellPair> pairs{
      test_support::load_pair("finger/finger0.ply", "finger/finger1.ply"),
      test_support::perturbed_pair("finger/finger0.ply", 0.1, rng),
      test_support::load_pair("plate/plate121.ply", "plate/plate121_rolledA.ply"),
      test_support::perturbed_pair("plate/plate121.ply", 0.1, rng),
      test_support::load_pair("sphere/unitSphere1.ply", "sphere/unitSphere1_defX.ply"),
      test_support::perturbed_pair("sphere/sphere_PLY_coarse0.ply", 0.1, rng)};
  std::vector<std::pair<std::string, Vec<18>>> out;
  for (const auto& pair : pairs)
    for (int f : test_support::sample_faces(pair.topology, 6, 2, rng))
      out.emplace_back(pair.name + ", face " + std::to_string(f),
                       pair_of(test_support::face_stencil(pair.topology, pair.undeformed, f).q.head<9>(),
                               test_support::face_stencil(pair.topology, pair.deformed, f).q.head<9>()));
  return out;
}

struct FdErrors {
  double gradient = 0.0, hessian = 0.0;
};

// Gradient vs central differences of the value, Hessian vs central
// differences of the gradient, block by block, and Hessian symmetry.
// Step h = 1e-5 L (L the triangle size): truncation O(h²/L²) ~ 1e-10 and
// round-off O(ε L/h) ~ 1e-11 relative to the natural scales (the terms of W
// are O((λ+μ)|T̄|), so derivatives O((λ+μ)|T̄|/L) and O((λ+μ)|T̄|/L²)). 1e-6
// leaves a wide margin, yet any wrong term, O(1) relative, fails.
void check_derivatives(const Vec<18>& x, const std::string& where, FdErrors& worst) {
  SCOPED_TRACE(where);
  Vec<18> g;
  Mat<18, 18> H;
  ASSERT_TRUE(std::isfinite(kernels::membrane_energy(x, kLambda, kMu, &g, &H)));
  const double L = test_support::longest_edge(x.head<9>());
  const double natural = (kLambda + kMu) * kernels::membrane_strain(x).area;
  const double h = 1e-5 * L;
  const VectorXd fd_gradient = test_support::central_gradient(energy, x, h);
  const MatrixXd fd_hessian = test_support::central_jacobian(gradient, x, h);
  EXPECT_TRUE(test_support::agree_blockwise(g, fd_gradient, test_support::segment_blocks(kParts), 1e-6, natural / L))
      << "gradient";
  EXPECT_TRUE(
      test_support::agree_blockwise(H, fd_hessian, test_support::square_blocks(kParts), 1e-6, natural / (L * L)))
      << "Hessian";
  // The Hessian is assembled as Jᵀ W'' J plus symmetric Gram terms: symmetric to round-off.
  EXPECT_TRUE(test_support::is_symmetric(H, 1e-13, natural / (L * L)));
  worst.gradient = std::max(worst.gradient, test_support::relative_error(g, fd_gradient, natural / L));
  worst.hessian = std::max(worst.hessian, test_support::relative_error(H, fd_hessian, natural / (L * L)));
}

TEST(MembraneKernel, DerivativesMatchFiniteDifferencesOnRandomTriangles) {
  Rng rng(1);
  FdErrors worst;
  for (int trial = 0; trial < 20; ++trial) check_derivatives(random_pair(rng), "trial " + std::to_string(trial), worst);
  std::printf("membrane random: max relative FD error gradient %.2e, Hessian %.2e\n", worst.gradient, worst.hessian);
}

TEST(MembraneKernel, DerivativesMatchFiniteDifferencesOnMeshTriangles) {
  FdErrors worst;
  for (const auto& [where, x] : mesh_pairs()) check_derivatives(x, where, worst);
  std::printf("membrane meshes: max relative FD error gradient %.2e, Hessian %.2e\n", worst.gradient, worst.hessian);
}

// Guards against tolerance luck: against the exact derivative a central
// difference's error falls 4× per halving of h (O(h²)); against a wrong one
// it stalls. Steps 1e-2 … 1.25e-3 keep round-off (~1e-13) far below truncation.
TEST(MembraneKernel, FiniteDifferenceErrorFallsQuadratically) {
  Rng rng(2);
  const Vec<18> x = random_pair(rng);
  Vec<18> g;
  Mat<18, 18> H;
  kernels::membrane_energy(x, kLambda, kMu, &g, &H);
  const auto gradient_errors = test_support::error_sequence(
      [&](double h) { return MatrixXd(test_support::central_gradient(energy, x, h)); }, g, 1e-2, 4);
  const auto hessian_errors = test_support::error_sequence(
      [&](double h) { return test_support::central_jacobian(gradient, x, h); }, H, 1e-2, 4);
  EXPECT_TRUE(test_support::decreases_quadratically(gradient_errors)) << "gradient";
  EXPECT_TRUE(test_support::decreases_quadratically(hessian_errors)) << "Hessian";
  std::printf("membrane FD errors at h = 1e-2/2^k: gradient %.2e %.2e %.2e %.2e, Hessian %.2e %.2e %.2e %.2e\n",
              gradient_errors[0], gradient_errors[1], gradient_errors[2], gradient_errors[3], hessian_errors[0],
              hessian_errors[1], hessian_errors[2], hessian_errors[3]);
}

// W[T̄, T̄] = 0 is the global minimum (W >= 0): zero gradient in both
// arguments and a positive semidefinite Hessian.
TEST(MembraneKernel, VanishesWithZeroGradientWhenUndeformed) {
  Rng rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec<9> triangle = test_support::random_stencil(rng).head<9>();
    const Vec<18> x = pair_of(triangle, triangle);
    Vec<18> g;
    Mat<18, 18> H;
    const double w = kernels::membrane_energy(x, kLambda, kMu, &g, &H);
    // Each term of W is O((λ+μ)|T̄|) and they cancel; the gradient's terms are
    // O((λ+μ) · edge): allow a few hundred ulps of those scales.
    const double area = kernels::membrane_strain(x).area, edge = test_support::longest_edge(triangle);
    EXPECT_LE(std::abs(w), 1e-13 * (kLambda + kMu) * area) << "trial " << trial;
    EXPECT_LE(g.cwiseAbs().maxCoeff(), 1e-13 * (kLambda + kMu) * edge) << "trial " << trial;
    const double min_eigenvalue = Eigen::SelfAdjointEigenSolver<MatrixXd>(H).eigenvalues().minCoeff();
    EXPECT_GE(min_eigenvalue, -1e-12 * test_support::max_abs(H)) << "trial " << trial;
  }
}

// W depends on each triangle only through its edge lengths: a rigid motion of
// either argument alone leaves it unchanged, and the gradient with respect to
// either triangle has no net force or torque.
TEST(MembraneKernel, InvariantUnderRigidMotionsOfEitherTriangle) {
  Rng rng(4);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec<18> x = random_pair(rng);
    const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 2.0);
    const double w = energy(x);
    // One triangle: the moved value differs by round-off of a few ulps.
    EXPECT_NEAR(energy(pair_of(motion(VectorXd(x.head<9>())), x.tail<9>())), w, 1e-13 * std::abs(w));
    EXPECT_NEAR(energy(pair_of(x.head<9>(), motion(VectorXd(x.tail<9>())))), w, 1e-13 * std::abs(w));
    const VectorXd g = gradient(x);
    for (int side = 0; side < 2; ++side) {
      const VectorXd points = x.segment<9>(9 * side), force = g.segment(9 * side, 9);
      EXPECT_LE(test_support::rigid_motion_component(points, force), 1e-13 * test_support::force_scale(force))
          << (side ? "deformed" : "undeformed") << ", trial " << trial;
    }
  }
}

// The paper's eq. (12) transcribed literally: a 3 by 3 tensor on the
// undeformed tangent plane built from the rotated edges t̄_i = n̄ × ē_i.
struct PaperStrain {
  Mat3 tensor;
  Vec3 normal;
  double area;
};

PaperStrain paper_strain(const Vec<18>& x) {
  auto undeformed = [&](int k) { return Vec3(x.segment<3>(3 * (k % 3))); };
  auto deformed = [&](int k) { return Vec3(x.segment<3>(9 + 3 * (k % 3))); };
  const Vec3 z = (undeformed(1) - undeformed(0)).cross(undeformed(2) - undeformed(0));
  PaperStrain s{Mat3::Zero(), z.normalized(), 0.5 * z.norm()};
  Vec3 I;
  for (int i = 0; i < 3; ++i) I[i] = (deformed(i + 2) - deformed(i + 1)).squaredNorm();
  for (int i = 0; i < 3; ++i) {
    const Vec3 t = s.normal.cross(undeformed(i + 2) - undeformed(i + 1));
    s.tensor += (I[(i + 1) % 3] + I[(i + 2) % 3] - I[i]) * t * t.transpose();
  }
  s.tensor /= 8.0 * s.area * s.area;
  return s;
}

double paper_density(double trace, double det) {
  return kMu / 2 * trace + kLambda / 4 * det - (2 * kMu + kLambda) / 4 * std::log(det) - kMu - kLambda / 4;
}

// Round-off of a few dozen ulps on well-shaped triangles: 1e-13 relative.
void check_against_paper(const Vec<18>& x, const std::string& where) {
  SCOPED_TRACE(where);
  const PaperStrain paper = paper_strain(x);
  const kernels::MembraneStrain strain = kernels::membrane_strain(x);
  const double det = (paper.tensor + paper.normal * paper.normal.transpose()).determinant();
  EXPECT_NEAR(strain.trace, paper.tensor.trace(), 1e-13 * paper.tensor.trace());
  EXPECT_NEAR(strain.determinant, det, 1e-13 * det);
  EXPECT_NEAR(strain.area, paper.area, 1e-13 * paper.area);
  // A is a tangent tensor: it annihilates n̄ and is symmetric by construction.
  EXPECT_LE((paper.tensor * paper.normal).norm(), 1e-13 * paper.tensor.norm());
  // The energy: compare to the size of the largest term, the density cancels.
  const double w = paper_density(paper.tensor.trace(), det) * paper.area;
  const double terms = (kMu * paper.tensor.trace() + kLambda * det + (2 * kMu + kLambda) * std::abs(std::log(det)) +
                        kMu + kLambda) * paper.area;
  EXPECT_NEAR(energy(x), w, 1e-13 * terms);
}

TEST(MembraneKernel, StrainMatchesPaperFormula12) {
  Rng rng(5);
  for (int trial = 0; trial < 20; ++trial) check_against_paper(random_pair(rng), "trial " + std::to_string(trial));
  for (const auto& [where, x] : mesh_pairs()) check_against_paper(x, where);
  // The transcription itself: with T = T̄, (12) is the tangent projector Id − n̄ ⊗ n̄.
  const Vec<9> triangle = test_support::random_stencil(rng).head<9>();
  const PaperStrain identity = paper_strain(pair_of(triangle, triangle));
  EXPECT_LE((identity.tensor - (Mat3::Identity() - identity.normal * identity.normal.transpose())).norm(), 1e-14);
}

// T = s R T̄ + t has G = s² Ḡ, so A = s² Id exactly: tr A = 2 s², det A = s⁴.
TEST(MembraneKernel, UniformScalingGivesScaledIdentity) {
  Rng rng(6);
  for (double s : {0.5, 2.0, 3.7}) {
    const Vec<9> triangle = test_support::random_stencil(rng).head<9>();
    const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 1.0);
    const kernels::MembraneStrain strain = kernels::membrane_strain(pair_of(triangle, motion(VectorXd(s * triangle))));
    EXPECT_NEAR(strain.trace, 2 * s * s, 1e-14 * s * s) << "s = " << s;
    EXPECT_NEAR(strain.determinant, std::pow(s, 4), 1e-14 * std::pow(s, 4)) << "s = " << s;
  }
}

// det A <= 0 is outside the domain: +∞, never NaN, outputs untouched.
// Exactly collapsed triangles, several random ones: whether the round-off of
// a c − b² happens to give exactly 0 must not decide the outcome.
TEST(MembraneKernel, CollapsedTriangleGivesInfinity) {
  Rng rng(7);
  Vec<9> collinear;  // (0,0,0), (1,0,0), (2,0,0): a = 1, b = 2, c = 4, det exactly 0
  collinear << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  const Vec<9> point = Vec<9>::Zero();
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 20; ++trial) {
    const Vec<9> triangle = test_support::random_stencil(rng).head<9>();
    Vec<9> coincident = triangle;  // p2 = p1: u = v, so |u × v| = 0
    coincident.segment<3>(6) = coincident.segment<3>(3);
    for (const auto& [name, x] : {std::pair{"coincident deformed", pair_of(triangle, coincident)},
                                  std::pair{"coincident undeformed", pair_of(coincident, triangle)},
                                  std::pair{"collinear deformed", pair_of(triangle, collinear)},
                                  std::pair{"point deformed", pair_of(triangle, point)},
                                  std::pair{"collinear undeformed", pair_of(collinear, triangle)}}) {
      Vec<18> g = Vec<18>::Constant(7.0);
      Mat<18, 18> H = Mat<18, 18>::Constant(7.0);
      EXPECT_EQ(kernels::membrane_energy(x, kLambda, kMu, &g, &H), kInfinity)
          << name << ", trial " << trial << ": det A = " << kernels::membrane_strain(x).determinant;
      EXPECT_EQ(energy(x), kInfinity) << name << ", trial " << trial;
      EXPECT_TRUE((g.array() == 7.0).all() && (H.array() == 7.0).all()) << name << ": outputs touched";
    }
  }
  // Nearly collapsed but det A > 0: (0,0,0), (1,0,0), (0,1e-30,0) has a = 1,
  // b = 0, c = 1e-60 with no cancellation. Still inside: finite and large.
  Vec<9> sliver;
  sliver << 0, 0, 0, 1, 0, 0, 0, 1e-30, 0;
  const double w = energy(pair_of(test_support::random_stencil(rng).head<9>(), sliver));
  EXPECT_TRUE(std::isfinite(w) && w > 10.0) << w;
}

}  // namespace
}  // namespace shellnewton
