// The discrete second fundamental form and the bending kernel
// (hessians/second_fundamental_form.h, hessians/bending.h) against finite
// differences, the definitions of docs/model.md / the paper's eq. (14), their
// invariances, and absent neighbours.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <shellnewton/mesh.h>

#include "bending.h"
#include "second_fundamental_form.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using kernels::Mat;
using kernels::Mat3;
using kernels::NeighborMask;
using kernels::Vec;
using kernels::Vec3;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::VectorXd;

// ---------------------------------------------------------------------------
// Stencils

// A bending stencil: one face stencil in two shells, one mask.
struct BendingCase {
  std::string name;
  Vec<18> undeformed, deformed;
  NeighborMask mask;
};

Vec<36> joined(const BendingCase& c) {
  Vec<36> x;
  x << c.undeformed, c.deformed;
  return x;
}

// Random stencils under all 8 masks; the deformed stencil is the undeformed one
// moved rigidly and perturbed by ~15 % of its size, so II changes by O(1).
std::vector<BendingCase> random_cases(Rng& rng, int per_mask) {
  std::vector<BendingCase> cases;
  for (int bits = 0; bits < 8; ++bits)
    for (int trial = 0; trial < per_mask; ++trial) {
      const Vec<18> q = test_support::random_stencil(rng);
      const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 1.0);
      const NeighborMask mask = test_support::mask_from_bits(bits);
      cases.push_back({test_support::mask_name(mask) + ", trial " + std::to_string(trial), q,
                       motion(VectorXd(q + test_support::random_vector<18>(rng, 0.15))), mask});
    }
  return cases;
}

// Stencils of sampled faces (interior and boundary) of real pairs: the bundled
// deformed mesh, or a random perturbation of the undeformed one.
std::vector<BendingCase> mesh_cases() {
  Rng rng(20120702);
  const std::vector<test_support::ShellPair> pairs{
      test_support::load_pair("finger/finger0.ply", "finger/finger1.ply"),
      test_support::perturbed_pair("finger/finger0.ply", 0.1, rng),
      test_support::load_pair("plate/plate121.ply", "plate/plate121_rolledA.ply"),
      test_support::load_pair("plate/plate121_rolledA.ply", "plate/plate121_rolledB.ply"),
      test_support::load_pair("sphere/unitSphere1.ply", "sphere/unitSphere1_defX.ply"),
      test_support::perturbed_pair("sphere/sphere_PLY_coarse0.ply", 0.1, rng)};
  std::vector<BendingCase> cases;
  for (const auto& pair : pairs)
    for (int f : test_support::sample_faces(pair.topology, 6, 3, rng)) {
      const test_support::FaceStencil u = test_support::face_stencil(pair.topology, pair.undeformed, f);
      const test_support::FaceStencil d = test_support::face_stencil(pair.topology, pair.deformed, f);
      cases.push_back({pair.name + ", face " + std::to_string(f) + ", " + test_support::mask_name(u.mask), u.q, d.q,
                       u.mask});
    }
  return cases;
}

// ---------------------------------------------------------------------------
// Reference implementations, written from docs/model.md without the kernels' algebra

Vec3 slot(const Vec<18>& q, int s) { return q.segment<3>(3 * s); }

Vec3 unit_normal(const Vec3& a, const Vec3& b, const Vec3& c) { return (b - a).cross(c - a).normalized(); }

// II_k = 2 (N_{k+1} − N_{k+2}) · e_k with e_k = q_{k+2} − q_{k+1}; the
// neighbour across edge i runs (q_{i+2}, q_{i+1}, q_{3+i}) counter-clockwise.
Vec3 reference_ii(const Vec<18>& q, const NeighborMask& mask) {
  const Vec3 n = unit_normal(slot(q, 0), slot(q, 1), slot(q, 2));
  Vec3 N[3];
  for (int i = 0; i < 3; ++i)
    N[i] = mask.present[i]
               ? Vec3(n + unit_normal(slot(q, (i + 2) % 3), slot(q, (i + 1) % 3), slot(q, 3 + i))).normalized()
               : n;
  Vec3 ii;
  for (int k = 0; k < 3; ++k)
    ii[k] = 2.0 * (N[(k + 1) % 3] - N[(k + 2) % 3]).dot(slot(q, (k + 2) % 3) - slot(q, (k + 1) % 3));
  return ii;
}

