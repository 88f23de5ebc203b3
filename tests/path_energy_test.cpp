// The path energy E = K Σ_k W[M_{k−1}, M_k] over the free unknowns
// (include/shellnewton/path_energy.h): finite differences of the assembled
// derivatives, an independent assembly from the pair-level derivatives, the
// value and its terms, thread independence, the sparsity pattern and the
// unknown layout, rigid invariance, and bad input.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "test_support.h"

namespace shellnewton {
namespace {

using test_support::Block;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::ShellPair;
using test_support::VectorXd;
using Sparse = Eigen::SparseMatrix<double>;

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kLambda = 1.3, kMu = 0.7;  // distinct, so a λ/μ mix-up shows
constexpr double kPerturbation = 0.05;      // of the mean edge: well inside the domain, far from any symmetry

// ---------------------------------------------------------------------------
// Cases: a pair of bundled shells, K and the fixed vertices

struct PathCase {
  ShellPair pair;
  int steps = 0;
  std::vector<int> fixed;
  double edge = 0.0;  // mean edge length of the start shell: the length scale
};

PathCase make_case(const std::string& start, const std::string& end, int steps, std::vector<int> fixed) {
  PathCase c{test_support::load_pair(start, end), steps, std::move(fixed), 0.0};
  c.edge = test_support::mean_edge_length(c.pair.topology, c.pair.undeformed);
  return c;
}

std::vector<int> fixed_file(const std::string& relative, int num_vertices) {
  return read_vertex_indices(test_support::data_path(relative), num_vertices);
}

// Loaded once per name.
const PathCase& path_case(const std::string& name) {
  static std::map<std::string, PathCase> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  PathCase c;
  if (name == "plate") {
    c = make_case("plate/plate121.ply", "plate/plate121_rolledA.ply", 3, {});
  } else if (name == "plate_fixed") {  // a few scattered vertices, listed unsorted
    c = make_case("plate/plate121.ply", "plate/plate121_rolledA.ply", 3, {60, 0, 17, 120, 93, 44});
  } else if (name == "double_square") {
    c = make_case("simple/double_square.ply", "simple/double_square_bent.ply", 2, {});
  } else if (name == "hemisphere") {
    c = make_case("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply", 4, {});
    c.fixed = fixed_file("hemisphere/hemisphere_fixed.txt", c.pair.topology.num_vertices);
  } else if (name == "finger") {
    c = make_case("finger/finger0.ply", "finger/finger1.ply", 3, {});
    c.fixed = fixed_file("finger/finger_fixed.txt", c.pair.topology.num_vertices);
  } else {
    throw std::invalid_argument("no path case " + name);
  }
  return cache.emplace(name, std::move(c)).first->second;
}

// One thread: on a shared machine the many short parallel regions of an
// evaluation cost more than they gain at these sizes; PathEnergyThreads
// covers several.
PathEnergy make_energy(const PathCase& c, const Material& m, int steps) {
  PathEnergy e(c.pair.topology, c.pair.undeformed, c.pair.deformed, steps, m, c.fixed);
  e.set_threads(1);
  return e;
}
PathEnergy make_energy(const PathCase& c, const Material& m) { return make_energy(c, m, c.steps); }

// The linear interpolation with every unknown moved by a Gaussian of
// kPerturbation × the mean edge: a generic point, not a stationary one.
VectorXd perturbed_path(const PathEnergy& e, const PathCase& c, std::uint64_t seed) {
  Rng rng(seed);
  return e.linear_interpolation() + test_support::random_vector(rng, e.num_unknowns(), kPerturbation * c.edge);
}

// W[M_{k−1}, M_k] of every step, from the pair-level code.
std::vector<EnergyTerms> pair_terms(const PathCase& c, const Material& m, const std::vector<Vertices>& shells) {
  std::vector<EnergyTerms> terms;
  for (std::size_t k = 1; k < shells.size(); ++k)
    terms.push_back(deformation_energy(c.pair.topology, m, shells[k - 1], shells[k]));
  return terms;
}

// λ, μ, and η = 0 or the η that makes the path's membrane and bending parts
// equal at the perturbed path, so an error in either shows at the same size.
Material material_for(const PathCase& c, bool bending) {
  Material m{kLambda, kMu, 0.0};
  if (!bending) return m;
  const PathEnergy e = make_energy(c, m);
  double membrane = 0.0, bend = 0.0;
  for (const EnergyTerms& t : pair_terms(c, m, e.shells(perturbed_path(e, c, 1)))) {
    membrane += t.membrane;
    bend += t.bending;
  }
  m.eta = membrane / bend;
  return m;
}

// The smallest triangle height (twice the area over the longest edge) in any
// shell of the path: the length over which the derivatives change.
double smallest_height(const PathEnergy& e, const VectorXd& x) {
  const Topology& t = e.topology();
  double smallest = kInfinity;
  for (const Vertices& shell : e.shells(x))
    for (int f = 0; f < t.num_faces(); ++f) {
      kernels::Vec<9> triangle;
      for (int i = 0; i < 3; ++i) triangle.segment<3>(3 * i) = shell.row(t.faces(f, i)).transpose();
      const kernels::Vec3 a = triangle.segment<3>(0), b = triangle.segment<3>(3), c = triangle.segment<3>(6);
      smallest = std::min(smallest, (b - a).cross(c - a).norm() / test_support::longest_edge(triangle));
    }
  return smallest;
}

// Central-difference step, relative to the smallest height (see section 1).
constexpr double kFdStep = 1e-4;
double fd_step(const PathEnergy& e, const VectorXd& x) { return kFdStep * smallest_height(e, x); }

// (f(x + h d) − f(x − h d)) / 2h for a scalar- or vector-valued f.
template <class Function>
auto central_difference(const Function& f, const VectorXd& x, const VectorXd& direction, double h) {
  using Result = decltype(f(x));
  return Result((f(x + h * direction) - f(x - h * direction)) / (2.0 * h));
}

test_support::ScalarFunction energy_of(const PathEnergy& e) {
  return [&e](const VectorXd& y) { return e.energy(y); };
}

test_support::VectorFunction gradient_of(const PathEnergy& e) {
  return [&e](const VectorXd& y) {
    VectorXd g;
    EXPECT_TRUE(std::isfinite(e.gradient(y, g)));
    return g;
  };
}

VectorXd gradient_at(const PathEnergy& e, const VectorXd& x) { return gradient_of(e)(x); }

// The exact Hessian, both triangles.
Sparse full_hessian(const PathEnergy& e, const VectorXd& x) {
  Sparse upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  return upper.selfadjointView<Eigen::Upper>();
}

// Both triangles of an upper-triangle Hessian, dense (small cases only).
MatrixXd dense_symmetric(const Sparse& upper) { return MatrixXd(Sparse(upper.selfadjointView<Eigen::Upper>())); }

// One named part per interior shell, for block-wise comparisons.
std::vector<std::pair<std::string, int>> shell_parts(const PathEnergy& e) {
  std::vector<std::pair<std::string, int>> parts;
  for (int k = 1; k < e.steps(); ++k) parts.emplace_back("shell " + std::to_string(k), 3 * e.num_free_vertices());
  return parts;
}

// Rows split by shell, all `cols` columns in each block.
std::vector<Block> shell_row_blocks(const PathEnergy& e, int cols) {
  std::vector<Block> blocks = test_support::segment_blocks(shell_parts(e));
  for (Block& b : blocks) b.cols = cols;
  return blocks;
}

// The free vertices in ascending order: the documented layout, rebuilt here.
std::vector<int> free_vertices(const PathEnergy& e) {
  std::vector<bool> is_fixed(static_cast<std::size_t>(e.num_vertices()), false);
  for (int v : e.fixed_vertices()) is_fixed[static_cast<std::size_t>(v)] = true;
  std::vector<int> kept;
  for (int v = 0; v < e.num_vertices(); ++v)
    if (!is_fixed[static_cast<std::size_t>(v)]) kept.push_back(v);
  return kept;
}

// The unknowns of shell k (1 <= k <= K−1) as a flat (x0, y0, z0, x1, ...) vector.
VectorXd shell_segment(const PathEnergy& e, const VectorXd& v, int k) {
  const Eigen::Index size = 3 * static_cast<Eigen::Index>(e.num_free_vertices());
  return v.segment((k - 1) * size, size);
}

// ---------------------------------------------------------------------------
// 1. Finite differences
//
// Central differences with step h = 1e-4 ℓ, ℓ the smallest triangle height
// in the path: the derivatives change on that scale (ℓ ~ 0.2 L on the plate,
// ~4e-3 L on the hemisphere, whose middle shell is nearly flat; L the mean
// edge), so truncation is O((h/ℓ)²) ~ 1e-8 relative (measured <= 2.5e-8).
// Round-off is O(ε F / h) in the differenced function F. Differencing ∇E its
// entries are local sums: ~1e-11. Differencing E, F is the whole path's
// energy while an entry of ∇E is local: ε (E / (ℓ |∇E|)) (ℓ / h), with
// E / (ℓ |∇E|) up to ~1e5 on the hemisphere, so up to ~1e-7 (measured
// 1.1e-7 there, <= 2.5e-8 elsewhere). Tolerance 1e-6 of the largest compared
// entry; a wrong or missing term is O(1) relative.

constexpr double kFdTolerance = 1e-6;
constexpr int kExhaustiveUnknowns = 1000;  // below this every coordinate is checked
constexpr int kSampledCoordinates = 24;
constexpr int kDirections = 3;

class PathEnergyFiniteDifferences : public ::testing::TestWithParam<std::tuple<std::string, bool>> {
 protected:
  void SetUp() override {
    const PathCase& c = path_case(std::get<0>(GetParam()));
    material_ = material_for(c, std::get<1>(GetParam()));
    energy_ = std::make_unique<PathEnergy>(make_energy(c, material_));
    x_ = perturbed_path(*energy_, c, 2);
    h_ = fd_step(*energy_, x_);
    Rng rng(3);
    const int n = static_cast<int>(energy_->num_unknowns());
    coordinates_ = test_support::random_indices(n, n <= kExhaustiveUnknowns ? n : kSampledCoordinates, rng);
    for (int d = 0; d < kDirections; ++d) {
      const VectorXd dir = test_support::random_vector(rng, n, 1.0);
      directions_.push_back(dir / dir.cwiseAbs().maxCoeff());  // unit step per coordinate at most
    }
  }
  const char* label() const { return name_.c_str(); }
  Material material_;
  std::unique_ptr<PathEnergy> energy_;
  VectorXd x_;
  double h_ = 0.0;
  std::vector<int> coordinates_;
  std::vector<VectorXd> directions_;
  std::string name_ = std::get<0>(GetParam()) + (std::get<1>(GetParam()) ? " bending" : " membrane");
};

TEST_P(PathEnergyFiniteDifferences, GradientMatchesEnergy) {
  const PathEnergy& e = *energy_;
  const VectorXd g = gradient_at(e, x_);
  const auto f = energy_of(e);
  const VectorXd fd = test_support::central_gradient(f, x_, h_, coordinates_);
  const VectorXd exact = test_support::select_rows(g, coordinates_);
  const int rows = static_cast<int>(coordinates_.size());
  EXPECT_TRUE(test_support::agree_blockwise(exact, fd, {{"coordinates", 0, rows, 0, 1}}, kFdTolerance));

  // Directional derivatives along dense random directions, relative to Σ |g_i d_i|.
  VectorXd directional(kDirections), fd_directional(kDirections);
  double scale = 0.0;
  for (int d = 0; d < kDirections; ++d) {
    const VectorXd& dir = directions_[static_cast<std::size_t>(d)];
    directional[d] = g.dot(dir);
    fd_directional[d] = central_difference(f, x_, dir, h_);
    scale = std::max(scale, g.cwiseProduct(dir).cwiseAbs().sum());
  }
  EXPECT_TRUE(test_support::agree_blockwise(directional, fd_directional, {{"directions", 0, kDirections, 0, 1}},
                                            kFdTolerance, scale));
  std::printf("%s: %d coordinates, h = %.2e L, relative FD error gradient %.2e, directional %.2e\n", label(),
              rows, h_ / path_case(std::get<0>(GetParam())).edge, test_support::relative_error(exact, fd),
              test_support::relative_error(directional, fd_directional, scale));
}

TEST_P(PathEnergyFiniteDifferences, HessianMatchesGradient) {
  const PathEnergy& e = *energy_;
  const Sparse H = full_hessian(e, x_);
  const auto g = gradient_of(e);
  const int cols = static_cast<int>(coordinates_.size());
  const MatrixXd exact = test_support::select_columns(H, coordinates_);
  const MatrixXd fd = test_support::central_jacobian(g, x_, h_, coordinates_);
  const bool exhaustive = cols == e.num_unknowns();
  EXPECT_TRUE(test_support::agree_blockwise(
      exact, fd, exhaustive ? test_support::square_blocks(shell_parts(e)) : shell_row_blocks(e, cols), kFdTolerance));

  // Hessian-vector products along dense random directions.
  MatrixXd product(e.num_unknowns(), kDirections), fd_product(e.num_unknowns(), kDirections);
  for (int d = 0; d < kDirections; ++d) {
    const VectorXd& dir = directions_[static_cast<std::size_t>(d)];
    product.col(d) = H * dir;
    fd_product.col(d) = central_difference(g, x_, dir, h_);
  }
  EXPECT_TRUE(test_support::agree_blockwise(product, fd_product, shell_row_blocks(e, kDirections), kFdTolerance));
  std::printf("%s: %d columns, h = %.2e L, relative FD error Hessian %.2e, Hessian-vector %.2e\n", label(), cols,
              h_ / path_case(std::get<0>(GetParam())).edge, test_support::relative_error(exact, fd),
              test_support::relative_error(product, fd_product));
}

// hessian() also returns E and ∇E; they are those of energy() and gradient()
// up to round-off: a value-only pass may evaluate the bending density by
// other code, whose rounding the thin triangles of the hemisphere amplify
// (measured 1.6e-14 there with such code, 0 with shared code), hence 1e-12.
TEST_P(PathEnergyFiniteDifferences, HessianReturnsEnergyAndGradient) {
  const PathEnergy& e = *energy_;
  Sparse H;
  VectorXd g_hessian, g;
  const double value = e.hessian(x_, H, &g_hessian);
  const double value_energy = e.energy(x_), value_gradient = e.gradient(x_, g);
  EXPECT_NEAR(value_energy, value, 1e-12 * value);
  EXPECT_NEAR(value_gradient, value, 1e-12 * value);
  EXPECT_LE(test_support::relative_error(g_hessian, g), 1e-12);
  std::printf("%s: hessian() vs energy(), gradient(): relative difference value %.2e, %.2e, gradient %.2e\n", label(),
              std::abs(value_energy - value) / value, std::abs(value_gradient - value) / value,
              test_support::relative_error(g_hessian, g));
}

std::string fd_name(const ::testing::TestParamInfo<std::tuple<std::string, bool>>& info) {
  return std::get<0>(info.param) + (std::get<1>(info.param) ? "_bending" : "_membrane");
}

INSTANTIATE_TEST_SUITE_P(Paths, PathEnergyFiniteDifferences,
                         ::testing::Combine(::testing::Values("plate", "plate_fixed", "double_square", "hemisphere",
                                                              "finger"),
                                            ::testing::Bool()),
                         fd_name);

// ---------------------------------------------------------------------------
// 2. Independent assembly from the pair-level derivatives
//
// The path derivatives over every vertex of the interior shells (vertex-major
// per shell): shell k collects ∂/∂M_k of W[M_{k−1}, M_k] (deformed) and of
// W[M_k, M_{k+1}] (undeformed); the coupling of shells k and k+1 is the mixed
// block of W[M_k, M_{k+1}]; everything times K.
struct PairAssembly {
  double energy = 0.0;
  VectorXd gradient;
  Sparse hessian;  // both triangles
};

PairAssembly assemble_from_pairs(const Topology& topology, const Material& m, const std::vector<Vertices>& shells) {
  const int steps = static_cast<int>(shells.size()) - 1;
  const Eigen::Index size = 3 * static_cast<Eigen::Index>(topology.num_vertices);
  PairAssembly out;
  out.gradient.setZero(size * (steps - 1));
  std::vector<Eigen::Triplet<double>> triplets;
  auto add = [&](const Sparse& block, Eigen::Index row, Eigen::Index col, bool transposed) {
    for (int j = 0; j < block.outerSize(); ++j)
      for (Sparse::InnerIterator it(block, j); it; ++it) {
        const Eigen::Index r = row + it.row(), c = col + it.col();
        triplets.emplace_back(transposed ? c : r, transposed ? r : c, steps * it.value());
      }
  };
  for (int k = 1; k <= steps; ++k) {
    PairDerivatives d;
    out.energy += deformation_energy_derivatives(topology, m, shells[k - 1], shells[k], d);
    const bool undeformed_free = k - 1 >= 1, deformed_free = k <= steps - 1;
    const Eigen::Index u = (k - 2) * size, v = (k - 1) * size;  // offsets of shells k−1 and k
    if (undeformed_free) {
      out.gradient.segment(u, size) += steps * d.grad_undeformed;
      add(d.hess_undeformed, u, u, false);
    }
    if (deformed_free) {
      out.gradient.segment(v, size) += steps * d.grad_deformed;
      add(d.hess_deformed, v, v, false);
    }
    if (undeformed_free && deformed_free) {
      add(d.hess_mixed, u, v, false);
      add(d.hess_mixed, u, v, true);
    }
  }
  out.energy *= steps;
  out.hessian.resize(size * (steps - 1), size * (steps - 1));
  out.hessian.setFromTriplets(triplets.begin(), triplets.end());
  return out;
}

// Index r of the path unknowns is coordinate free_coordinates[r] of the full assembly.
std::vector<int> free_coordinates(const PathEnergy& e) {
  std::vector<int> out;
  for (int k = 1; k < e.steps(); ++k)
    for (int v : free_vertices(e))
      for (int c = 0; c < 3; ++c) out.push_back(3 * ((k - 1) * e.num_vertices() + v) + c);
  return out;
}

class PathEnergyAssembly : public ::testing::TestWithParam<std::tuple<int, bool, bool>> {};

// Round-off only: both sum the same element terms in other orders, and the
// pair-level bending goes through the 36×36 kernel Hessian, so 1e-12 of the
// largest entry (measured ~1e-15) leaves room and catches any wrong block.
TEST_P(PathEnergyAssembly, MatchesPairLevelDerivatives) {
  const auto [steps, with_fixed, bending] = GetParam();
  const PathCase& c = path_case(with_fixed ? "plate_fixed" : "plate");
  const Material m = material_for(c, bending);
  const PathEnergy e = make_energy(c, m, steps);
  const VectorXd x = perturbed_path(e, c, 4);
  Sparse upper;
  VectorXd g;
  const double value = e.hessian(x, upper, &g);
  const MatrixXd H = dense_symmetric(upper);

  const PairAssembly pairs = assemble_from_pairs(c.pair.topology, m, e.shells(x));
  const std::vector<int> keep = free_coordinates(e);
  const MatrixXd H_pairs = MatrixXd(pairs.hessian)(keep, keep);
  const VectorXd g_pairs = pairs.gradient(keep);
  EXPECT_NEAR(value, pairs.energy, 1e-12 * pairs.energy);
  EXPECT_TRUE(test_support::agree_blockwise(g, g_pairs, test_support::segment_blocks(shell_parts(e)), 1e-12));
  EXPECT_TRUE(test_support::agree_blockwise(H, H_pairs, test_support::square_blocks(shell_parts(e)), 1e-12));
  std::printf("K = %d, %s, %s: relative difference to the pair assembly: gradient %.2e, Hessian %.2e\n", steps,
              with_fixed ? "fixed vertices" : "no fixed vertices", bending ? "bending" : "membrane",
              test_support::relative_error(g, g_pairs), test_support::relative_error(H, H_pairs));
}

std::string assembly_name(const ::testing::TestParamInfo<std::tuple<int, bool, bool>>& info) {
  return "K" + std::to_string(std::get<0>(info.param)) + (std::get<1>(info.param) ? "_fixed" : "_free") +
         (std::get<2>(info.param) ? "_bending" : "_membrane");
}

INSTANTIATE_TEST_SUITE_P(Plate, PathEnergyAssembly,
                         ::testing::Combine(::testing::Values(2, 3), ::testing::Bool(), ::testing::Bool()),
                         assembly_name);

// ---------------------------------------------------------------------------
// 3. The value, its terms, and the edge of the domain

// E and its step terms at a perturbed path, and the pair-level W of each step.
struct StepTerms {
  double value = 0.0;
  std::vector<EnergyTerms> reported, expected;
};

StepTerms step_terms(const PathCase& c, const Material& m) {
  const PathEnergy e = make_energy(c, m);
  const VectorXd x = perturbed_path(e, c, 5);
  StepTerms out;
  out.value = e.energy(x, &out.reported);
  out.expected = pair_terms(c, m, e.shells(x));
  EXPECT_EQ(out.reported.size(), out.expected.size());
  out.reported.resize(out.expected.size());
  return out;
}

// Round-off only (the same kernels summed in other orders): 1e-12.
TEST(PathEnergyValue, EqualsScaledSumOfPairEnergies) {
  for (const char* name : {"plate_fixed", "hemisphere"}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      SCOPED_TRACE(std::string(name) + (bending ? " bending" : " membrane"));
      const Material m = material_for(c, bending);
      const StepTerms t = step_terms(c, m);
      double sum = 0.0;
      for (std::size_t k = 0; k < t.expected.size(); ++k) {
        SCOPED_TRACE("step " + std::to_string(k + 1));
        sum += t.expected[k].total(m.eta);
        EXPECT_NEAR(t.reported[k].membrane, t.expected[k].membrane, 1e-12 * t.expected[k].membrane);
        if (bending) {
          EXPECT_NEAR(t.reported[k].bending, t.expected[k].bending, 1e-12 * t.expected[k].bending);
        }
      }
      EXPECT_NEAR(t.value, c.steps * sum, 1e-12 * c.steps * sum);
    }
  }
}

// EnergyTerms::bending is W_bend "not multiplied by η" (energy.h), so it is
// the pair's bending energy also when η = 0 leaves it out of the total.
TEST(PathEnergyValue, StepBendingTermReportedWhenEtaIsZero) {
  const StepTerms t = step_terms(path_case("plate"), material_for(path_case("plate"), false));
  for (std::size_t k = 0; k < t.expected.size(); ++k) {
    ASSERT_GT(t.expected[k].bending, 0.0);
    EXPECT_NEAR(t.reported[k].bending, t.expected[k].bending, 1e-12 * t.expected[k].bending) << "step " << k + 1;
  }
}

// K = 1 has no unknowns: E = W[start, end].
TEST(PathEnergyValue, SingleStepIsPairEnergy) {
  const PathCase& c = path_case("plate");
  const Material m = material_for(c, true);
  const PathEnergy e = make_energy(c, m, 1);
  EXPECT_EQ(e.num_unknowns(), 0);
  const VectorXd none;
  const double expected = deformation_energy(c.pair.topology, m, c.pair.undeformed, c.pair.deformed).total(m.eta);
  EXPECT_NEAR(e.energy(none), expected, 1e-12 * expected);
  VectorXd g;
  Sparse H;
  EXPECT_NEAR(e.gradient(none, g), expected, 1e-12 * expected);
  EXPECT_NEAR(e.hessian(none, H), expected, 1e-12 * expected);
  EXPECT_EQ(g.size(), 0);
  EXPECT_EQ(H.rows(), 0);
}

// Every entry point must give exactly +∞ (not NaN, not a finite value).
void expect_infinite_everywhere(const PathEnergy& e, const VectorXd& x) {
  VectorXd g;
  Sparse H;
  EXPECT_EQ(e.energy(x), kInfinity);
  EXPECT_EQ(e.gradient(x, g), kInfinity);
  EXPECT_EQ(e.hessian(x, H), kInfinity);
  EXPECT_EQ(e.hessian(x, H, &g), kInfinity);
}

// Moving one vertex of a face onto another makes the triangle collapse
// exactly (det A = 0) in that shell, whichever interior shell it is.
TEST(PathEnergyValue, CollapsedTriangleGivesInfinity) {
  const PathCase& c = path_case("plate");
  for (bool bending : {false, true}) {
    const PathEnergy e = make_energy(c, material_for(c, bending));
    const VectorXd x = perturbed_path(e, c, 6);
    const double value = e.energy(x);
    ASSERT_TRUE(std::isfinite(value));
    const int a = c.pair.topology.faces(7, 0), b = c.pair.topology.faces(7, 1);  // both free: no fixed vertices
    for (int k = 1; k < e.steps(); ++k) {
      SCOPED_TRACE(std::string(bending ? "bending" : "membrane") + ", shell " + std::to_string(k));
      std::vector<Vertices> shells = e.shells(x);
      shells[k].row(b) = shells[k].row(a);
      expect_infinite_everywhere(e, e.unknowns(shells));
    }
    EXPECT_EQ(e.energy(x), value) << "an evaluation outside the domain leaves no trace";
  }
}

TEST(PathEnergyValue, NonFiniteUnknownsGiveInfinity) {
  const PathCase& c = path_case("plate_fixed");
  const PathEnergy e = make_energy(c, material_for(c, true));
  const VectorXd x = perturbed_path(e, c, 7);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), kInfinity, -kInfinity}) {
    SCOPED_TRACE(bad);
    VectorXd y = x;
    y[y.size() / 2 + 1] = bad;
    expect_infinite_everywhere(e, y);
  }
}

