// Folds (docs/folds.md): where two adjacent faces fold onto each other the
// edge normal N = (n + n')/|n + n'| of the bending energy is undefined. The
// measure min |n + n'| (kernels::min_edge_normal_sum, PathEnergy::
// min_edge_normal_sum); the model's singularity is a jump of E (N flips to
// −N), while the gradient stays bounded up to the fold and is E's true
// derivative there; the fold barrier (PathEnergy::set_fold_barrier); and
// the solves' rejection of a step that turns a face over (SolveMonitor::
// step_energy), which keeps newton and newton-cg out of folds on the plate's
// coarse levels.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>

#include "second_fundamental_form.h"
#include "solver_support.h"
#include "solvers/monitor.h"
#include "test_support.h"

namespace shellnewton {
namespace {

using Eigen::VectorXd;

// The square of four faces around vertex 0 (data/simple/square4.ply) as the
// middle shell of a path (K = 2, from the flat to the bent square), with corner 1 turned by `angle`
// about the edge 0–2: face (0,1,2) turns against face (0,2,3), and at
// angle π it lies on it. |n + n'| at that edge is 2 cos(angle/2).
struct FoldedSquare {
  test_support::ShellPair pair = test_support::load_pair("simple/square4.ply", "simple/square4_bent.ply");
  PathEnergy energy{pair.topology, pair.undeformed, pair.deformed, 2, Material{1.0, 1.0, 1e-2}};