// The paper's eq. (14): B = 1/(8|T̄|²) Σ_i (II_j + II_k − II_i) t̄_i ⊗ t̄_i.
Mat3 paper_operator(const Vec<18>& undeformed, const Vec3& ii) {
  const Vec3 z = (slot(undeformed, 1) - slot(undeformed, 0)).cross(slot(undeformed, 2) - slot(undeformed, 0));
  const Vec3 n = z.normalized();
  const double area = 0.5 * z.norm();
  Mat3 B = Mat3::Zero();
  for (int i = 0; i < 3; ++i) {
    const Vec3 t = n.cross(slot(undeformed, (i + 2) % 3) - slot(undeformed, (i + 1) % 3));
    B += (ii[(i + 1) % 3] + ii[(i + 2) % 3] - ii[i]) * t * t.transpose();
  }
  return B / (8.0 * area * area);
}

double area_of(const Vec<18>& q) {
  return 0.5 * (slot(q, 1) - slot(q, 0)).cross(slot(q, 2) - slot(q, 0)).norm();
}

// ---------------------------------------------------------------------------
// The kernels as functions for the finite-difference helpers

double bending_value(const Vec<36>& x, const NeighborMask& mask) {
  return kernels::bending_energy(x.head<18>(), x.tail<18>(), mask, nullptr, nullptr);
}

VectorXd bending_gradient(const Vec<36>& x, const NeighborMask& mask) {
  Vec<36> g;
  kernels::bending_energy(x.head<18>(), x.tail<18>(), mask, &g, nullptr);
  return g;
}

MatrixXd ii_jacobian(const Vec<18>& q, const NeighborMask& mask) {
  Mat<3, 18> J;
  kernels::second_fundamental_form(q, mask, &J);
  return J;
}

const std::vector<std::pair<std::string, int>> kStencilSlots{
    {"face", 9}, {"neighbour 0", 3}, {"neighbour 1", 3}, {"neighbour 2", 3}};
const std::vector<std::pair<std::string, int>> kShells{{"undeformed", 18}, {"deformed", 18}};

struct FdErrors {
  double first = 0.0, second = 0.0;
  void add(double e1, double e2) {
    first = std::max(first, e1);
    second = std::max(second, e2);
  }
};

// Steps h = 1e-5 L (L the face size) for II: truncation O(h²/L²) and
// round-off O(ε L/h) are both ~1e-10 relative to the natural scales of the
// derivatives, so 1e-6 leaves a wide margin while a wrong term is O(1)
// relative. W's third derivatives can be much larger than its scale suggests
// (finger face 1400: error 1.2e-7 at h = 1e-5 L, falling exactly as h²), so W
// uses h = 3e-6 L (round-off still below 1e-10).
// Natural scales (floors for where a derivative happens to vanish, e.g. II ≡ 0
// without neighbours, or W at its minimum): II = 2 (N_i − N_j)·e_k has terms
// of unit normals times edges, so ∂II = O(1) and ∂²(α·II) = O(|α|/L); W has
// B = O(Δ/L²), so W = O(|T̄|/L²) for a change of II of O(L), its gradient
// O(|T̄|/L³), its Hessian O(|T̄|/L⁴). Symmetry: round-off of the assembly.
void check_ii_derivatives(const Vec<18>& q, const NeighborMask& mask, Rng& rng, FdErrors& worst) {
  const double L = test_support::longest_edge(q.head<9>());
  const double h = 1e-5 * L;
  Mat<3, 18> J;
  kernels::second_fundamental_form(q, mask, &J);
  const MatrixXd fd_jacobian = test_support::central_jacobian(
      [&](const VectorXd& y) { return VectorXd(kernels::second_fundamental_form(y, mask, nullptr)); }, q, h);
  EXPECT_TRUE(
      test_support::agree_blockwise(J, fd_jacobian, test_support::column_blocks(3, kStencilSlots), 1e-6, 1.0))
      << "Jacobian of II";
  // The weighted Hessian is the Jacobian of Jᵀα.
  const Vec3 alpha = test_support::random_vector<3>(rng, 1.0);
  const double hessian_floor = alpha.cwiseAbs().maxCoeff() / L;
  const MatrixXd H = kernels::second_fundamental_form_hessian(q, mask, alpha);
  const MatrixXd fd_hessian = test_support::central_jacobian(
      [&](const VectorXd& y) { return VectorXd(ii_jacobian(y, mask).transpose() * alpha); }, q, h);
  EXPECT_TRUE(test_support::agree_blockwise(H, fd_hessian, test_support::square_blocks(kStencilSlots), 1e-6,
                                            hessian_floor))
      << "Hessian of α·II, α = " << alpha.transpose();
  EXPECT_TRUE(test_support::is_symmetric(H, 1e-13, hessian_floor)) << "Hessian of α·II";
  worst.add(test_support::relative_error(J, fd_jacobian, 1.0),
            test_support::relative_error(H, fd_hessian, hessian_floor));
}