// ---------------------------------------------------------------------------
// 4. Thread independence. The value sums the per-face terms in a fixed
// order, so it is bitwise independent of the thread count. Gradient and
// Hessian entries collect the contributions of several faces and steps in an
// order that depends on the schedule (one thread: step by step; several:
// colour classes and step parities when K < threads, else runs of steps
// with private sums for the shells between runs),
// so they agree to round-off: 1e-14 of the largest entry (measured ~2e-16).
// For a given thread count the result must be deterministic: repeated runs
// are bitwise equal (a race shows there).

Eigen::Index count_differing(const VectorXd& a, const VectorXd& b) {
  Eigen::Index differing = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i) differing += a[i] != b[i];
  return differing;
}

void expect_bitwise_equal(const VectorXd& a, const VectorXd& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  const Eigen::Index differing = count_differing(a, b);
  EXPECT_EQ(differing, 0) << what << ": " << differing << " entries differ, max relative difference "
                          << test_support::relative_error(a, b);
}

VectorXd hessian_values(const Sparse& H) { return Eigen::Map<const VectorXd>(H.valuePtr(), H.nonZeros()); }

// Everything one PathEnergy computes at x.
struct Evaluation {
  double energy = 0.0, gradient_value = 0.0, hessian_value = 0.0;
  VectorXd gradient, hessian_gradient, hessian;  // hessian: the value array in the pattern
};

