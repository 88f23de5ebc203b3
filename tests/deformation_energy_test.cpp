// The pair energy W[M̄, M] = W_mem + η W_bend (include/shellnewton/energy.h)
// on the bundled meshes: finite differences of the assembled derivatives,
// invariances, the closed forms for a uniformly scaled sphere, and the edge
// of the domain.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>

#include "membrane.h"
#include "second_fundamental_form.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using test_support::flatten;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::ShellPair;
using test_support::unflatten;
using test_support::VectorXd;
using kernels::Vec3;

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kLambda = 1.3, kMu = 0.7;  // distinct, so a λ/μ mix-up shows

// The pairs of the pair-level tests, loaded once. "coarse sphere" is the
// radius-1 sphere against a 10 % (of the mean edge) random perturbation.
const ShellPair& pair_named(const std::string& name) {
  static std::map<std::string, ShellPair> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  auto load = [&name] {
    Rng rng(20120703);
    if (name == "plate") return test_support::load_pair("plate/plate121.ply", "plate/plate121_rolledA.ply");
    if (name == "finger") return test_support::load_pair("finger/finger0.ply", "finger/finger1.ply");
    if (name == "coarse sphere") return test_support::perturbed_pair("sphere/sphere_PLY_coarse0.ply", 0.1, rng);
    if (name == "icosphere") return test_support::load_pair("sphere/unitSphere3.ply", "sphere/unitSphere3_defX.ply");
    throw std::invalid_argument("no pair " + name);
  };
  return cache.emplace(name, load()).first->second;
}

// A material whose η makes both terms of W equally large on this pair, so an
// error in either shows at the same relative size.
Material balanced_material(const ShellPair& p) {
  Material m{kLambda, kMu, 1.0};
  const EnergyTerms terms = deformation_energy(p.topology, m, p.undeformed, p.deformed);
  if (terms.bending > 0.0) m.eta = terms.membrane / terms.bending;
  return m;
}

