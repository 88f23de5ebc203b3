// Folds (docs/folds.md): where two adjacent faces fold onto each other the
// edge normal N = (n + n')/|n + n'| of the bending energy is undefined. The
// measure min |n + n'| (kernels::min_edge_normal_sum, PathEnergy::
// min_edge_normal_sum); the model's singularity is a jump of E (N flips to
// −N), while the gradient stays bounded up to the fold and is E's true
// derivative there; and the fold barrier (PathEnergy::set_fold_barrier).

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>

#include "second_fundamental_form.h"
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

}  // namespace
}  // namespace shellnewton
