// The parts that make large paths fit: the 64-bit count of the Hessian's
// entries and its guard against 32-bit overflow, the product with the
// Hessian read from its upper triangle in place (any thread count), and the
// shell preconditioner with factors shared by groups of shells when their
// memory budget is small (docs/memory.md).

#include <gtest/gtest.h>

#include <shellnewton/errors.h>
#include <memory>
#include <shellnewton/path_energy.h>
#include <string>
#include <vector>

#include "energy/hessian_pattern.h"
#include "linalg/sparse_cholesky.h"
#include "solver_support.h"
#include "solvers/monitor.h"
#include "solvers/second_order_check.h"
#include "solvers/shell_preconditioner.h"
#include "solvers/steihaug_cg.h"

namespace shellnewton {
namespace {

using namespace test_support;
using detail::PreconditionerKind;

Eigen::SparseMatrix<double> path_hessian(const PathEnergy& e, const VectorXd& x) {
  Eigen::SparseMatrix<double> upper;
  EXPECT_TRUE(std::isfinite(e.hessian(x, upper)));
  return upper;
}

// The count from the degrees is the pattern's, with and without bending and fixed vertices.
TEST(HessianIndexWidth, CountMatchesThePattern) {
  const Scene finger = bundled_scene("finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt");
  const Scene plate = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  for (const Scene* scene : {&finger, &plate})
    for (int steps : {2, 3, 5})
      for (double eta : {0.0, 1e-3}) {
        Material material = kMaterial;
        material.eta = eta;
        const PathEnergy e = make_energy(*scene, steps, material);
        EXPECT_EQ(e.hessian_nonzeros(), e.hessian_pattern().nonZeros());
        const std::vector<detail::FaceStencil> stencils = detail::face_stencils(e.topology());
        const detail::HessianLayout layout =
            detail::build_hessian_layout(e.topology(), stencils, eta > 0, steps, e.fixed_vertices());
        EXPECT_EQ(detail::checked_hessian_nonzeros(layout.degree, steps), e.hessian_nonzeros());
      }
}

// A million free vertices of pattern degree 19 (the icosphere's two-ring
// stencil) give 1.89·10⁹ entries with K = 9 and 2.15·10⁹ with K = 10, past
// 2³¹ − 1 = 2.147·10⁹: the guard fires there and names the sizes.
TEST(HessianIndexWidth, GuardFiresBeforeOverflow) {
  const std::vector<int> degree(1000000, 19);
  EXPECT_EQ(detail::checked_hessian_nonzeros(degree, 9), 1893000000);
  try {
    detail::checked_hessian_nonzeros(degree, 10);
    ADD_FAILURE() << "no error for K = 10";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("2^31 - 1"), std::string::npos) << message;
    EXPECT_NE(message.find("1000000 free vertices"), std::string::npos) << message;
  }
}

// y = H x from the upper triangle for 1 to 7 threads (more threads than
// shells included): the same as Eigen's symmetric product.
TEST(SymmetricProductInPlace, AnyThreadCount) {
  const Scene scene = bundled_scene("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply");
  const PathEnergy e = make_energy(scene, 5);
  const Eigen::SparseMatrix<double> upper = path_hessian(e, e.linear_interpolation());
  detail::SymmetricProduct product(upper);
  product.set_values(upper);
  Rng rng(11);
  const VectorXd v = random_vector(rng, e.num_unknowns(), 1.0);
  const VectorXd expected = upper.selfadjointView<Eigen::Upper>() * v;
  for (int threads = 1; threads <= 7; ++threads) {
    VectorXd y;
    product.apply(v, y, threads);
    EXPECT_LE((y - expected).norm(), 1e-13 * expected.norm()) << threads << " threads";
  }
}

// With a budget for one or two factors, the shells share them; P M⁻¹ P stays
// symmetric, positive and blind to rigid motions, and preconditioned CG still
// solves H s = −b at the plate's minimiser (where H is positive definite on
// the complement of the rigid motions). The plate rolls up, so its shells'
// blocks differ: a shared factor takes far more iterations than a factor per
// shell (K = 4: 18 with 3 factors, 146 with 2, 383 with 1; K = 6: 21, 512
// and 763, the diagonal 539), the price of the budget where shells are not alike.
TEST(SharedShellFactors, BudgetGroupsShellsAndStillPreconditions) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 4);
  VectorXd x = e.linear_interpolation();
  ASSERT_EQ(solve(e, tight_options(e, x, Backend::kNewtonCG), x).status, Status::kConverged);
  const Eigen::SparseMatrix<double> upper = path_hessian(e, x);
  const int shells = e.steps() - 1;
  const Eigen::Index n = upper.rows() / shells;
  detail::SparseCholesky analysis;
  analysis.analyze(Eigen::SparseMatrix<double>(upper.topLeftCorner(n, n)),
                   detail::SparseCholesky::Ordering::kNestedDissection);
  const double one_factor = analysis.factor_bytes();
  ASSERT_GT(one_factor, 0.0);

  detail::SymmetricProduct product(upper);
  product.set_values(upper);
  Rng rng(5);
  VectorXd b;
  product.apply(random_vector(rng, x.size(), 1.0), b, 1);
  const VectorXd a = random_vector(rng, x.size(), 1.0), c = random_vector(rng, x.size(), 1.0);
  std::vector<int> iterations;
  for (const auto& [budget, factors] : std::vector<std::pair<double, int>>{
           {detail::ShellPreconditioner::kDefaultFactorBudget, shells}, {2.5 * one_factor, 2}, {1.0, 1}}) {
    SCOPED_TRACE(factors);
    detail::ShellPreconditioner m(PreconditionerKind::kTimeCoupled, upper, shells, true, budget);
    EXPECT_EQ(m.factor_count(), factors);
    long factorizations = 0;
    ASSERT_TRUE(m.update(upper, x, 2, factorizations));
    EXPECT_GE(factorizations, factors);
    VectorXd za, zc;
    m.apply(a, za, 2);
    m.apply(c, zc, 2);
    EXPECT_NEAR(c.dot(za), a.dot(zc), 1e-10 * za.norm() * c.norm());
    EXPECT_GT(a.dot(za), 0.0);
    const std::vector<Vertices> path = e.shells(x);
    VectorXd motion = VectorXd::Zero(x.size());
    const Eigen::Vector3d t(0.3, -0.2, 0.5), omega(0.7, 0.1, -0.4);
    for (Eigen::Index j = 0; j < e.num_free_vertices(); ++j)
      motion.segment<3>(3 * (2 * e.num_free_vertices() + j)) = t + omega.cross(Eigen::Vector3d(path[3].row(j)));
    VectorXd zm;
    m.apply(motion, zm, 2);
    EXPECT_LE(zm.norm(), 1e-9 * za.norm() * motion.norm() / a.norm());
    const detail::TrustRegionStep cg = detail::steihaug_cg(
        [&](const VectorXd& in, VectorXd& out) { product.apply(in, out, 2); },
        [&](const VectorXd& in, VectorXd& out) { m.apply(in, out, 2); }, b, std::numeric_limits<double>::infinity(),
        1e-6, 1000);
    EXPECT_EQ(cg.stop, detail::CgStop::kResidual);
    iterations.push_back(cg.iterations);
  }
  std::printf("CG iterations with %d, 2 and 1 shell factors: %d, %d, %d\n", shells, iterations[0], iterations[1],
              iterations[2]);
  EXPECT_LT(iterations[0], iterations[2]);
}