double total_area(const Topology& topology, const Vertices& v) {
  double area = 0.0;
  for (int f = 0; f < topology.num_faces(); ++f) {
    const Vec3 a = v.row(topology.faces(f, 0)), b = v.row(topology.faces(f, 1)), c = v.row(topology.faces(f, 2));
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

PairDerivatives derivatives(const ShellPair& p, const Material& m, const Vertices& undeformed,
                            const Vertices& deformed, bool with_hessian) {
  PairDerivatives d;
  EXPECT_TRUE(std::isfinite(deformation_energy_derivatives(p.topology, m, undeformed, deformed, d, with_hessian)));
  return d;
}

// ---------------------------------------------------------------------------
// Finite differences on the assembled energy, per pair

class DeformationEnergyPair : public ::testing::TestWithParam<std::string> {
 protected:
  const ShellPair& pair() const { return pair_named(GetParam()); }
  // Coordinates checked: all for the small plate, a random 30 otherwise.
  std::vector<int> coordinates(Rng& rng, int count) const {
    const int n = 3 * pair().topology.num_vertices;
    return test_support::random_indices(n, n <= 400 ? n : count, rng);
  }
  double step() const { return 1e-5 * test_support::mean_edge_length(pair().topology, pair().undeformed); }
};

// Central differences with h = 1e-5 × mean edge: truncation O(h²/L²) ~ 1e-10
// and round-off O(ε W / h) ~ 1e-9 relative to the largest checked entry;
// 1e-6 leaves room, a wrong term is O(1) relative.
TEST_P(DeformationEnergyPair, GradientsMatchFiniteDifferences) {
  const ShellPair& p = pair();
  const Material m = balanced_material(p);
  const PairDerivatives d = derivatives(p, m, p.undeformed, p.deformed, false);
  Rng rng(31);
  const std::vector<int> coords = coordinates(rng, 30);
  const VectorXd x_bar = flatten(p.undeformed), x = flatten(p.deformed);
  const VectorXd fd_undeformed = test_support::central_gradient(
      [&](const VectorXd& y) { return deformation_energy(p.topology, m, unflatten(y), p.deformed).total(m.eta); },
      x_bar, step(), coords);
  const VectorXd fd_deformed = test_support::central_gradient(
      [&](const VectorXd& y) { return deformation_energy(p.topology, m, p.undeformed, unflatten(y)).total(m.eta); },
      x, step(), coords);
  const VectorXd g_undeformed = test_support::select_rows(d.grad_undeformed, coords);
  const VectorXd g_deformed = test_support::select_rows(d.grad_deformed, coords);
  const int rows = static_cast<int>(coords.size());
  EXPECT_TRUE(test_support::agree_blockwise(g_undeformed, fd_undeformed, {{"grad_undeformed", 0, rows, 0, 1}}, 1e-6));
  EXPECT_TRUE(test_support::agree_blockwise(g_deformed, fd_deformed, {{"grad_deformed", 0, rows, 0, 1}}, 1e-6));
  std::printf("%s: %d coordinates, relative FD error grad_undeformed %.2e, grad_deformed %.2e\n", GetParam().c_str(),
              rows, test_support::relative_error(g_undeformed, fd_undeformed),
              test_support::relative_error(g_deformed, fd_deformed));
}

// Columns of the Hessian blocks vs central differences of the gradients:
// a column of M̄ gives hess_undeformed and a row of hess_mixed, a column of M
// gives hess_deformed and a column of hess_mixed. Same step and tolerance
// reasoning as for the gradients.
TEST_P(DeformationEnergyPair, HessianBlocksMatchFiniteDifferences) {
  const ShellPair& p = pair();
  const Material m = balanced_material(p);
  const PairDerivatives d = derivatives(p, m, p.undeformed, p.deformed, true);
  Rng rng(32);
  const int n = 3 * p.topology.num_vertices;
  const std::vector<int> cols_bar = test_support::random_indices(n, 12, rng);
  const std::vector<int> cols = test_support::random_indices(n, 12, rng);
  const VectorXd x_bar = flatten(p.undeformed), x = flatten(p.deformed);
  auto gradients = [&](const Vertices& u, const Vertices& v) {
    const PairDerivatives e = derivatives(p, m, u, v, false);
    VectorXd both(2 * n);
    both << e.grad_undeformed, e.grad_deformed;
    return both;
  };
  const MatrixXd fd_bar = test_support::central_jacobian(
      [&](const VectorXd& y) { return gradients(unflatten(y), p.deformed); }, x_bar, step(), cols_bar);
  const MatrixXd fd = test_support::central_jacobian(
      [&](const VectorXd& y) { return gradients(p.undeformed, unflatten(y)); }, x, step(), cols);
  const Eigen::SparseMatrix<double> mixed_t = d.hess_mixed.transpose();
  const int k = 12;
  const std::vector<std::pair<std::string, std::pair<MatrixXd, MatrixXd>>> checks{
      {"hess_undeformed", {test_support::select_columns(d.hess_undeformed, cols_bar), fd_bar.topRows(n)}},
      {"hess_mixed (rows)", {test_support::select_columns(mixed_t, cols_bar), fd_bar.bottomRows(n)}},
      {"hess_mixed (columns)", {test_support::select_columns(d.hess_mixed, cols), fd.topRows(n)}},
      {"hess_deformed", {test_support::select_columns(d.hess_deformed, cols), fd.bottomRows(n)}}};
  for (const auto& [name, matrices] : checks) {
    EXPECT_TRUE(test_support::agree_blockwise(matrices.first, matrices.second, {{name, 0, n, 0, k}}, 1e-6));
    std::printf("%s: %s, %d columns, relative FD error %.2e\n", GetParam().c_str(), name.c_str(), k,
                test_support::relative_error(matrices.first, matrices.second));
  }
}

// The diagonal blocks are full symmetric matrices (energy.h): sums of element
// Hessians symmetric up to round-off. The element entries can exceed the
// assembled ones (bending terms of neighbouring faces cancel), so the bound
// is 1e-11 of the assembled maximum (measured up to 2.3e-13); an assembly
// error (a block stored once, or transposed) is O(1) relative.
TEST_P(DeformationEnergyPair, DiagonalHessianBlocksAreSymmetric) {
  const ShellPair& p = pair();
  const PairDerivatives d = derivatives(p, balanced_material(p), p.undeformed, p.deformed, true);
  for (const auto& [name, H] : {std::pair{"hess_undeformed", &d.hess_undeformed},
                                std::pair{"hess_deformed", &d.hess_deformed}}) {
    const Eigen::SparseMatrix<double> transposed = H->transpose();
    const double asymmetry = test_support::max_abs(Eigen::SparseMatrix<double>(*H - transposed));
    const double scale = test_support::max_abs(*H);
    EXPECT_GT(scale, 0.0) << name;
    EXPECT_LE(asymmetry, 1e-11 * scale) << name;
    std::printf("%s: %s asymmetry / max|H| = %.1e\n", GetParam().c_str(), name, asymmetry / scale);
  }
}

// The value of the derivative routine is the energy's W = W_mem + η W_bend,
// and the per-face quantities add up to the terms and match the kernels'
// strain measures. Summation orders differ: 1e-12 relative.
TEST_P(DeformationEnergyPair, ValueAndPerFaceQuantitiesAgreeWithTerms) {
  const ShellPair& p = pair();
  const Material m = balanced_material(p);
  FaceQuantities faces;
  const EnergyTerms terms = deformation_energy(p.topology, m, p.undeformed, p.deformed, &faces);
  PairDerivatives d;
  const double w = deformation_energy_derivatives(p.topology, m, p.undeformed, p.deformed, d, false);
  EXPECT_NEAR(w, terms.total(m.eta), 1e-12 * w);
  EXPECT_NEAR(faces.w_mem.sum(), terms.membrane, 1e-12 * terms.membrane);
  EXPECT_NEAR(faces.w_bend.sum(), terms.bending, 1e-12 * terms.bending);
  for (int f = 0; f < p.topology.num_faces(); ++f) {
    kernels::Vec<18> x;
    for (int k = 0; k < 3; ++k) {
      x.segment<3>(3 * k) = p.undeformed.row(p.topology.faces(f, k)).transpose();
      x.segment<3>(9 + 3 * k) = p.deformed.row(p.topology.faces(f, k)).transpose();
    }
    const kernels::MembraneStrain strain = kernels::membrane_strain(x);
    ASSERT_DOUBLE_EQ(faces.det_a[f], strain.determinant) << "face " << f;
    ASSERT_DOUBLE_EQ(faces.tr_a[f], strain.trace) << "face " << f;
  }
}

INSTANTIATE_TEST_SUITE_P(Meshes, DeformationEnergyPair, ::testing::Values("plate", "finger", "coarse sphere"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           std::string name = param.param;
                           for (char& c : name)
                             if (c == ' ') c = '_';
                           return name;
                         });

// ---------------------------------------------------------------------------
// Structure

// W[M̄, M̄] = 0 is the global minimum (W >= 0 face by face): both gradients
// vanish. Tolerances: the membrane density cancels terms of size (λ+μ)|T̄|,
// so |W_mem| <= 1e-13 (λ+μ) Σ|T̄|; W_bend has Δ = 0 exactly; the gradients
// are compared with those of the real pair, a ≥ 10 % strain.
TEST(DeformationEnergy, VanishesWithZeroGradientWhenUndeformed) {
  for (const std::string name : {"plate", "finger", "coarse sphere"}) {
    const ShellPair& p = pair_named(name);
    const Material m = balanced_material(p);
    const EnergyTerms terms = deformation_energy(p.topology, m, p.undeformed, p.undeformed);
    EXPECT_LE(std::abs(terms.membrane), 1e-13 * (kLambda + kMu) * total_area(p.topology, p.undeformed)) << name;
    EXPECT_EQ(terms.bending, 0.0) << name;
    const PairDerivatives at_rest = derivatives(p, m, p.undeformed, p.undeformed, false);
    const PairDerivatives strained = derivatives(p, m, p.undeformed, p.deformed, false);
    const double scale = std::max(strained.grad_undeformed.cwiseAbs().maxCoeff(),
                                  strained.grad_deformed.cwiseAbs().maxCoeff());
    EXPECT_LE(at_rest.grad_undeformed.cwiseAbs().maxCoeff(), 1e-10 * scale) << name;
    EXPECT_LE(at_rest.grad_deformed.cwiseAbs().maxCoeff(), 1e-10 * scale) << name;
  }
}

// W depends on each shell only through edge lengths and II, which a rigid
// motion of either shell alone keeps. Every face term is >= 0, so the sum has
// no cancellation: round-off stays near 1e-15 relative; bound 1e-12.
TEST(DeformationEnergy, InvariantUnderRigidMotionOfEitherShell) {
  Rng rng(33);
  for (const std::string name : {"finger", "icosphere"}) {
    const ShellPair& p = pair_named(name);
    const Material m = balanced_material(p);
    const EnergyTerms w = deformation_energy(p.topology, m, p.undeformed, p.deformed);
    const test_support::RigidMotion motion = test_support::random_rigid_motion(rng, 1.0);
    const EnergyTerms moved_undeformed = deformation_energy(p.topology, m, motion(p.undeformed), p.deformed);
    const EnergyTerms moved_deformed = deformation_energy(p.topology, m, p.undeformed, motion(p.deformed));
    for (const auto& [which, moved] : {std::pair{"undeformed moved", moved_undeformed},
                                       std::pair{"deformed moved", moved_deformed}}) {
      EXPECT_NEAR(moved.membrane, w.membrane, 1e-12 * w.membrane) << name << ", " << which;
      EXPECT_NEAR(moved.bending, w.bending, 1e-12 * w.bending) << name << ", " << which;
      std::printf("%s, %s: relative change membrane %.1e, bending %.1e\n", name.c_str(), which,
                  std::abs(moved.membrane - w.membrane) / w.membrane, std::abs(moved.bending - w.bending) / w.bending);
    }
  }
}

// Invariance to first order: neither gradient has a net force or torque.
// Each vertex sums a handful of element contributions; 1e-11 Σ|g_v| bounds
// the round-off of those sums.
TEST(DeformationEnergy, GradientOrthogonalToInfinitesimalRigidMotions) {
  for (const std::string name : {"finger", "icosphere", "coarse sphere"}) {
    const ShellPair& p = pair_named(name);
    const PairDerivatives d = derivatives(p, balanced_material(p), p.undeformed, p.deformed, false);
    const double deformed = test_support::rigid_motion_component(flatten(p.deformed), d.grad_deformed);
    const double undeformed = test_support::rigid_motion_component(flatten(p.undeformed), d.grad_undeformed);
    EXPECT_LE(deformed, 1e-11 * test_support::force_scale(d.grad_deformed)) << name << ", deformed";
    EXPECT_LE(undeformed, 1e-11 * test_support::force_scale(d.grad_undeformed)) << name << ", undeformed";
    std::printf("%s: rigid-motion component / Σ|g_v|: deformed %.1e, undeformed %.1e\n", name.c_str(),
                deformed / test_support::force_scale(d.grad_deformed),
                undeformed / test_support::force_scale(d.grad_undeformed));
  }
}

// ---------------------------------------------------------------------------
// A uniformly scaled sphere

struct Sphere {
  std::string file;
  Topology topology;
  Vertices vertices;
  double radius;  // mean vertex distance from the origin (the files store ~7 digits)
  double edge;    // mean edge length
};

Sphere load_sphere(const std::string& file) {
  const Mesh mesh = test_support::load_mesh(file);
  Sphere s{file, build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), file), mesh.vertices,
           mesh.vertices.rowwise().norm().mean(), 0.0};
  s.edge = test_support::mean_edge_length(s.topology, s.vertices);
  return s;
}