Evaluation evaluate_all(const PathEnergy& e, const VectorXd& x) {
  Evaluation out;
  Sparse H;
  out.energy = e.energy(x);
  out.gradient_value = e.gradient(x, out.gradient);
  out.hessian_value = e.hessian(x, H, &out.hessian_gradient);
  out.hessian = hessian_values(H);
  return out;
}

TEST(PathEnergyThreads, ResultsIndependentOfThreadCount) {
  struct Setting {
    const char* name;
    int steps, threads;
  };
  for (const auto& [name, steps, threads] :
       {Setting{"finger", 3, 2}, Setting{"plate", 3, 2}, Setting{"plate", 6, 3}, Setting{"hemisphere", 4, 2},
        Setting{"plate", 2, 3}, Setting{"hemisphere", 8, 3}}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      const std::string label = std::string(name) + " K = " + std::to_string(steps) + ", " + std::to_string(threads) +
                                " threads, " + (bending ? "bending" : "membrane");
      SCOPED_TRACE(label);
      PathEnergy e = make_energy(c, material_for(c, bending), steps);
      const VectorXd x = perturbed_path(e, c, 8);
      ASSERT_EQ(e.threads(), 1);
      const Evaluation one = evaluate_all(e, x);
      e.set_threads(threads);
      ASSERT_EQ(e.threads(), threads);
      const Evaluation several = evaluate_all(e, x), again = evaluate_all(e, x);
      EXPECT_EQ(several.energy, one.energy);
      EXPECT_EQ(several.gradient_value, one.gradient_value);
      EXPECT_EQ(several.hessian_value, one.hessian_value);
      ASSERT_EQ(several.hessian.size(), one.hessian.size());
      EXPECT_LE(test_support::relative_error(several.gradient, one.gradient), 1e-14);
      EXPECT_LE(test_support::relative_error(several.hessian_gradient, one.hessian_gradient), 1e-14);
      EXPECT_LE(test_support::relative_error(several.hessian, one.hessian), 1e-14);
      expect_bitwise_equal(again.gradient, several.gradient, "gradient, repeated");
      expect_bitwise_equal(again.hessian_gradient, several.hessian_gradient, "gradient of hessian(), repeated");
      expect_bitwise_equal(again.hessian, several.hessian, "Hessian, repeated");
      std::printf("%s vs 1 thread: %ld of %ld gradient entries differ (max %.2e relative), %ld of %ld Hessian (%.2e)\n",
                  label.c_str(), static_cast<long>(count_differing(several.gradient, one.gradient)),
                  static_cast<long>(one.gradient.size()), test_support::relative_error(several.gradient, one.gradient),
                  static_cast<long>(count_differing(several.hessian, one.hessian)),
                  static_cast<long>(one.hessian.size()), test_support::relative_error(several.hessian, one.hessian));
    }
  }
}