  VectorXd path(double angle) const {
    Vertices middle = pair.undeformed;
    const Eigen::Vector3d axis = Eigen::Vector3d(-1, 1, 0).normalized(), p = middle.row(1).transpose();
    middle.row(1) = (std::cos(angle) * p + std::sin(angle) * axis.cross(p)).transpose();
    return energy.unknowns({pair.undeformed, middle, pair.deformed});
  }
};

TEST(FoldMeasure, IsTwiceTheCosineOfHalfTheDihedralAngle) {
  const FoldedSquare square;
  EXPECT_NEAR(square.energy.min_edge_normal_sum(square.path(0.0)), 2.0, 1e-14);
  for (double angle : {0.5, 2.0, 3.0, M_PI - 1e-3, M_PI - 1e-6})
    EXPECT_NEAR(square.energy.min_edge_normal_sum(square.path(angle)), 2 * std::cos(angle / 2), 1e-12) << angle;
}

// N is the bisector of n and n', both normal to the shared edge: a smooth
// function of their angles up to the fold itself, so ∇E stays bounded while
// |n + n'| falls by 1e4, and it is E's derivative there (central differences
// with steps far below |n + n'|). A gradient that explodes near a fold is
// therefore round-off: (I − N Nᵀ) ∂(n + n') / |n + n'| divides a cancelled
// O(|n + n'|) difference by |n + n'|.
TEST(FoldMeasure, GradientStaysBoundedUpToTheFoldAndIsTheTrueDerivative) {
  const FoldedSquare square;
  double first_norm = 0.0;
  for (double gap : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
    const VectorXd x = square.path(M_PI - gap);  // |n + n'| = 2 sin(gap/2) ≈ gap
    VectorXd g;
    ASSERT_TRUE(std::isfinite(square.energy.gradient(x, g)));
    if (first_norm == 0.0) first_norm = g.norm();
    EXPECT_LT(g.norm(), 10 * first_norm) << gap;
    const double h = 1e-3 * gap;
    VectorXd direction = g.normalized();
    const double slope =
        (square.energy.energy(x + h * direction) - square.energy.energy(x - h * direction)) / (2 * h);
    EXPECT_NEAR(slope, g.norm(), 1e-4 * g.norm()) << gap;
  }
  EXPECT_GT(first_norm, 0.0);
}

// E itself stays bounded but jumps across the fold, where N flips to −N.
TEST(FoldMeasure, EnergyJumpsAcrossTheFold) {
  const FoldedSquare square;
  const double before = square.energy.energy(square.path(M_PI - 1e-6));
  const double after = square.energy.energy(square.path(M_PI + 1e-6));
  ASSERT_TRUE(std::isfinite(before));
  ASSERT_TRUE(std::isfinite(after));
  EXPECT_GT(std::abs(after - before), 1e-3 * std::abs(before));
}

TEST(FoldBarrier, MakesAFoldOutsideTheDomainAndLeavesTheRestAlone) {
  FoldedSquare square;
  EXPECT_EQ(square.energy.fold_barrier(), 0.0);  // the paper's energy by default
  const VectorXd folded = square.path(M_PI - 2e-4), bent = square.path(2.0);
  const double paper_folded = square.energy.energy(folded), paper_bent = square.energy.energy(bent);
  ASSERT_TRUE(std::isfinite(paper_folded));
  square.energy.set_fold_barrier(1e-3);
  EXPECT_EQ(square.energy.energy(folded), std::numeric_limits<double>::infinity());
  VectorXd g;
  EXPECT_EQ(square.energy.gradient(folded, g), std::numeric_limits<double>::infinity());
  EXPECT_EQ(square.energy.energy(bent), paper_bent);
  EXPECT_THROW(square.energy.set_fold_barrier(-1.0), InputError);
  EXPECT_THROW(square.energy.set_fold_barrier(2.0), InputError);
}

// Corner 1 turns faces (0,1,2) and (0,4,1) by `angle` (both normals reach a
// right angle at angle π/2).
TEST(FlipRejection, AStepThatTurnsAFaceByMoreThanARightAngleIsOutsideTheLineSearch) {
  FoldedSquare square;
  const SolverOptions options;
  SolverSummary summary;
  detail::SolveMonitor monitor(square.energy, options, summary);
  const VectorXd flat = square.path(0.0), turned = square.path(1.5), over = square.path(1.65);
  EXPECT_FALSE(monitor.flips_a_face(flat, turned));
  EXPECT_TRUE(monitor.flips_a_face(flat, over));
  EXPECT_FALSE(monitor.flips_a_face(turned, over)) << "judged from where the step starts";
  EXPECT_EQ(monitor.step_energy(flat, turned), square.energy.energy(turned));
  EXPECT_EQ(monitor.step_energy(flat, over), std::numeric_limits<double>::infinity());
  EXPECT_TRUE(std::isfinite(square.energy.energy(over))) << "E itself is defined there";
}

// The coarsest two levels of the plate rolled up (98 and 327 vertices, K = 2,
// no fixed vertices). From the linear interpolation, whose middle shell is
// compressed, newton's first unit step turned rows of faces over and it
// stopped at the fold barrier (docs/folds.md, "Steps that flip a face"), as
// newton-cg did on the 98-vertex level. Now both reach one verified minimum,
// far from any fold.
TEST(FlipRejection, TheCoarsePlateLevelsConvergeToOneMinimumAwayFromFolds) {
  using namespace test_support;
  const Scene plate = bundled_scene("plate/plate4SD.ply", "plate/plate4SD_rolledA.ply");
  DecimationOptions decimation;
  decimation.levels = 3;
  const Hierarchy hierarchy = Hierarchy::build(plate.topology, plate.start, plate.end, plate.fixed, decimation);
  for (int l = 0; l < 2; ++l) {
    const Level& level = hierarchy.level(l);
    PathEnergy e(level.topology, level.start, level.end, 2, kMaterial, level.fixed_vertices);
    const VectorXd start = e.linear_interpolation();
    double newton_energy = 0.0;
    for (const Backend backend : {Backend::kNewton, Backend::kNewtonCG}) {
      VectorXd x = start;
      const SolverSummary s = solve(e, tight_options(e, start, backend), x);
      SCOPED_TRACE(to_string(backend) + " on level " + std::to_string(l));
      ASSERT_TRUE(s.converged()) << s.message;
      EXPECT_GT(e.min_edge_normal_sum(x), 1.9) << "every dihedral angle below 50°";
      if (backend == Backend::kNewton) newton_energy = s.path_energy;
      EXPECT_NEAR(s.path_energy, newton_energy, 1e-7 * newton_energy);
    }
  }
}

}  // namespace
}  // namespace shellnewton