const std::vector<std::string> kSpheres{"sphere/unitSphere1.ply", "sphere/sphere_PLY_coarse0.ply",
                                        "sphere/unitSphere3.ply"};

// The sign convention of II (docs/model.md) needs outward normals: check the bundled spheres
// have them (positive enclosed volume, every face normal pointing away from
// the centre). All three are outward, so none is reoriented below. On the
// regular icospheres every II_k is then positive, close to |e_k|²/R. Not on
// the irregular sphere_PLY_coarse0 (valences 4 to 9): there the edge-normal
// II is not consistent, and 348 of 6140 faces have some II_k <= 0 (min
// II_k/|e_k|² = −0.85; an independent script agrees), so it is only counted.
TEST(DeformationEnergy, BundledSpheresAreOutward) {
  for (const std::string& file : kSpheres) {
    const Sphere s = load_sphere(file);
    double volume = 0.0;
    int inward = 0, non_positive_ii = 0;
    for (int f = 0; f < s.topology.num_faces(); ++f) {
      const test_support::FaceStencil st = test_support::face_stencil(s.topology, s.vertices, f);
      const Vec3 a = st.q.segment<3>(0), b = st.q.segment<3>(3), c = st.q.segment<3>(6);
      const Vec3 normal = (b - a).cross(c - a);
      volume += a.dot(b.cross(c)) / 6.0;
      if (normal.dot(a + b + c) <= 0.0) ++inward;
      if ((kernels::second_fundamental_form(st.q, st.mask, nullptr).array() <= 0.0).any()) ++non_positive_ii;
    }
    EXPECT_GT(volume, 0.0) << file;
    EXPECT_EQ(inward, 0) << file;
    EXPECT_TRUE(s.topology.boundary_edges.empty()) << file << " is not closed";
    if (file.find("unitSphere") != std::string::npos) {
      EXPECT_EQ(non_positive_ii, 0) << file;
    }
    std::printf("%s: %d of %d faces with some II_k <= 0\n", file.c_str(), non_positive_ii, s.topology.num_faces());
  }
}