// ---------------------------------------------------------------------------
// 5. The sparsity pattern and the layout of the unknowns

// Compressed storage arrays equal (values ignored).
::testing::AssertionResult same_structure(const Sparse& a, const Sparse& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols() || a.nonZeros() != b.nonZeros())
    return ::testing::AssertionFailure() << a.rows() << "x" << a.cols() << " with " << a.nonZeros() << " vs "
                                         << b.rows() << "x" << b.cols() << " with " << b.nonZeros();
  if (!a.isCompressed() || !b.isCompressed()) return ::testing::AssertionFailure() << "not compressed";
  if (!std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.outerSize() + 1, b.outerIndexPtr()) ||
      !std::equal(a.innerIndexPtr(), a.innerIndexPtr() + a.nonZeros(), b.innerIndexPtr()))
    return ::testing::AssertionFailure() << "different index arrays";
  return ::testing::AssertionSuccess();
}

using Entry = std::pair<Eigen::Index, Eigen::Index>;

std::set<Entry> entries(const Sparse& m) {
  std::set<Entry> out;
  for (int j = 0; j < m.outerSize(); ++j)
    for (Sparse::InnerIterator it(m, j); it; ++it) out.emplace(it.row(), it.col());
  return out;
}

// The upper-triangle entries that can be nonzero, from the topology alone:
// two free vertices of equal or neighbouring shells interact when they share
// a face (membrane) or a face's bending stencil (face and opposite vertices).
std::set<Entry> expected_pattern(const PathEnergy& e, bool bending) {
  const Topology& t = e.topology();
  std::vector<int> free_index(static_cast<std::size_t>(t.num_vertices), -1);
  const std::vector<int> free = free_vertices(e);
  for (std::size_t j = 0; j < free.size(); ++j) free_index[static_cast<std::size_t>(free[j])] = static_cast<int>(j);
  std::set<std::pair<int, int>> coupled;  // free vertex pairs
  for (int f = 0; f < t.num_faces(); ++f) {
    std::vector<int> stencil{t.faces(f, 0), t.faces(f, 1), t.faces(f, 2)};
    if (bending)
      for (int i = 0; i < 3; ++i)
        if (t.opposite_vertex(f, i) >= 0) stencil.push_back(t.opposite_vertex(f, i));
    for (int a : stencil)
      for (int b : stencil)
        if (free_index[static_cast<std::size_t>(a)] >= 0 && free_index[static_cast<std::size_t>(b)] >= 0)
          coupled.emplace(free_index[static_cast<std::size_t>(a)], free_index[static_cast<std::size_t>(b)]);
  }
  const Eigen::Index per_shell = 3 * static_cast<Eigen::Index>(e.num_free_vertices());
  std::set<Entry> out;
  for (int k = 1; k < e.steps(); ++k)
    for (int l = k; l <= std::min(k + 1, e.steps() - 1); ++l)
      for (const auto& [a, b] : coupled)
        for (int r = 0; r < 3; ++r)
          for (int s = 0; s < 3; ++s) {
            const Eigen::Index row = (k - 1) * per_shell + 3 * a + r, col = (l - 1) * per_shell + 3 * b + s;
            if (row <= col) out.emplace(row, col);
          }
  return out;
}