void check_bending_derivatives(const BendingCase& c, FdErrors& worst) {
  const Vec<36> x = joined(c);
  Vec<36> g;
  Mat<36, 36> H;
  ASSERT_TRUE(std::isfinite(kernels::bending_energy(c.undeformed, c.deformed, c.mask, &g, &H)));
  const double L = test_support::longest_edge(c.undeformed.head<9>());
  const double natural = area_of(c.undeformed) / (L * L);
  const double h = 3e-6 * L;
  const VectorXd fd_gradient =
      test_support::central_gradient([&](const VectorXd& y) { return bending_value(y, c.mask); }, x, h);
  const MatrixXd fd_hessian =
      test_support::central_jacobian([&](const VectorXd& y) { return bending_gradient(y, c.mask); }, x, h);
  EXPECT_TRUE(
      test_support::agree_blockwise(g, fd_gradient, test_support::segment_blocks(kShells), 1e-6, natural / L))
      << "bending gradient";
  EXPECT_TRUE(test_support::agree_blockwise(H, fd_hessian, test_support::square_blocks(kShells), 1e-6,
                                            natural / (L * L)))
      << "bending Hessian";
  EXPECT_TRUE(test_support::is_symmetric(H, 1e-13, natural / (L * L))) << "bending Hessian";
  worst.add(test_support::relative_error(g, fd_gradient, natural / L),
            test_support::relative_error(H, fd_hessian, natural / (L * L)));
}

// (‖B‖ + ‖B̄‖)² |T̄|: the size of the terms W is computed from. Since
// Δ = II − ĪI cancels, round-off in W is relative to this, not to W.
double bending_scale(const BendingCase& c) {
  const Mat3 B = paper_operator(c.undeformed, reference_ii(c.deformed, c.mask));
  const Mat3 B_bar = paper_operator(c.undeformed, reference_ii(c.undeformed, c.mask));
  return std::pow(B.norm() + B_bar.norm(), 2) * area_of(c.undeformed);
}

// ---------------------------------------------------------------------------
// The second fundamental form

TEST(BendingSecondFundamentalForm, DerivativesMatchFiniteDifferencesOnRandomStencils) {
  Rng rng(11);
  FdErrors worst;
  for (const BendingCase& c : random_cases(rng, 3)) {
    SCOPED_TRACE(c.name);
    check_ii_derivatives(c.undeformed, c.mask, rng, worst);
  }
  std::printf("II random: max relative FD error Jacobian %.2e, weighted Hessian %.2e\n", worst.first, worst.second);
}

TEST(BendingSecondFundamentalForm, DerivativesMatchFiniteDifferencesOnMeshStencils) {
  Rng rng(12);
  FdErrors worst;
  for (const BendingCase& c : mesh_cases()) {
    SCOPED_TRACE(c.name);
    check_ii_derivatives(c.undeformed, c.mask, rng, worst);
    check_ii_derivatives(c.deformed, c.mask, rng, worst);
  }
  std::printf("II meshes: max relative FD error Jacobian %.2e, weighted Hessian %.2e\n", worst.first, worst.second);
}

// The kernel agrees with a literal transcription of the definition.
TEST(BendingSecondFundamentalForm, MatchesDefinition) {
  Rng rng(13);
  std::vector<BendingCase> cases = random_cases(rng, 2);
  for (const BendingCase& c : mesh_cases()) cases.push_back(c);
  for (const BendingCase& c : cases) {
    const Vec3 ii = kernels::second_fundamental_form(c.deformed, c.mask, nullptr);
    const Vec3 reference = reference_ii(c.deformed, c.mask);
    // II_k is a difference of unit vectors dotted with an edge: scale |e|.
    const double scale = test_support::longest_edge(c.deformed.head<9>());
    EXPECT_LE((ii - reference).cwiseAbs().maxCoeff(), 1e-14 * scale)
        << c.name << ": got " << ii.transpose() << ", expected " << reference.transpose();
  }
}