// G = s² Ḡ on every face, so A = s² Id and
//   W_mem = Σ|T̄| · f(s),  f(s) = μ(s²−1) + λ/4 (s⁴−1) − (2μ+λ) log s,
// exactly up to round-off (1e-12). Against the continuum value 4πR² f(s) the
// only error is the area deficit of the inscribed polyhedron, O((ℓ/R)²) for
// mean edge ℓ: measured (1 − Σ|T̄|/4πR²)/(ℓ/R)² ≈ 0.21 on all three meshes,
// so bound by 0.25 (ℓ/R)², and require it to fall from the coarse icosphere
// (162 v) to the fine one (2562 v) and the fine one within 1 %.
TEST(DeformationEnergy, ScaledSphereMembraneMatchesClosedForm) {
  const Material m{kLambda, kMu, 1.0};
  std::map<std::string, double> errors;
  for (const std::string& file : kSpheres) {
    const Sphere s = load_sphere(file);
    const double area = total_area(s.topology, s.vertices);
    for (double scale : {0.5, 2.0}) {
      const double f = kMu * (scale * scale - 1) + kLambda / 4 * (std::pow(scale, 4) - 1) -
                       (2 * kMu + kLambda) * std::log(scale);
      const double w = deformation_energy(s.topology, m, s.vertices, scale * s.vertices).membrane;
      EXPECT_NEAR(w, area * f, 1e-12 * area * f) << file << ", s = " << scale;
      const double continuum = 4 * test_support::kPi * s.radius * s.radius * f;
      const double error = (continuum - w) / continuum;
      EXPECT_GT(error, 0.0) << file << ": an inscribed polyhedron has less area";
      EXPECT_LE(error, 0.25 * std::pow(s.edge / s.radius, 2)) << file << ", s = " << scale;
      errors[file] = error;
      std::printf("%s, s = %.1f: W_mem %.6f, continuum %.6f, relative error %.2e, (l/R)^2 %.2e\n", file.c_str(),
                  scale, w, continuum, error, std::pow(s.edge / s.radius, 2));
    }
  }
  EXPECT_LT(errors["sphere/unitSphere3.ply"], errors["sphere/unitSphere1.ply"]);
  EXPECT_LT(errors["sphere/unitSphere3.ply"], 0.01);
}