// A matrix of the pattern's size and nonzero count but another structure: the
// first nonzeros() positions of the upper triangle, column by column.
Sparse foreign_matrix(const Sparse& pattern) {
  const auto count = static_cast<std::size_t>(pattern.nonZeros());
  std::vector<Eigen::Triplet<double>> triplets;
  for (Eigen::Index col = 0; col < pattern.cols() && triplets.size() < count; ++col)
    for (Eigen::Index row = 0; row <= col && triplets.size() < count; ++row) triplets.emplace_back(row, col, 1.0);
  Sparse m(pattern.rows(), pattern.cols());
  m.setFromTriplets(triplets.begin(), triplets.end());
  return m;
}

TEST(PathEnergyPattern, HessianHasThePatternStructure) {
  for (const char* name : {"plate_fixed", "hemisphere"}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      SCOPED_TRACE(std::string(name) + (bending ? " bending" : " membrane"));
      const PathEnergy e = make_energy(c, material_for(c, bending));
      const Sparse& pattern = e.hessian_pattern();
      EXPECT_EQ(pattern.rows(), e.num_unknowns());
      EXPECT_EQ(pattern.cols(), e.num_unknowns());
      EXPECT_EQ(test_support::max_abs(pattern), 0.0);
      for (int j = 0; j < pattern.outerSize(); ++j)
        for (Sparse::InnerIterator it(pattern, j); it; ++it) ASSERT_LE(it.row(), it.col()) << "not upper triangular";

      Sparse fresh, reused;
      e.hessian(perturbed_path(e, c, 9), reused);
      const VectorXd x = perturbed_path(e, c, 10);
      e.hessian(x, fresh);
      e.hessian(x, reused);  // values of another point already stored there
      EXPECT_TRUE(same_structure(fresh, pattern));
      EXPECT_TRUE(same_structure(reused, pattern));
      expect_bitwise_equal(hessian_values(fresh), hessian_values(reused), "Hessian written over an old one");
      Sparse stale(3, 3);  // the wrong shape is replaced, not kept
      e.hessian(x, stale);
      EXPECT_TRUE(same_structure(stale, pattern));
    }
  }
}