// Absent neighbour slots are ignored: NaN there changes nothing, and their
// derivatives are exactly zero.
TEST(BendingSecondFundamentalForm, IgnoresAbsentNeighbours) {
  Rng rng(14);
  for (const BendingCase& c : random_cases(rng, 1)) {
    SCOPED_TRACE(c.name);
    Vec<18> poisoned = c.undeformed, poisoned_deformed = c.deformed;
    for (int i = 0; i < 3; ++i)
      if (!c.mask.present[i]) {
        poisoned.segment<3>(9 + 3 * i).setConstant(std::numeric_limits<double>::quiet_NaN());
        poisoned_deformed.segment<3>(9 + 3 * i).setConstant(std::numeric_limits<double>::quiet_NaN());
      }
    // Same inputs, same code path: results must be bit-identical.
    Mat<3, 18> J, J_poisoned;
    const Vec3 ii = kernels::second_fundamental_form(c.undeformed, c.mask, &J);
    EXPECT_EQ(kernels::second_fundamental_form(poisoned, c.mask, &J_poisoned), ii);
    EXPECT_EQ(J_poisoned, J);
    const Vec3 alpha(0.3, -1.1, 0.7);
    const Mat<18, 18> H = kernels::second_fundamental_form_hessian(poisoned, c.mask, alpha);
    EXPECT_EQ(H, kernels::second_fundamental_form_hessian(c.undeformed, c.mask, alpha));
    Vec<36> g, g_clean;
    Mat<36, 36> HB, HB_clean;
    const double w = kernels::bending_energy(poisoned, poisoned_deformed, c.mask, &g, &HB);
    EXPECT_EQ(w, kernels::bending_energy(c.undeformed, c.deformed, c.mask, &g_clean, &HB_clean));
    EXPECT_EQ(g, g_clean);
    EXPECT_EQ(HB, HB_clean);
    for (int i = 0; i < 3; ++i) {
      if (c.mask.present[i]) continue;
      const int col = 9 + 3 * i;
      EXPECT_TRUE(J.middleCols<3>(col).isZero(0.0)) << "∂II/∂(absent slot " << 3 + i << ")";
      EXPECT_TRUE(H.middleCols<3>(col).isZero(0.0) && H.middleRows<3>(col).isZero(0.0)) << "slot " << 3 + i;
      for (int shell = 0; shell < 2; ++shell) {
        EXPECT_TRUE(g.segment<3>(18 * shell + col).isZero(0.0)) << "bending gradient, slot " << 3 + i;
        EXPECT_TRUE(HB.middleCols<3>(18 * shell + col).isZero(0.0) && HB.middleRows<3>(18 * shell + col).isZero(0.0))
            << "bending Hessian, slot " << 3 + i;
      }
    }
  }
}

// ---------------------------------------------------------------------------
// The bending kernel

TEST(BendingKernel, DerivativesMatchFiniteDifferencesOnRandomStencils) {
  Rng rng(21);
  FdErrors worst;
  for (const BendingCase& c : random_cases(rng, 3)) {
    SCOPED_TRACE(c.name);
    check_bending_derivatives(c, worst);
  }
  std::printf("bending random: max relative FD error gradient %.2e, Hessian %.2e\n", worst.first, worst.second);
}

TEST(BendingKernel, DerivativesMatchFiniteDifferencesOnMeshStencils) {
  FdErrors worst;
  for (const BendingCase& c : mesh_cases()) {
    SCOPED_TRACE(c.name);
    check_bending_derivatives(c, worst);
  }
  std::printf("bending meshes: max relative FD error gradient %.2e, Hessian %.2e\n", worst.first, worst.second);
}