// II scales with s (unit normals unchanged, edges scale), so Δ = (s−1) ĪI and
// W_bend(s) = (s−1)² W_bend(2) exactly up to round-off (1e-12). The continuum
// value is 8π(s−1)²: shape operators 1/R and s/R pulled back differ by
// Q = (s−1)/R Id, ‖Q‖² = 2(s−1)²/R², area 4πR². The discrete value must
// approach it from the coarse icosphere (162 v, measured +0.89 %) to the fine
// one (2562 v, +0.072 %), the fine one within 1 %. The irregular
// sphere_PLY_coarse0 is far off (measured +63 %, confirmed by an independent
// script; see BundledSpheresAreOutward): only a regression bound of 70 %.
TEST(DeformationEnergy, ScaledSphereBendingMatchesClosedForm) {
  const Material m{kLambda, kMu, 1.0};
  std::map<std::string, double> errors;
  for (const std::string& file : kSpheres) {
    const Sphere s = load_sphere(file);
    const double unit = deformation_energy(s.topology, m, s.vertices, 2.0 * s.vertices).bending;
    for (double scale : {0.5, 2.0, 3.0}) {
      const double w = deformation_energy(s.topology, m, s.vertices, scale * s.vertices).bending;
      const double factor = (scale - 1) * (scale - 1);
      EXPECT_NEAR(w, factor * unit, 1e-12 * factor * unit) << file << ", s = " << scale;
    }
    const double continuum = 8 * test_support::kPi;
    errors[file] = std::abs(unit - continuum) / continuum;
    std::printf("%s: W_bend(s=2) %.6f, continuum 8 pi = %.6f, relative error %.2e\n", file.c_str(), unit, continuum,
                errors[file]);
  }
  EXPECT_LT(errors["sphere/unitSphere3.ply"], errors["sphere/unitSphere1.ply"]);
  EXPECT_LT(errors["sphere/unitSphere3.ply"], 0.01);
  EXPECT_LT(errors["sphere/sphere_PLY_coarse0.ply"], 0.7);
}