// A matrix that only happens to have the pattern's size and nonzero count
// (say, reused from another path of the same size) must not be taken for one
// holding the pattern: values written into its structure would be misplaced.
TEST(PathEnergyPattern, HessianReplacesAForeignStructure) {
  const PathCase& c = path_case("plate_fixed");
  const PathEnergy e = make_energy(c, material_for(c, true));
  const VectorXd x = perturbed_path(e, c, 10);
  Sparse fresh, foreign = foreign_matrix(e.hessian_pattern());
  ASSERT_FALSE(same_structure(foreign, e.hessian_pattern()));
  e.hessian(x, fresh);
  e.hessian(x, foreign);
  EXPECT_TRUE(same_structure(foreign, e.hessian_pattern()));
  const MatrixXd expected = dense_symmetric(fresh), got = dense_symmetric(foreign);
  EXPECT_EQ(test_support::max_abs(got - expected), 0.0) << "of max " << test_support::max_abs(expected);
}

// η = 0 couples the one-ring, η > 0 the bending stencils; nothing more.
TEST(PathEnergyPattern, PatternIsTheStencilCoupling) {
  for (const char* name : {"plate_fixed", "double_square", "hemisphere"}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      SCOPED_TRACE(std::string(name) + (bending ? " bending" : " membrane"));
      const PathEnergy e = make_energy(c, material_for(c, bending));
      EXPECT_TRUE(entries(e.hessian_pattern()) == expected_pattern(e, bending));
    }
  }
}