// Against the exact derivative the error of a central difference falls 4× per
// halving of h; a wrong derivative stalls it. h = 1e-2 … 1.25e-3 (stencil
// size ~1) keeps round-off (~1e-13) far below truncation.
TEST(BendingKernel, FiniteDifferenceErrorFallsQuadratically) {
  Rng rng(22);
  const BendingCase c = random_cases(rng, 1).back();  // all neighbours present
  const Vec<36> x = joined(c);
  Vec<36> g;
  Mat<36, 36> H;
  kernels::bending_energy(c.undeformed, c.deformed, c.mask, &g, &H);
  const auto value = [&](const VectorXd& y) { return bending_value(y, c.mask); };
  const auto grad = [&](const VectorXd& y) { return bending_gradient(y, c.mask); };
  const auto gradient_errors = test_support::error_sequence(
      [&](double h) { return MatrixXd(test_support::central_gradient(value, x, h)); }, g, 1e-2, 4);
  const auto hessian_errors =
      test_support::error_sequence([&](double h) { return test_support::central_jacobian(grad, x, h); }, H, 1e-2, 4);
  EXPECT_TRUE(test_support::decreases_quadratically(gradient_errors)) << "bending gradient";
  EXPECT_TRUE(test_support::decreases_quadratically(hessian_errors)) << "bending Hessian";

  const Vec3 alpha(0.4, -0.9, 1.3);
  const MatrixXd J = ii_jacobian(c.deformed, c.mask);
  const MatrixXd HII = kernels::second_fundamental_form_hessian(c.deformed, c.mask, alpha);
  const auto jacobian_errors = test_support::error_sequence(
      [&](double h) {
        return test_support::central_jacobian(
            [&](const VectorXd& y) { return VectorXd(kernels::second_fundamental_form(y, c.mask, nullptr)); },
            c.deformed, h);
      },
      J, 1e-2, 4);
  const auto ii_hessian_errors = test_support::error_sequence(
      [&](double h) {
        return test_support::central_jacobian(
            [&](const VectorXd& y) { return VectorXd(ii_jacobian(y, c.mask).transpose() * alpha); }, c.deformed, h);
      },
      HII, 1e-2, 4);
  EXPECT_TRUE(test_support::decreases_quadratically(jacobian_errors)) << "Jacobian of II";
  EXPECT_TRUE(test_support::decreases_quadratically(ii_hessian_errors)) << "Hessian of α·II";
  std::printf("bending FD errors at h = 1e-2/2^k: gradient %.2e .. %.2e, Hessian %.2e .. %.2e; "
              "II Jacobian %.2e .. %.2e, II Hessian %.2e .. %.2e\n",
              gradient_errors.front(), gradient_errors.back(), hessian_errors.front(), hessian_errors.back(),
              jacobian_errors.front(), jacobian_errors.back(), ii_hessian_errors.front(), ii_hessian_errors.back());
}

// W[x̄, x̄] = 0 is the minimum (W >= 0): zero gradient, PSD Hessian.
TEST(BendingKernel, VanishesWithZeroGradientWhenUndeformed) {
  Rng rng(23);
  for (const BendingCase& c : random_cases(rng, 1)) {
    Vec<36> g;
    Mat<36, 36> H;
    // Δ = II(x̄) − II(x̄) is computed from identical operations: exactly 0.
    EXPECT_EQ(kernels::bending_energy(c.undeformed, c.undeformed, c.mask, &g, &H), 0.0) << c.name;
    EXPECT_TRUE(g.isZero(0.0)) << c.name << ": |g| = " << g.norm();
    const double min_eigenvalue = Eigen::SelfAdjointEigenSolver<MatrixXd>(H).eigenvalues().minCoeff();
    EXPECT_GE(min_eigenvalue, -1e-12 * test_support::max_abs(H)) << c.name;
  }
}

// II and the undeformed metric are unchanged by a rigid motion of either
// stencil; so the gradient for each has no net force or torque.
TEST(BendingKernel, InvariantUnderRigidMotionsOfEitherStencil) {
  Rng rng(24);
  for (const BendingCase& c : random_cases(rng, 1)) {
    SCOPED_TRACE(c.name);
    const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 2.0);
    const double w = kernels::bending_energy(c.undeformed, c.deformed, c.mask, nullptr, nullptr);
    // Round-off of a few dozen ulps of the terms (see bending_scale).
    const double scale = bending_scale(c), L = test_support::longest_edge(c.undeformed.head<9>());
    EXPECT_NEAR(kernels::bending_energy(motion(VectorXd(c.undeformed)), c.deformed, c.mask, nullptr, nullptr), w,
                1e-13 * scale);
    EXPECT_NEAR(kernels::bending_energy(c.undeformed, motion(VectorXd(c.deformed)), c.mask, nullptr, nullptr), w,
                1e-13 * scale);
    const VectorXd g = bending_gradient(joined(c), c.mask);
    for (int shell = 0; shell < 2; ++shell) {
      // Only present slots are points of the stencil.
      std::vector<int> coords;
      for (int s = 0; s < 6; ++s)
        if (s < 3 || c.mask.present[s - 3])
          for (int k = 0; k < 3; ++k) coords.push_back(18 * shell + 3 * s + k);
      const VectorXd points = test_support::select_rows(joined(c), coords);
      const VectorXd force = test_support::select_rows(g, coords);
      EXPECT_LE(test_support::rigid_motion_component(points, force),
                1e-12 * std::max(test_support::force_scale(force), scale / L))
          << (shell ? "deformed" : "undeformed");
    }
  }
}