// auto does not try the inertia where newton-cg's shell blocks had to share
// factors (the whole path's factor is several times theirs): it estimates
// with the preconditioner newton-cg left. With a factor per shell, or the
// diagonal preconditioner (no factors), it tries.
TEST(SharedShellFactors, AutoEstimatesWhereTheShellFactorsShare) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 4);
  VectorXd x = e.linear_interpolation();
  ASSERT_EQ(solve(e, tight_options(e, x, Backend::kNewtonCG), x).status, Status::kConverged);
  const Eigen::SparseMatrix<double> upper = path_hessian(e, x);
  struct Case {
    PreconditionerKind kind;
    double budget;
    bool estimated;
  };
  const double full = detail::ShellPreconditioner::kDefaultFactorBudget;
  for (const Case& c : {Case{PreconditionerKind::kTimeCoupled, 1.0, true},
                        Case{PreconditionerKind::kTimeCoupled, full, false},
                        Case{PreconditionerKind::kDiagonal, full, false}}) {  // no factors: not shared ones
    SCOPED_TRACE(c.budget);
    SolverOptions o;
    SolverSummary summary;
    detail::SolveMonitor monitor(e, o, summary);
    auto left = std::make_unique<detail::ShellPreconditioner>(c.kind, upper, e, c.budget);
    long factorizations = 0;
    ASSERT_TRUE(left->update(upper, x, 2, factorizations));
    Eigen::SparseMatrix<double> storage;
    monitor.leave_for_the_check(storage, std::move(left));
    const detail::SecondOrderCheck check = detail::check_second_order(monitor, x);
    EXPECT_TRUE(check.checked) << check.description;
    EXPECT_TRUE(check.minimum) << check.description;
    EXPECT_EQ(check.estimated, c.estimated) << check.description;
    EXPECT_EQ(check.description.find("shared 1 factor") != std::string::npos, c.estimated) << check.description;
  }
}