// No entry of the exact Hessian is lost: every nonzero entry of the upper
// triangle of a finite-difference Hessian lies in the pattern. An entry of ∇E
// sums the terms of the faces around its vertex only, so where the exact
// Hessian vanishes structurally its difference is exactly zero: no threshold.
TEST(PathEnergyPattern, ContainsEveryFiniteDifferenceNonzero) {
  for (const char* name : {"plate_fixed", "double_square"}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      SCOPED_TRACE(std::string(name) + (bending ? " bending" : " membrane"));
      const PathEnergy e = make_energy(c, material_for(c, bending));
      const VectorXd x = perturbed_path(e, c, 11);
      const MatrixXd fd = test_support::central_jacobian(gradient_of(e), x, fd_step(e, x));
      const std::set<Entry> pattern = entries(e.hessian_pattern());
      int lost = 0, nonzero = 0;
      for (Eigen::Index col = 0; col < fd.cols(); ++col)
        for (Eigen::Index row = 0; row <= col; ++row) {
          if (fd(row, col) == 0.0) continue;
          ++nonzero;
          if (!pattern.count({row, col})) {
            if (lost == 0)
              ADD_FAILURE() << "entry (" << row << ", " << col << ") = " << fd(row, col) << " not in the pattern";
            ++lost;
          }
        }
      EXPECT_EQ(lost, 0);
      EXPECT_GT(nonzero, static_cast<int>(pattern.size()) / 2);  // the check is not vacuous
    }
  }
}