// ---------------------------------------------------------------------------
// Outside the domain

// A deformed triangle collapsed exactly (one vertex moved onto another) has
// det A = 0: the membrane term and W are +∞, nothing is NaN, whatever η.
TEST(DeformationEnergy, CollapsedTriangleGivesInfinity) {
  const ShellPair& p = pair_named("plate");
  const int face = 57;
  Vertices collapsed = p.deformed;
  collapsed.row(p.topology.faces(face, 2)) = collapsed.row(p.topology.faces(face, 1));
  for (double eta : {1e-3, 0.0}) {
    const Material m{kLambda, kMu, eta};
    FaceQuantities faces;
    const EnergyTerms terms = deformation_energy(p.topology, m, p.undeformed, collapsed, &faces);
    EXPECT_EQ(terms.membrane, kInfinity) << "η = " << eta;
    EXPECT_FALSE(std::isnan(terms.bending)) << "η = " << eta;
    EXPECT_EQ(terms.total(eta), kInfinity) << "η = " << eta << ", bending term " << terms.bending;
    EXPECT_EQ(faces.w_mem[face], kInfinity);
    EXPECT_FALSE(faces.w_bend.array().isNaN().any());
    PairDerivatives d;
    EXPECT_EQ(deformation_energy_derivatives(p.topology, m, p.undeformed, collapsed, d, true), kInfinity)
        << "η = " << eta;
    EXPECT_EQ(deformation_energy_derivatives(p.topology, m, p.undeformed, collapsed, d, false), kInfinity)
        << "η = " << eta;
  }
}

}  // namespace
}  // namespace shellnewton
