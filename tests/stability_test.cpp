// Where methods fail: the rigid modes the fixed vertices leave (one rule,
// rigid_modes.h), the second-order check at the end of every solve
// (second_order_check.h, against a dense eigen-decomposition), leaving a
// saddle (saddle_escape.h) with every backend, the stall rule and the time
// limit (monitor.h).
//
// The saddle: a hexagonal cap (a centre, a ring of 6 and a rim of 12
// vertices) bulging up, and its mirror image bulging down, with K = 2. The
// path from one to the other through a flat, compressed middle shell is a
// stationary point of E (found here by Newton's method on ∇E = 0 from the
// linear interpolation, dense and unsafeguarded, which converges to the
// nearest stationary point) and not a minimum: snapping the middle shell up
// or down lowers E. Its index depends on η (rim fixed, height 0.5, dense
// eigenvalues): 7 for η = 1e-3 (every free vertex pops), 6 for 1e-2, 1 for
// 3e-2 (the snap of the whole cap: the classic snap-through saddle), 0 for
// 0.1 and more (bending too stiff: the flat middle shell is the minimum).

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"
#include "solvers/rigid_modes.h"
#include "solvers/second_order_check.h"

namespace shellnewton {
namespace {

using namespace test_support;

// The hexagonal cap: centre 0, ring 1..6 at radius 1, rim 7..18 (corners at
// radius 2, edge midpoints between them), heights `centre` and `ring`.
Scene hexagonal_cap(double height, const std::vector<int>& fixed) {
  Topology topology;
  Vertices up(19, 3), down(19, 3);
  const auto direction = [](int k) {
    const double angle = M_PI / 3 * k;
    return Eigen::RowVector3d(std::cos(angle), std::sin(angle), 0.0);
  };
  up.row(0) << 0, 0, height;
  std::vector<Eigen::Vector3i> faces;
  for (int k = 0; k < 6; ++k) {
    const int ring = 1 + k, next_ring = 1 + (k + 1) % 6, corner = 7 + 2 * k, middle = 8 + 2 * k,
              next_corner = 7 + 2 * ((k + 1) % 6);
    up.row(ring) = direction(k);
    up(ring, 2) = 0.6 * height;
    up.row(corner) = 2 * direction(k);
    up.row(middle) = direction(k) + direction(k + 1);
    faces.push_back({0, ring, next_ring});
    faces.push_back({ring, corner, middle});
    faces.push_back({ring, middle, next_ring});
    faces.push_back({next_ring, middle, next_corner});
  }
  Faces f(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t i = 0; i < faces.size(); ++i) f.row(static_cast<Eigen::Index>(i)) = faces[i].transpose();
  down = up;
  down.col(2) *= -1;
  Scene s{"hexagonal_cap", build_topology(f, 19, "hexagonal cap"), up, down, fixed};
  return s;
}

std::vector<int> rim() {
  std::vector<int> r;
  for (int v = 7; v < 19; ++v) r.push_back(v);
  return r;
}

MatrixXd dense_hessian(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  return MatrixXd(Eigen::SparseMatrix<double>(upper.selfadjointView<Eigen::Upper>()));
}

// The eigenvalues of H on the orthogonal complement of the rigid modes (Q its orthonormal basis).
VectorXd eigenvalues_less_rigid_modes(const PathEnergy& e, const VectorXd& x) {
  const MatrixXd h = dense_hessian(e, x);
  MatrixXd modes = MatrixXd::Zero(x.size(), 0);
  const std::vector<MatrixXd> bases = detail::rigid_mode_bases(e, x);
  for (std::size_t s = 0; s < bases.size(); ++s) {
    MatrixXd column_block = MatrixXd::Zero(x.size(), bases[s].cols());
    column_block.middleRows(static_cast<Eigen::Index>(s) * bases[s].rows(), bases[s].rows()) = bases[s];
    MatrixXd joined(x.size(), modes.cols() + column_block.cols());
    joined << modes, column_block;
    modes = joined;
  }
  const Eigen::JacobiSVD<MatrixXd> svd(modes.cols() > 0 ? modes : MatrixXd::Zero(x.size(), 1), Eigen::ComputeFullU);
  const MatrixXd complement = svd.matrixU().rightCols(x.size() - modes.cols());
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(complement.transpose() * h * complement).eigenvalues();
}

// Newton's method on ∇E = 0 (dense; the rigid null space cut off): the stationary point nearest to x.
VectorXd stationary_point(const PathEnergy& e, VectorXd x) {
  for (int iteration = 0; iteration < 30; ++iteration) {
    VectorXd g;
    e.gradient(x, g);
    if (g.norm() < 1e-13) break;
    const Eigen::SelfAdjointEigenSolver<MatrixXd> eigen(dense_hessian(e, x));
    const VectorXd values = eigen.eigenvalues();
    VectorXd inverse = VectorXd::Zero(values.size());
    for (Eigen::Index i = 0; i < values.size(); ++i)
      if (std::abs(values[i]) > 1e-9 * values.cwiseAbs().maxCoeff()) inverse[i] = 1.0 / values[i];
    x -= eigen.eigenvectors() * inverse.asDiagonal() * (eigen.eigenvectors().transpose() * g);
  }
  return x;
}

// ---------------------------------------------------------------------------
// Rigid modes

TEST(RigidModes, CountFollowsTheRankOfTheFixedVertices) {
  // The flat plate to itself: the diagonal stays a line in every shell.
  Scene plate = bundled_scene("plate/plate121.ply", "plate/plate121.ply");
  // 0: none; {60}: the centre; {0, 120}: two corners; {0, 60, 120}: a diagonal
  // (collinear); {0, 10, 60}: not collinear.
  const std::pair<std::vector<int>, int> cases[] = {
      {{}, 6}, {{60}, 3}, {{0, 120}, 1}, {{0, 60, 120}, 1}, {{0, 10, 60}, 0}};
  for (const auto& [fixed, modes] : cases) {
    plate.fixed = fixed;
    const PathEnergy e = make_energy(plate, 3);
    const VectorXd x = perturbed_interpolation(e, plate, 0.05, 3);
    const std::vector<int> counts = detail::rigid_mode_counts(e, x);
    ASSERT_EQ(counts.size(), 2u);
    for (int count : counts) EXPECT_EQ(count, modes) << fixed.size() << " fixed";
    EXPECT_EQ(detail::has_rigid_modes(e, x), modes > 0);
    // E is flat along every mode: ∇E · v = 0 at any x (a rigid motion of one shell keeping its fixed vertices).
    VectorXd g;
    e.gradient(x, g);
    const std::vector<MatrixXd> bases = detail::rigid_mode_bases(e, x);
    for (std::size_t s = 0; s < bases.size(); ++s)
      for (Eigen::Index m = 0; m < bases[s].cols(); ++m) {
        const VectorXd v = bases[s].col(m);
        const double along = g.segment(static_cast<Eigen::Index>(s) * v.size(), v.size()).dot(v);
        EXPECT_LE(std::abs(along), 1e-9 * g.norm() * v.norm()) << fixed.size() << " fixed, mode " << m;
      }
  }
}

// Near-collinear fixed vertices pin (relative tolerance): a diagonal with its
// middle vertex moved off the line by 1e-4 of the plate's size leaves none.
TEST(RigidModes, NearlyCollinearFixedVerticesPin) {
  std::vector<Eigen::Vector3d> line = {{-1, -1, 0}, {0, 0, 0}, {1, 1, 0}};
  EXPECT_EQ(detail::unpinned_rigid_motions(line, 1.0).cols(), 1);
  line[1].z() = 1e-4;
  EXPECT_EQ(detail::unpinned_rigid_motions(line, 1.0).cols(), 0);
  EXPECT_EQ(detail::unpinned_rigid_motions({{0, 0, 0}}, 1.0).cols(), 3);
  EXPECT_EQ(detail::unpinned_rigid_motions({}, 1.0).cols(), 6);
}

// Every backend converges to a verified minimum, agreeing with newton, on a
// path with 1, 2 and collinear fixed vertices (the same rule decides the
// modes everywhere: a backend that kept a pinned mode or missed a free one
// would fail to converge or report a saddle there).
class RigidModeBackends : public ::testing::TestWithParam<BackendCase> {};

TEST_P(RigidModeBackends, ConvergeWithPartlyPinnedShells) {
  const BackendCase& c = GetParam();
  for (const std::vector<int>& fixed : std::vector<std::vector<int>>{{0}, {3, 4}, {3, 4, 8}}) {
    Scene s = bundled_scene("simple/double_square.ply", "simple/double_square_bent.ply");
    s.fixed = fixed;
    PathEnergy e = make_energy(s, 3);
    const std::string label = c.label + ", double square with " + std::to_string(fixed.size()) + " fixed";
    SCOPED_TRACE(label);
    const VectorXd start = e.linear_interpolation();
    VectorXd reference = start, x = start;
    const SolverSummary newton = solve(e, tight_options(e, start), reference);
    ASSERT_EQ(newton.status, Status::kConverged) << newton.message;
    SolverOptions o = c.options(e, start);
    o.gradient_tolerance = c.relative_tolerance("double_square_K3") * gradient_norm(e, start);
    o.max_iterations = std::max(c.max_iterations, 400);  // kinsol takes 100 (direct) and ~150 (krylov) with 2 fixed
    const SolverSummary summary = solve_and_print(label, e, o, x);
    ASSERT_EQ(summary.status, Status::kConverged) << summary.message;
    EXPECT_TRUE(summary.second_order_checked);
    EXPECT_EQ(summary.negative_eigenvalues, 0);
    EXPECT_EQ(summary.rigid_modes, 2 * (fixed.size() == 1 ? 3 : 1));
    EXPECT_NEAR(summary.path_energy, newton.path_energy, c.energy_agreement * newton.path_energy);
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, RigidModeBackends, ::testing::ValuesIn(backend_cases()),
                         [](const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; });

// ---------------------------------------------------------------------------
// The second-order check against a dense eigen-decomposition

struct SaddleCase {
  std::string label;
  std::vector<int> fixed;
  int rigid_modes;
  double eta = 1e-3;
};

// η where the cap's flat middle shell is a saddle of index 1 (above).
constexpr double kSnapEta = 3e-2;

class SecondOrderCheck : public ::testing::TestWithParam<SaddleCase> {};

TEST_P(SecondOrderCheck, ReportsTheSaddlesIndexAndLowestEigenvalue) {
  const SaddleCase& c = GetParam();
  const Scene s = hexagonal_cap(0.5, c.fixed);
  PathEnergy e = make_energy(s, 2, Material{1.0, 1.0, c.eta});
  const VectorXd saddle = stationary_point(e, e.linear_interpolation());
  ASSERT_LT(gradient_norm(e, saddle), 1e-11);
  const VectorXd eigenvalues = eigenvalues_less_rigid_modes(e, saddle);
  const int index = static_cast<int>((eigenvalues.array() < 0).count());
  std::printf("%s: %td unknowns, %d rigid modes, dense: index %d, lowest eigenvalue %.10e, next %.3e\n",
              c.label.c_str(), saddle.size(), c.rigid_modes, index, eigenvalues[0], eigenvalues[1]);
  ASSERT_GE(index, 1) << "not a saddle";

  SolverOptions o;
  o.gradient_tolerance = 1e-10;
  o.max_saddle_escapes = 0;
  o.threads = 1;
  VectorXd x = saddle;
  const SolverSummary summary = solve_and_print(c.label, e, o, x);
  EXPECT_EQ(summary.status, Status::kSaddle) << summary.message;
  EXPECT_TRUE(summary.second_order_checked);
  EXPECT_EQ(summary.rigid_modes, c.rigid_modes);
  EXPECT_EQ(summary.negative_eigenvalues, index);
  EXPECT_NEAR(summary.lowest_eigenvalue, eigenvalues[0], 1e-8 * eigenvalues.cwiseAbs().maxCoeff());
  EXPECT_NE(summary.message.find("index " + std::to_string(index)), std::string::npos) << summary.message;
  EXPECT_EQ(x, saddle);
  EXPECT_EQ(summary.saddle_escapes, 0);
}

// The estimate (no factor of the whole path) at the same saddles: a direction
// of certain negative curvature, whose Rayleigh quotient bounds the lowest
// eigenvalue from above; the index is not counted.
TEST_P(SecondOrderCheck, TheEstimateFindsNegativeCurvature) {
  const SaddleCase& c = GetParam();
  const Scene s = hexagonal_cap(0.5, c.fixed);
  PathEnergy e = make_energy(s, 2, Material{1.0, 1.0, c.eta});
  const VectorXd saddle = stationary_point(e, e.linear_interpolation());
  const VectorXd eigenvalues = eigenvalues_less_rigid_modes(e, saddle);
  SolverOptions o;
  o.gradient_tolerance = 1e-10;
  o.max_saddle_escapes = 0;
  o.threads = 1;
  o.second_order_method = SecondOrderMethod::kEstimate;
  VectorXd x = saddle;
  const SolverSummary summary = solve_and_print(c.label + " (estimate)", e, o, x);
  EXPECT_EQ(summary.status, Status::kSaddle) << summary.message;
  EXPECT_TRUE(summary.second_order_checked);
  EXPECT_TRUE(summary.second_order_estimated);
  EXPECT_EQ(summary.negative_eigenvalues, -1);
  EXPECT_LT(summary.lowest_eigenvalue, 0.0);
  EXPECT_GE(summary.lowest_eigenvalue, eigenvalues[0] - 1e-10 * eigenvalues.cwiseAbs().maxCoeff());
  EXPECT_NE(summary.message.find("negative curvature"), std::string::npos) << summary.message;
}

// A diagonal operator's spectrum: `negative`, then 119 values spread evenly in
// the logarithm from 1 to 10^decades.
VectorXd spectrum_with_one_negative(double negative, double decades) {
  constexpr int kSize = 120;
  VectorXd spectrum(kSize);
  spectrum[0] = negative;
  for (int i = 1; i < kSize; ++i) spectrum[i] = std::pow(10.0, decades * (i - 1) / (kSize - 2));
  return spectrum;
}

// Lanczos's residual test proves only that a Ritz value is near some
// eigenvalue. On a spectrum spread over 12 decades the lowest Ritz value has
// a small residual, relative to the spread, long before the one negative
// eigenvalue emerges at the bottom: told that one is there (accept_below = 0,
// as the check does after an LDLᵀ with negative pivots), Lanczos goes on
// until a negative Ritz value emerges: its vector a direction of negative
// curvature, its value an upper bound of the lowest eigenvalue.
TEST(LowestEigenpair, GoesOnToNegativeCurvatureWhereTheInertiaSaysThereIsSome) {
  const VectorXd spectrum = spectrum_with_one_negative(-1.0, 12.0);
  const int size = static_cast<int>(spectrum.size());
  const auto multiply = [&](const VectorXd& in, VectorXd& out) { out = spectrum.cwiseProduct(in); };
  const auto identity = [](VectorXd&) {};
  const detail::Eigenpair plain = detail::lowest_eigenpair(multiply, identity, size, size, 1e-8);
  const detail::Eigenpair told = detail::lowest_eigenpair(multiply, identity, size, size, 1e-8, 0.0);
  std::printf("lowest Ritz value: %.6e after %d iterations; told of a negative one: %.12f after %d\n", plain.value,
              plain.iterations, told.value, told.iterations);
  EXPECT_GT(plain.value, 0.0);  // the trap
  EXPECT_LT(told.value, 0.0);
  EXPECT_GE(told.value, -1.0 - 1e-12);
  EXPECT_NEAR(told.vector.dot(spectrum.cwiseProduct(told.vector)), told.value, 1e-9 * spectrum.maxCoeff());
}

// Where plain Lanczos is capped before its Ritz values go below zero, the
// check runs it on (H + δI)⁻¹ from its LDLᵀ (second_order_check.cpp): there
// the negative eigenvalue nearest zero is the extreme one, and a few steps
// find it exactly.
TEST(LowestEigenpair, OnTheInverseTheNegativeEigenvalueNearestZeroIsExtreme) {
  constexpr int kCap = 30;
  const VectorXd spectrum = spectrum_with_one_negative(-1e-3, 8.0);
  const Eigen::Index size = spectrum.size();
  const auto multiply = [&](const VectorXd& in, VectorXd& out) { out = spectrum.cwiseProduct(in); };
  const auto inverse = [&](const VectorXd& in, VectorXd& out) { out = in.cwiseQuotient(spectrum); };
  const auto identity = [](VectorXd&) {};
  const detail::Eigenpair plain = detail::lowest_eigenpair(multiply, identity, size, kCap, 1e-8, 0.0);
  const detail::Eigenpair inverted = detail::lowest_eigenpair(inverse, identity, size, kCap, 1e-8, 0.0);
  std::printf("plain: %.3e after %d steps; on the inverse: %.12e after %d\n", plain.value, plain.iterations,
              1.0 / inverted.value, inverted.iterations);
  EXPECT_GT(plain.value, 0.0);  // capped before it goes below zero
  ASSERT_LT(inverted.value, 0.0);
  EXPECT_NEAR(1.0 / inverted.value, -1e-3, 1e-12);
  EXPECT_LT(inverted.iterations, kCap);
}

INSTANTIATE_TEST_SUITE_P(Shells, SecondOrderCheck,
                         ::testing::Values(SaddleCase{"rim_fixed", rim(), 0}, SaddleCase{"two_fixed", {7, 13}, 1},
                                           SaddleCase{"one_fixed", {0}, 3}, SaddleCase{"none_fixed", {}, 6},
                                           SaddleCase{"rim_fixed_index_1", rim(), 0, kSnapEta}),
                         [](const ::testing::TestParamInfo<SaddleCase>& c) { return c.param.label; });

// At a minimum the check says so, and skipping it leaves the status stationary.
TEST(SecondOrderCheckOption, SkippedCheckEndsStationary) {
  const Scene s = hexagonal_cap(0.5, rim());
  PathEnergy e = make_energy(s, 2);
  VectorXd x = e.linear_interpolation();
  SolverOptions o = tight_options(e, x);
  const SolverSummary minimum = solve_and_print("hexagonal cap", e, o, x);
  ASSERT_EQ(minimum.status, Status::kConverged) << minimum.message;
  EXPECT_TRUE(minimum.second_order_checked);
  EXPECT_EQ(minimum.negative_eigenvalues, 0);
  EXPECT_GT(eigenvalues_less_rigid_modes(e, x)[0], 0.0);
  EXPECT_NE(minimum.message.find("a verified minimum"), std::string::npos) << minimum.message;
  o.second_order_check = false;
  const SolverSummary unchecked = solve(e, o, x);
  EXPECT_EQ(unchecked.status, Status::kStationary) << unchecked.message;
  EXPECT_FALSE(unchecked.second_order_checked);
  EXPECT_EQ(unchecked.negative_eigenvalues, -1);
  EXPECT_NE(unchecked.message.find("not checked"), std::string::npos) << unchecked.message;
}

// At the minimum the estimate agrees; `auto` estimates where the inertia's
// factor does not fit, and `inertia` then leaves the end point unchecked.
TEST(SecondOrderCheckOption, EstimateWhereTheFactorDoesNotFit) {
  const Scene s = hexagonal_cap(0.5, rim());
  PathEnergy e = make_energy(s, 4);  // 3 shells: M is not H
  VectorXd x = e.linear_interpolation();
  SolverOptions o = tight_options(e, x);
  ASSERT_EQ(solve(e, o, x).status, Status::kConverged);
  o.second_order_method = SecondOrderMethod::kEstimate;
  const SolverSummary estimated = solve_and_print("hexagonal cap (estimate)", e, o, x);
  EXPECT_EQ(estimated.status, Status::kConverged) << estimated.message;
  EXPECT_TRUE(estimated.second_order_estimated);
  EXPECT_EQ(estimated.negative_eigenvalues, 0);
  EXPECT_NE(estimated.message.find("a minimum by estimate"), std::string::npos) << estimated.message;

  o.factor_memory_limit = 1.0;  // bytes: no factor of the path fits
  o.second_order_method = SecondOrderMethod::kAutomatic;
  const SolverSummary automatic = solve(e, o, x);
  EXPECT_EQ(automatic.status, Status::kConverged) << automatic.message;
  EXPECT_TRUE(automatic.second_order_estimated);
  EXPECT_NE(automatic.message.find("does not fit"), std::string::npos) << automatic.message;
  o.second_order_method = SecondOrderMethod::kInertia;
  const SolverSummary inertia = solve(e, o, x);
  EXPECT_EQ(inertia.status, Status::kStationary) << inertia.message;
  EXPECT_FALSE(inertia.second_order_checked);
  EXPECT_NE(inertia.message.find("not checked"), std::string::npos) << inertia.message;
}

// The pencil's lowest eigenvalue against a dense generalised
// eigen-decomposition, on the range of a projection removing two directions.
TEST(PencilLanczos, MatchesTheDenseGeneralisedEigenvalue) {
  const Eigen::Index n = 60;
  std::srand(7);
  const MatrixXd random = MatrixXd::Random(n, n);
  MatrixXd a = (random + random.transpose()) / 2;
  a.diagonal().array() += 2.0;  // a few negative eigenvalues
  const MatrixXd r = MatrixXd::Random(n, n);
  const MatrixXd m = a.cwiseAbs().rowwise().sum().asDiagonal().toDenseMatrix() + 0.1 * (r * r.transpose()) / n;
  const MatrixXd m_inverse = m.inverse();
  const Eigen::HouseholderQR<MatrixXd> qr(MatrixXd::Random(n, 2));
  const MatrixXd removed = MatrixXd(qr.householderQ()).leftCols(2);
  const MatrixXd kept = MatrixXd(qr.householderQ()).rightCols(n - 2);
  const auto project = [&](VectorXd& v) { v -= removed * (removed.transpose() * v); };
  const detail::LinearMap multiply = [&](const VectorXd& in, VectorXd& out) { out = a * in; };
  const detail::LinearMap precondition = [&](const VectorXd& in, VectorXd& out) {
    VectorXd projected = in;
    project(projected);
    out = m_inverse * projected;
    project(out);
  };
  const MatrixXd pencil_m = (kept.transpose() * m_inverse * kept).inverse();
  const Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd> dense(kept.transpose() * a * kept, pencil_m);
  const double lowest = dense.eigenvalues()[0];
  ASSERT_LT(lowest, 0.0);
  const detail::PencilEigenpair pair = detail::lowest_pencil_eigenpair(multiply, precondition, project, n, n, 1e-10);
  std::printf("dense %.12e, Lanczos %.12e after %d steps (residual %.2e)\n", lowest, pair.value, pair.iterations,
              pair.residual);
  EXPECT_TRUE(pair.converged);
  EXPECT_NEAR(pair.value, lowest, 1e-8 * std::abs(lowest));
  ASSERT_EQ(pair.vector.size(), n);
  EXPECT_NEAR(pair.vector.norm(), 1.0, 1e-12);
  EXPECT_LT((removed.transpose() * pair.vector).norm(), 1e-10);
  EXPECT_LT(pair.vector.dot(a * pair.vector), 0.0);
}

// ---------------------------------------------------------------------------
// Every backend started exactly on the saddle leaves it for a verified minimum.

class LeavesTheSaddle : public ::testing::TestWithParam<BackendCase> {};

TEST_P(LeavesTheSaddle, EndsAtAVerifiedMinimum) {
  const BackendCase& c = GetParam();
  const Scene s = hexagonal_cap(0.5, rim());
  PathEnergy e = make_energy(s, 2, Material{1.0, 1.0, kSnapEta});
  const VectorXd start = e.linear_interpolation();
  const VectorXd saddle = stationary_point(e, start);
  SolverOptions o = c.options(e, start);
  o.gradient_tolerance = c.relative_tolerance("plate_K3") * gradient_norm(e, start);
  o.max_iterations = c.max_iterations;
  ASSERT_LE(gradient_norm(e, saddle), o.gradient_tolerance);
  const VectorXd eigenvalues = eigenvalues_less_rigid_modes(e, saddle);
  ASSERT_LT(eigenvalues[0], 0.0);
  ASSERT_GT(eigenvalues[1], 0.0);  // index 1
  VectorXd x = saddle;
  const SolverSummary summary = solve_and_print(c.label + " from the saddle", e, o, x);
  ASSERT_EQ(summary.status, Status::kConverged) << summary.message;
  EXPECT_GE(summary.saddle_escapes, 1);
  EXPECT_LE(summary.saddle_escapes, o.max_saddle_escapes);
  EXPECT_EQ(summary.negative_eigenvalues, 0);
  EXPECT_LT(summary.path_energy, e.energy(saddle));
  EXPECT_GT(eigenvalues_less_rigid_modes(e, x)[0], 0.0);
  EXPECT_NE(summary.message.find("saddle escape"), std::string::npos) << summary.message;
  int escapes = 0;
  for (std::size_t k = 0; k < summary.history.size(); ++k) {
    EXPECT_EQ(summary.history[k].iteration, static_cast<int>(k));
    escapes += summary.history[k].saddle_escape;
  }
  EXPECT_EQ(escapes, summary.saddle_escapes);
  EXPECT_TRUE(holds_the_end_state(summary, e, x));
}

INSTANTIATE_TEST_SUITE_P(Backends, LeavesTheSaddle, ::testing::ValuesIn(backend_cases()),
                         [](const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; });

// ---------------------------------------------------------------------------
// Snap-through from the linear interpolation (docs/stability.md,
// "Snap-through"): the cap turned inside out through its fixed rim, from the
// linear interpolation, whose middle shell is the flat, compressed cap.

struct SnapCase {
  int steps;
  double eta;
};

// newton's verified minimum from the linear interpolation, and `c`'s solve from there.
struct SnapRun {
  PathEnergy energy;
  VectorXd x;
  SolverSummary newton, summary;
};

SnapRun snap_through(const BackendCase& c, const SnapCase& snap) {
  const Scene s = hexagonal_cap(0.5, rim());
  SnapRun run{make_energy(s, snap.steps, Material{1.0, 1.0, snap.eta}), {}, {}, {}};
  const VectorXd start = run.energy.linear_interpolation();
  VectorXd reference = start;
  run.newton = solve(run.energy, tight_options(run.energy, start), reference);
  SolverOptions o = c.options(run.energy, start);
  o.gradient_tolerance = c.relative_tolerance("plate_K3") * gradient_norm(run.energy, start);
  o.max_iterations = c.max_iterations;
  run.x = start;
  char label[96];
  std::snprintf(label, sizeof label, ", cap snap-through (K = %d, eta = %g) from the linear interpolation", snap.steps,
                snap.eta);
  run.summary = solve_and_print(c.label + label, run.energy, o, run.x);
  return run;
}

void expect_newtons_minimum(const SnapRun& run) {
  ASSERT_EQ(run.newton.status, Status::kConverged) << run.newton.message;
  ASSERT_EQ(run.summary.status, Status::kConverged) << run.summary.message;
  EXPECT_TRUE(run.summary.second_order_checked);
  EXPECT_EQ(run.summary.negative_eigenvalues, 0);
  EXPECT_NEAR(run.summary.path_energy, run.newton.path_energy, 1e-6 * run.newton.path_energy);
  EXPECT_GT(run.energy.min_edge_normal_sum(run.x), 1.0);  // no edge near a fold
}

class SnapThrough : public ::testing::TestWithParam<BackendCase> {};

// η = 3e-2 (the snap of the whole cap, K = 2): every backend, kinsol too,
// ends at newton's minimum.
TEST_P(SnapThrough, EveryBackendEndsAtNewtonsMinimum) {
  const SnapRun run = snap_through(GetParam(), {2, kSnapEta});
  expect_newtons_minimum(run);
  EXPECT_TRUE(holds_the_end_state(run.summary, run.energy, run.x));
}

// The thin cap (η = 1e-3, K = 4), the hemisphere in small: the descent
// methods with second-order models (newton, newton-cg, ipopt) end at
// newton's minimum (newton-cg did not before it modelled E by the projected
// Hessian far from the minimiser: it ended at another, E 40 % higher, after
// 46 iterations); dfp, lbfgs and kinsol (its phased Jacobian) at a verified
// minimum, that other one. kinsol with the exact Jacobian throughout, drawn
// to saddles, ends at one and says so, or at a fold, or (its Newton steps
// bounded in length) at the iteration limit, its J indefinite throughout.
TEST_P(SnapThrough, ThinCapEndsAtAVerifiedMinimumOrSaysWhyNot) {
  const BackendCase& c = GetParam();
  SnapRun run = snap_through(c, {4, 1e-3});
  const SolverSummary& summary = run.summary;
  if (c.backend == Backend::kNewton || c.backend == Backend::kNewtonCG || c.backend == Backend::kIpopt) {
    expect_newtons_minimum(run);
  } else {
    ASSERT_EQ(summary.status, Status::kConverged) << summary.message;
    EXPECT_EQ(summary.negative_eigenvalues, 0);
    EXPECT_GT(summary.path_energy, 1.2 * run.newton.path_energy);  // the other minimum
  }
  if (c.backend == Backend::kKinsol) {
    SolverOptions o = c.options(run.energy, run.energy.linear_interpolation());
    o.gradient_tolerance = summary.gradient_tolerance;
    o.max_iterations = c.max_iterations;
    o.kinsol_jacobian = KinsolJacobian::kExact;
    VectorXd x = run.energy.linear_interpolation();
    const SolverSummary exact = solve_and_print(c.label + ", exact Jacobian", run.energy, o, x);
    ASSERT_NE(exact.status, Status::kConverged) << exact.message;
    const char* why = exact.status == Status::kSaddle          ? "not left"
                      : exact.status == Status::kMaxIterations ? "J indefinite in"
                                                                 : "folds";
    const bool says_why = exact.message.find(why) != std::string::npos;
    EXPECT_NE(exact.message.rfind("NONE", 0), 0u) << "a flag KINSOL does not name, named: " << exact.message;
    EXPECT_TRUE(says_why) << exact.message;
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, SnapThrough, ::testing::ValuesIn(backend_cases()),
                         [](const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; });

// ---------------------------------------------------------------------------
// Stalls and the time limit

// From the minimiser with tolerance 0 nothing decreases E beyond its
// round-off: every backend stops within the stall window of its last
// progress (or its own round-off test stops it first), saying why.
class Stalls : public ::testing::TestWithParam<BackendCase> {};

TEST_P(Stalls, EndWithinTheStallWindow) {
  const BackendCase& c = GetParam();
  const Scene s = hexagonal_cap(0.5, rim());
  PathEnergy e = make_energy(s, 2);
  VectorXd x = e.linear_interpolation();
  ASSERT_EQ(solve(e, tight_options(e, x), x).status, Status::kConverged);
  SolverOptions o = c.options(e, x);
  o.gradient_tolerance = 0.0;
  o.max_iterations = 10000;
  o.stall_iterations = 2;
  const SolverSummary summary = solve_and_print(c.label + " at the minimum, tolerance 0", e, o, x);
  EXPECT_TRUE(summary.status == Status::kStalled || summary.status == Status::kLineSearchFailed) << summary.message;
  if (summary.status != Status::kStalled) {
    EXPECT_LE(summary.iterations, 2 * o.stall_iterations);
    return;
  }
  EXPECT_NE(summary.message.find("round-off"), std::string::npos) << summary.message;
  // The rule: the stall ends `stall_iterations` after the last iteration that
  // made progress, E below its best beyond its round-off or ‖∇E‖ below half
  // its smallest (at the floor ‖∇E‖ sets such a record only by chance).
  const std::vector<IterationRecord>& history = summary.history;
  ASSERT_FALSE(history.empty());
  int last_progress = 0;
  double best_energy = history[0].path_energy, best_gradient_norm = history[0].gradient_norm;
  for (std::size_t i = 1; i < history.size(); ++i) {
    const IterationRecord& r = history[i];
    if (r.path_energy < best_energy - 1e-13 * std::abs(best_energy) || r.gradient_norm < 0.5 * best_gradient_norm) {
      last_progress = r.iteration;
      best_gradient_norm = std::min(best_gradient_norm, r.gradient_norm);
    }
    best_energy = std::min(best_energy, r.path_energy);
  }
  EXPECT_EQ(summary.iterations, last_progress + o.stall_iterations);
}

INSTANTIATE_TEST_SUITE_P(Backends, Stalls, ::testing::ValuesIn(backend_cases()),
                         [](const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; });

// The time limit ends a long solve (dfp to tolerance 0 on the plate) soon
// after it passes, with its status.
TEST(TimeLimit, EndsALongSolve) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 3);
  VectorXd x = e.linear_interpolation();
  SolverOptions o = tight_options(e, x, Backend::kDfp);
  o.gradient_tolerance = 0.0;
  o.max_iterations = 1000000;
  o.stall_iterations = 0;
  o.max_time = 0.5;
  const SolverSummary summary = solve(e, o, x);
  std::printf("%s after %d iterations, %.3f s: %s\n", to_string(summary.status).c_str(), summary.iterations,
              summary.timings.total, summary.message.c_str());
  EXPECT_EQ(summary.status, Status::kTimeLimit) << summary.message;
  EXPECT_GT(summary.timings.total, 0.5);
  EXPECT_LT(summary.timings.total, 5.0);
  EXPECT_NE(summary.message.find("time limit"), std::string::npos) << summary.message;
  EXPECT_TRUE(holds_the_end_state(summary, e, x));
}

TEST(TimeLimit, InvalidValuesAreRejected) {
  SolverOptions o;
  o.max_time = -1;
  EXPECT_FALSE(o.validate().empty());
  o.max_time = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(o.validate().empty());
  o.max_time = 0;
  o.stall_iterations = -1;
  EXPECT_FALSE(o.validate().empty());
}

}  // namespace
}  // namespace shellnewton