// ‖B − B̄‖_F² |T̄| with B, B̄ built as 3 by 3 matrices from eq. (14), II from
// the definition; round-off relative to bending_scale.
TEST(BendingKernel, MatchesPaperFormula14) {
  Rng rng(25);
  std::vector<BendingCase> cases = random_cases(rng, 2);
  for (const BendingCase& c : mesh_cases()) cases.push_back(c);
  for (const BendingCase& c : cases) {
    const Mat3 B = paper_operator(c.undeformed, reference_ii(c.deformed, c.mask));
    const Mat3 B_bar = paper_operator(c.undeformed, reference_ii(c.undeformed, c.mask));
    const double expected = (B - B_bar).squaredNorm() * area_of(c.undeformed);
    EXPECT_NEAR(kernels::bending_energy(c.undeformed, c.deformed, c.mask, nullptr, nullptr), expected,
                1e-13 * bending_scale(c))
        << c.name;
  }
}

// x = s x̄ scales II by s (unit normals are unchanged, edges scale), so
// W[x̄, s x̄] = (s − 1)² ‖B̄‖² |T̄| exactly.
TEST(BendingKernel, UniformScalingScalesQuadratically) {
  Rng rng(26);
  for (const BendingCase& c : random_cases(rng, 1)) {
    const Mat3 B_bar = paper_operator(c.undeformed, reference_ii(c.undeformed, c.mask));
    const double unit = B_bar.squaredNorm() * area_of(c.undeformed);
    for (double s : {0.5, 2.0, 3.0}) {
      const double w = kernels::bending_energy(c.undeformed, s * c.undeformed, c.mask, nullptr, nullptr);
      EXPECT_NEAR(w, (s - 1) * (s - 1) * unit, 1e-13 * std::max(1.0, s * s) * unit) << c.name << ", s = " << s;
    }
  }
}

// A degenerate triangle anywhere in the stencil is outside the domain: +∞,
// never NaN, outputs untouched. Exactly degenerate (two coincident vertices),
// on many random stencils: whether round-off of the normal's cross product
// still yields exactly 0 must not decide the outcome.
TEST(BendingKernel, DegenerateTriangleGivesInfinity) {
  Rng rng(27);
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  auto collapse = [](Vec<18> q, int from, int to) {
    q.segment<3>(3 * to) = q.segment<3>(3 * from);
    return q;
  };
  const NeighborMask all;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec<18> q = test_support::random_stencil(rng);
    const Vec<18> d = q + test_support::random_vector<18>(rng, 0.1);
    const std::vector<std::pair<std::string, std::pair<Vec<18>, Vec<18>>>> broken{
        {"deformed face", {q, collapse(d, 1, 2)}},
        {"undeformed face", {collapse(q, 0, 1), d}},
        {"deformed neighbour 0", {q, collapse(d, 1, 3)}},
        {"undeformed neighbour 1", {collapse(q, 2, 4), d}}};
    for (const auto& [name, stencils] : broken) {
      Vec<36> g = Vec<36>::Constant(7.0);
      Mat<36, 36> H = Mat<36, 36>::Constant(7.0);
      EXPECT_EQ(kernels::bending_energy(stencils.first, stencils.second, all, &g, &H), kInfinity)
          << name << ", trial " << trial;
      EXPECT_EQ(kernels::bending_energy(stencils.first, stencils.second, all, nullptr, nullptr), kInfinity)
          << name << ", trial " << trial;
      EXPECT_TRUE((g.array() == 7.0).all() && (H.array() == 7.0).all()) << name << ": outputs touched";
    }
  }
}

}  // namespace
}  // namespace shellnewton