TEST(PathEnergyPattern, LayoutOfTheUnknowns) {
  const PathCase& c = path_case("plate_fixed");
  const PathEnergy e = make_energy(c, material_for(c, true));
  const int K = e.steps(), n = c.pair.topology.num_vertices;
  std::vector<int> fixed = c.fixed;
  std::sort(fixed.begin(), fixed.end());
  std::vector<int> reported = e.fixed_vertices();
  std::sort(reported.begin(), reported.end());
  EXPECT_EQ(reported, fixed);
  EXPECT_EQ(e.num_vertices(), n);
  EXPECT_EQ(e.num_free_vertices(), n - static_cast<int>(fixed.size()));
  EXPECT_EQ(e.num_unknowns(), 3 * static_cast<Eigen::Index>(n - static_cast<int>(fixed.size())) * (K - 1));

  const VectorXd x = perturbed_path(e, c, 12);
  const std::vector<Vertices> shells = e.shells(x);
  ASSERT_EQ(static_cast<int>(shells.size()), K + 1);
  EXPECT_TRUE(shells.front() == c.pair.undeformed);
  EXPECT_TRUE(shells.back() == c.pair.deformed);
  EXPECT_TRUE(e.unknowns(shells) == x);  // round trip, exactly

  // x[3 (f (k−1) + j) + c] is coordinate c of the j-th free vertex in shell k;
  // fixed vertices sit on the linear interpolation in every shell.
  const std::vector<int> free = free_vertices(e);
  const VectorXd linear = e.linear_interpolation();
  const double scale = c.pair.undeformed.cwiseAbs().maxCoeff() + c.pair.deformed.cwiseAbs().maxCoeff();
  for (int k = 1; k < K; ++k) {
    const double t = static_cast<double>(k) / K;
    const Vertices interpolated = (1.0 - t) * c.pair.undeformed + t * c.pair.deformed;
    const VectorXd shell = shell_segment(e, x, k), linear_shell = shell_segment(e, linear, k);
    for (std::size_t j = 0; j < free.size(); ++j) {
      const Eigen::Index at = 3 * static_cast<Eigen::Index>(j);
      EXPECT_TRUE(shells[k].row(free[j]).transpose() == shell.segment<3>(at))
          << "shell " << k << ", vertex " << free[j];
      EXPECT_LE((linear_shell.segment<3>(at) - interpolated.row(free[j]).transpose()).cwiseAbs().maxCoeff(),
                1e-15 * scale);
    }
    for (int v : fixed)
      EXPECT_LE((shells[k].row(v) - interpolated.row(v)).cwiseAbs().maxCoeff(), 1e-15 * scale)
          << "fixed vertex " << v << " of shell " << k;
  }
}

// ---------------------------------------------------------------------------
// 6. Rigid motions of one interior shell (no fixed vertices)

TEST(PathEnergyRigid, EnergyInvariantUnderRigidMotionOfOneShell) {
  for (const char* name : {"plate", "double_square"}) {
    const PathCase& c = path_case(name);
    const PathEnergy e = make_energy(c, material_for(c, true));
    const VectorXd x = perturbed_path(e, c, 13);
    const double value = e.energy(x);
    Rng rng(14);
    for (int k = 1; k < e.steps(); ++k) {
      SCOPED_TRACE(std::string(name) + ", shell " + std::to_string(k));
      std::vector<Vertices> shells = e.shells(x);
      // Translation of the size of the mesh: the rounding of moved coordinates is part of the error.
      shells[k] = test_support::random_rigid_motion(rng, 1.0)(shells[k]);
      const double moved = e.energy(e.unknowns(shells));
      EXPECT_NEAR(moved, value, 1e-12 * value);
      std::printf("%s, shell %d: relative energy change under a rigid motion %.2e\n", name, k,
                  std::abs(moved - value) / value);
    }
  }
}

// The gradient of shell k has no net force and no net torque; round-off is
// relative to Σ_v |g_v| (ε times the number of terms per entry and a margin).
TEST(PathEnergyRigid, GradientOrthogonalToInfinitesimalRigidMotions) {
  for (const char* name : {"plate", "double_square"}) {
    const PathCase& c = path_case(name);
    for (bool bending : {false, true}) {
      const PathEnergy e = make_energy(c, material_for(c, bending));
      const VectorXd x = perturbed_path(e, c, 15);
      const VectorXd g = gradient_at(e, x);
      for (int k = 1; k < e.steps(); ++k) {
        SCOPED_TRACE(std::string(name) + (bending ? " bending" : " membrane") + ", shell " + std::to_string(k));
        const VectorXd g_k = shell_segment(e, g, k);
        const double rigid = test_support::rigid_motion_component(shell_segment(e, x, k), g_k);
        const double scale = test_support::force_scale(g_k);
        EXPECT_LE(rigid, 1e-12 * scale);
        std::printf("%s %s, shell %d: rigid component of the gradient %.2e of %.3g\n", name,
                    bending ? "bending" : "membrane", k, rigid / scale, scale);
      }
    }
  }
}

// ---------------------------------------------------------------------------
// 7. Bad input

TEST(PathEnergyInput, RejectsBadInput) {
  const PathCase& c = path_case("plate");
  const Topology& t = c.pair.topology;
  const Vertices& a = c.pair.undeformed;
  const Vertices& b = c.pair.deformed;
  const Material good{kLambda, kMu, 1e-3};
  EXPECT_THROW(PathEnergy(t, a, b, 0, good), InputError);
  EXPECT_THROW(PathEnergy(t, a, b, -2, good), InputError);
  EXPECT_THROW(PathEnergy(t, a, b, 3, Material{kLambda, kMu, -1e-3}), InputError);
  EXPECT_THROW(PathEnergy(t, a, b, 3, Material{0.0, kMu, 1e-3}), InputError);
  EXPECT_THROW(PathEnergy(t, a, b, 3, good, {0, t.num_vertices}), InputError);
  EXPECT_THROW(PathEnergy(t, a, b, 3, good, {-1}), InputError);
  EXPECT_THROW(PathEnergy(t, a.topRows(a.rows() - 1), b, 3, good), InputError);
  EXPECT_NO_THROW(PathEnergy(t, a, b, 1, good, {0, t.num_vertices - 1}));

  PathEnergy e(t, a, b, 3, good);
  EXPECT_THROW(e.set_threads(0), InputError);
  VectorXd g;
  Sparse H;
  for (Eigen::Index size : {e.num_unknowns() - 1, e.num_unknowns() + 3, Eigen::Index{0}}) {
    SCOPED_TRACE(size);
    const VectorXd x = VectorXd::Zero(size);
    EXPECT_THROW(e.energy(x), InputError);
    EXPECT_THROW(e.gradient(x, g), InputError);
    EXPECT_THROW(e.hessian(x, H), InputError);
    EXPECT_THROW(e.shells(x), InputError);
  }
  EXPECT_THROW(e.unknowns(std::vector<Vertices>(3, a)), InputError);
}

}  // namespace
}  // namespace shellnewton