// What newton-cg leaves the check: a Hessian it says is the exact one at the
// end point is used as it is (no second assembly), any other is assembled
// anew. A wrong left matrix (−H, negative definite) shows which happened.
TEST(LeftForTheCheck, TheExactHessianAtTheEndPointIsUsedAnyOtherIsAssembled) {
  const Scene plate = pinned_plate();
  PathEnergy e = make_energy(plate, 3);
  VectorXd x = e.linear_interpolation();
  ASSERT_EQ(solve(e, tight_options(e, x, Backend::kNewtonCG), x).status, Status::kConverged);
  const Eigen::SparseMatrix<double> negated = -path_hessian(e, x);
  const VectorXd elsewhere = x + VectorXd::Constant(x.size(), 1e-3);
  struct Case {
    const VectorXd* exact_at;
    bool used;
  };
  for (const Case& c : {Case{&x, true}, Case{&elsewhere, false}, Case{nullptr, false}}) {
    SCOPED_TRACE(c.used ? "at the end point" : c.exact_at ? "elsewhere" : "not said");
    SolverOptions o;
    o.second_order_method = SecondOrderMethod::kInertia;
    SolverSummary summary;
    detail::SolveMonitor monitor(e, o, summary);
    Eigen::SparseMatrix<double> storage = negated;
    monitor.leave_for_the_check(storage, nullptr, c.exact_at);
    const detail::SecondOrderCheck check = detail::check_second_order(monitor, x);
    EXPECT_TRUE(check.checked) << check.description;
    EXPECT_EQ(check.minimum, !c.used) << check.description;
  }
}

// A path whose whole-Hessian factor may not take the memory it needs:
// newton refuses before factorising, and newton-cg (which factorises only
// shell blocks) ends stationary, its end point not checked, saying why.
TEST(FactorMemoryLimit, NewtonRefusesAndTheCheckEstimatesInstead) {
  const Scene plate = pinned_plate();
  PathEnergy e = make_energy(plate, 3);
  const VectorXd start = e.linear_interpolation();
  SolverOptions o = tight_options(e, start, Backend::kNewton);
  o.factor_memory_limit = 1000.0;
  VectorXd x = start;
  try {
    solve(e, o, x);
    ADD_FAILURE() << "newton factorised past its limit";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("GB allowed"), std::string::npos) << error.what();
  }
  o.backend = Backend::kNewtonCG;
  const auto solve_with = [&](SecondOrderMethod method) {
    o.second_order_method = method;
    x = start;
    return solve(e, o, x);
  };
  const SolverSummary limited = solve_with(SecondOrderMethod::kInertia);
  EXPECT_EQ(limited.status, Status::kStationary) << limited.message;
  EXPECT_FALSE(limited.second_order_checked);
  EXPECT_NE(limited.message.find("not checked for a minimum: the Cholesky factor"), std::string::npos)
      << limited.message;
  const SolverSummary estimated = solve_with(SecondOrderMethod::kAutomatic);
  EXPECT_EQ(estimated.status, Status::kConverged) << estimated.message;
  EXPECT_TRUE(estimated.second_order_estimated);
  EXPECT_NE(estimated.message.find("the inertia's factor does not fit: the Cholesky factor"), std::string::npos)
      << estimated.message;
  o.factor_memory_limit = 0.0;  // this machine's memory: the inertia
  const SolverSummary checked = solve_with(SecondOrderMethod::kAutomatic);
  EXPECT_EQ(checked.status, Status::kConverged) << checked.message;
  EXPECT_TRUE(checked.second_order_checked);
  EXPECT_FALSE(checked.second_order_estimated);
}

}  // namespace
}  // namespace shellnewton
