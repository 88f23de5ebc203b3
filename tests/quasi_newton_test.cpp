// The quasi-Newton backends dfp and lbfgs (src/solvers/quasi_newton.cpp) and
// their strong Wolfe line search (src/solvers/line_search.cpp): the line
// search on its own (conditions, +∞ values, failures), the dense DFP on a
// quadratic, the limited-memory DFP against the dense one, skipped updates,
// the strong Wolfe conditions along real solves, the round-off floor. (The
// interface every backend shares and the agreement with Newton's path energy
// on the small scenes are tested in backend_interface_test.)
//
// Every solve runs on one thread (ctest runs two test processes at once).

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdio>
#include <limits>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "solver_support.h"
#include "solvers/line_search.h"
#include "solvers/quasi_newton.h"

namespace shellnewton {
namespace {

using namespace test_support;
using namespace detail;
using test_support::MatrixXd;
using test_support::Rng;
using test_support::VectorXd;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kC1 = 1e-4, kC2 = 0.9;

// Both strong Wolfe conditions at step t, from values and slopes computed by the caller.
::testing::AssertionResult strong_wolfe_holds(double value0, double slope0, double t, double value, double slope,
                                              double c1 = kC1, double c2 = kC2) {
  if (!(t > 0)) return ::testing::AssertionFailure() << "step " << t << " is not positive";
  if (!(value <= value0 + c1 * t * slope0))
    return ::testing::AssertionFailure() << "no sufficient decrease at t = " << t << ": " << value << " > " << value0
                                         << " + c1 t " << slope0;
  if (!(std::abs(slope) <= c2 * std::abs(slope0)))
    return ::testing::AssertionFailure() << "curvature fails at t = " << t << ": |" << slope << "| > c2 |" << slope0
                                         << "|";
  return ::testing::AssertionSuccess();
}

// ---------------------------------------------------------------------------
// 1. The line search on its own

struct LineProblem {
  std::string name;
  std::function<double(double)> value, slope;
};

// Moré & Thuente's (1994) first three test functions and a function that is
// +∞ beyond t = 0.3 (a domain boundary like a collapsing triangle).
std::vector<LineProblem> line_problems() {
  const double beta = 0.004;
  return {
      {"-t/(t²+2)", [](double t) { return -t / (t * t + 2); },
       [](double t) { return (t * t - 2) / ((t * t + 2) * (t * t + 2)); }},
      {"(t+β)⁵−2(t+β)⁴", [=](double t) { return std::pow(t + beta, 5) - 2 * std::pow(t + beta, 4); },
       [=](double t) { return 5 * std::pow(t + beta, 4) - 8 * std::pow(t + beta, 3); }},
      {"oscillating", [](double t) { return -t + 0.01 * std::sin(50 * t) - 0.5 * t + 0.5 * t * t; },
       [](double t) { return -1.5 + 0.5 * std::cos(50 * t) + t; }},
      {"barrier at 0.3", [](double t) { return t < 0.3 ? (t - 1) * (t - 1) - 0.01 * std::log(0.3 - t) : kInf; },
       [](double t) { return 2 * (t - 1) + 0.01 / (0.3 - t); }},
  };
}

TEST(LineSearch, AcceptsOnlyStrongWolfePointsFromAnyInitialStep) {
  for (const LineProblem& p : line_problems()) {
    for (double initial : {1e-3, 1e-1, 1.0, 10.0, 1e3}) {
      const LineFunction phi = [&](double t, double* slope) {
        if (slope) *slope = p.slope(t);
        return p.value(t);
      };
      const double value0 = p.value(0), slope0 = p.slope(0);
      const LineSearchResult r = strong_wolfe_line_search(phi, value0, slope0, initial, {kC1, kC2, 50});
      SCOPED_TRACE(p.name + " from t = " + std::to_string(initial));
      ASSERT_EQ(r.status, LineSearchStatus::kAccepted) << r.reason;
      EXPECT_TRUE(r.reason.empty());
      EXPECT_TRUE(strong_wolfe_holds(value0, slope0, r.step, p.value(r.step), p.slope(r.step)));
      EXPECT_EQ(r.value, p.value(r.step));
      EXPECT_GE(r.slope_evaluations, 1);
      EXPECT_LE(r.value_evaluations, 50);
      std::printf("%-16s t0 = %6g: t = %.6g after %d values, %d slopes, %d infinite\n", p.name.c_str(), initial,
                  r.step, r.value_evaluations, r.slope_evaluations, r.infinite_values);
    }
  }
}

TEST(LineSearch, BacktracksFromInfiniteValues) {
  const LineProblem barrier = line_problems().back();
  int slope_calls_at_infinity = 0;
  const LineFunction phi = [&](double t, double* slope) {
    const double value = barrier.value(t);
    if (slope) {
      slope_calls_at_infinity += std::isinf(value);
      *slope = barrier.slope(t);
    }
    return value;
  };
  const LineSearchResult r = strong_wolfe_line_search(phi, barrier.value(0), barrier.slope(0), 100.0, {});
  ASSERT_EQ(r.status, LineSearchStatus::kAccepted) << r.reason;
  EXPECT_GE(r.infinite_values, 5);  // 100 → 0.3 by bisection takes 9 halvings
  EXPECT_LT(r.step, 0.3);
  EXPECT_EQ(slope_calls_at_infinity, 0);  // slopes only where E decreased enough
}

// φ(t) = −t before a barrier at t = 1: φ' never rises, so no strong Wolfe
// point exists, and the search takes the last point before the barrier.
TEST(LineSearch, TakesTheSufficientDecreaseAtABarrier) {
  const LineFunction slide = [](double t, double* slope) {
    if (slope) *slope = -1.0;
    return t < 1.0 ? -t : kInf;
  };
  const LineSearchResult r = strong_wolfe_line_search(slide, 0.0, -1.0, 0.5, {});
  ASSERT_EQ(r.status, LineSearchStatus::kAtBarrier) << r.reason;
  EXPECT_TRUE(step_taken(r.status));
  EXPECT_LT(r.step, 1.0);
  EXPECT_GT(r.step, 1.0 - 2 * kBarrierGap);
  EXPECT_EQ(r.value, -r.step);
  EXPECT_GT(r.infinite_values, 0);
  // With no barrier the same slope is a failure: the budget ends the extrapolation.
  const LineFunction endless = [](double t, double* slope) {
    if (slope) *slope = -1.0;
    return -t;
  };
  EXPECT_FALSE(step_taken(strong_wolfe_line_search(endless, 0.0, -1.0, 0.5, {}).status));
}

TEST(LineSearch, FailuresSayWhy) {
  // Not a descent direction.
  const LineFunction rising = [](double t, double* slope) {
    if (slope) *slope = 1.0;
    return t;
  };
  LineSearchResult r = strong_wolfe_line_search(rising, 0.0, 1.0, 1.0, {});
  EXPECT_EQ(r.status, LineSearchStatus::kNotDescent);
  EXPECT_NE(r.reason.find("not a descent direction"), std::string::npos) << r.reason;

  // A claimed slope the values contradict (a wrong gradient): no decrease
  // anywhere, the bracket shrinks until the budget or round-off ends it.
  for (int budget : {10, 2000}) {
    r = strong_wolfe_line_search(rising, 0.0, -1.0, 1.0, {kC1, kC2, budget, 1e-12});
    EXPECT_EQ(r.status, budget == 10 ? LineSearchStatus::kBudget : LineSearchStatus::kRoundOff) << r.reason;
    EXPECT_FALSE(r.reason.empty());
    std::printf("budget %d: %s after %d values\n", budget, r.reason.c_str(), r.value_evaluations);
  }
  // +∞ everywhere but at 0.
  const LineFunction wall = [](double, double* slope) {
    if (slope) *slope = 0.0;
    return kInf;
  };
  r = strong_wolfe_line_search(wall, 0.0, -1.0, 1.0, {});
  EXPECT_NE(r.status, LineSearchStatus::kAccepted);
  EXPECT_EQ(r.infinite_values, r.value_evaluations);
}

// The line search on a real path. Moving the vertices of one interior shell
// along d = −2 (x, y, 0) collapses the shell onto the z axis at t = 1/2
// exactly (x − x = 0), so every triangle of it has zero area there: E = +∞.
// Among the shells and coordinate pairs, take one along which d descends.
TEST(LineSearch, BacktracksFromACollapsedShellOnAPath) {
  int searched = 0;
  for (const SmallScene& s : small_scenes()) {
    const PathEnergy e = make_energy(s.scene, s.steps);
    const VectorXd x = e.linear_interpolation();
    VectorXd g;
    const double value0 = e.gradient(x, g);
    const Eigen::Index per_shell = 3 * e.num_free_vertices();
    for (Eigen::Index shell = 0; shell < s.steps - 1 && searched < 3; ++shell)
      for (int kept = 0; kept < 3; ++kept) {
        VectorXd d = VectorXd::Zero(x.size());
        for (Eigen::Index i = shell * per_shell; i < (shell + 1) * per_shell; ++i)
          if (i % 3 != kept) d[i] = -2 * x[i];
        if (!(g.dot(d) < 0)) continue;
        ASSERT_TRUE(std::isinf(e.energy(x + 0.5 * d)));
        const LineFunction phi = [&](double t, double* slope) {
          if (!slope) return e.energy(x + t * d);
          VectorXd gt;
          const double value = e.gradient(x + t * d, gt);
          *slope = gt.dot(d);
          return value;
        };
        const LineSearchResult r = strong_wolfe_line_search(phi, value0, g.dot(d), 0.5, {});
        SCOPED_TRACE(s.label + ", shell " + std::to_string(shell + 1) + ", coordinate kept " + std::to_string(kept));
        ASSERT_EQ(r.status, LineSearchStatus::kAccepted) << r.reason;
        EXPECT_GE(r.infinite_values, 1);
        EXPECT_LT(r.step, 0.5);
        VectorXd gt;
        const double value = e.gradient(x + r.step * d, gt);
        EXPECT_TRUE(strong_wolfe_holds(value0, g.dot(d), r.step, value, gt.dot(d)));
        std::printf("%s shell %ld kept %d: t = 0.5 is +inf; accepted t = %.6g after %d values (%d infinite)\n",
                    s.label.c_str(), long(shell + 1), kept, r.step, r.value_evaluations, r.infinite_values);
        ++searched;
      }
  }
  EXPECT_GE(searched, 1);
}

// ---------------------------------------------------------------------------
// 2. The approximations

// 0.5 xᵀAx − bᵀx with A symmetric positive definite, condition number 30
// (finite termination is an exact-arithmetic property; DFP loses it to
// round-off on ill-conditioned A: at condition 1e3 and n = 12 it needed 13).
struct Quadratic {
  MatrixXd a;
  VectorXd b;
};

Quadratic random_quadratic(int n, Rng& rng) {
  const MatrixXd q = Eigen::HouseholderQR<MatrixXd>(MatrixXd(random_vector(rng, n * n, 1.0).reshaped(n, n))).householderQ();
  VectorXd eigenvalues(n);
  for (int i = 0; i < n; ++i) eigenvalues[i] = std::pow(30.0, double(i) / (n - 1));
  return {q * eigenvalues.asDiagonal() * q.transpose(), random_vector(rng, n, 1.0)};
}

TEST(DenseDfp, TerminatesOnAQuadraticWithinNIterationsWithExactLineSearch) {
  Rng rng(7);
  for (int n : {2, 5, 12}) {
    const Quadratic f = random_quadratic(n, rng);
    const auto h = make_dense_dfp(n);
    VectorXd x = random_vector(rng, n, 1.0), g = f.a * x - f.b;
    const double g0 = g.norm();
    int iterations = 0;
    double before_last = g0;
    for (; g.norm() > 1e-9 * g0 && iterations < 2 * n; ++iterations) {
      before_last = g.norm();
      const VectorXd d = -h->apply(g);
      const double t = -g.dot(d) / d.dot(f.a * d);  // exact minimiser along d
      const VectorXd s = t * d, y = f.a * s;
      ASSERT_TRUE(h->update(s, y));
      x += s;
      g += y;
    }
    EXPECT_LE(iterations, n) << "n = " << n;
    EXPECT_GT(before_last, 1e-4 * g0) << "terminates, not merely converges fast";
    // The hereditary property H y_j = s_j with n conjugate steps: H = A⁻¹ at the end.
    if (iterations == n) {
      MatrixXd h_matrix(n, n);
      for (int j = 0; j < n; ++j) h_matrix.col(j) = h->apply(MatrixXd::Identity(n, n).col(j));
      const MatrixXd inverse = f.a.inverse();
      EXPECT_LT((h_matrix - inverse).norm(), 1e-6 * inverse.norm()) << "n = " << n;
    }
    EXPECT_LT((f.a * x - f.b).norm(), 1e-9 * g0);
    std::printf("n = %d: %d iterations, |g| = %.2e\n", n, iterations, g.norm());
  }
}

// A pair with yᵀs <= 0 (across the concave middle of a double well) is
// skipped and counted, and leaves H as it was.
TEST(QuasiNewtonApproximations, SkipAndCountPairsWithoutPositiveCurvature) {
  // f(x) = Σ (x_i² − 1)²: f'' = 12x² − 4 < 0 for |x| < 0.577.
  const auto gradient = [](const VectorXd& x) { return VectorXd(4 * x.array() * (x.array().square() - 1)); };
  const VectorXd x0 = VectorXd::Constant(3, 0.1), x1 = VectorXd::Constant(3, 0.3), x2 = VectorXd::Constant(3, 1.2);
  const VectorXd v = VectorXd::LinSpaced(3, 1.0, 2.0);
  std::vector<std::pair<std::string, std::unique_ptr<InverseHessianApproximation>>> all;
  all.emplace_back("lbfgs", make_lbfgs(5));
  all.emplace_back("limited dfp", make_limited_dfp(5, InitialScaling::kLatestPair));
  all.emplace_back("dense dfp", make_dense_dfp(3));
  for (auto& [name, h] : all) {
    SCOPED_TRACE(name);
    ASSERT_LT((gradient(x1) - gradient(x0)).dot(x1 - x0), 0);
    ASSERT_TRUE(h->update(x2 - x1, gradient(x2) - gradient(x1)));  // convex part: kept
    const VectorXd before = h->apply(v);
    EXPECT_FALSE(h->update(x1 - x0, gradient(x1) - gradient(x0)));
    EXPECT_FALSE(h->update(VectorXd::Zero(3), gradient(x1)));  // yᵀs = 0
    EXPECT_EQ(h->skipped_updates(), 2);
    EXPECT_EQ(h->apply(v), before);
    EXPECT_TRUE(h->update(x2 - x0, gradient(x2) - gradient(x0)));
    EXPECT_EQ(h->skipped_updates(), 2);
  }
}

// With a preconditioner M the limited-memory forms start from H₀ = γ M⁻¹
// (γ of the latest pair): each must equal its update applied pair by pair
// to that H₀ as a dense matrix (BFGS: H ← VᵀHV + ρssᵀ, V = I − ρysᵀ; DFP:
// H ← H − Hyyᵀ H/(yᵀHy) + ssᵀ/(yᵀs)), also after M is replaced.
TEST(QuasiNewtonApproximations, PreconditionedFormsMatchTheirRecursionsFromGammaMInverse) {
  Rng rng(11);
  constexpr int n = 9, pairs = 5;
  const Quadratic f = random_quadratic(n, rng);
  std::vector<VectorXd> s(pairs), y(pairs);
  for (int i = 0; i < pairs; ++i) {
    s[i] = random_vector(rng, n, 1.0);
    y[i] = f.a * s[i] + 0.05 * random_vector(rng, n, 1.0);  // near the quadratic's curvature
    ASSERT_GT(y[i].dot(s[i]), 0);
  }
  const auto dense_recursion = [&](const MatrixXd& m_inverse, bool dfp) {
    const double gamma = y.back().dot(s.back()) / y.back().dot(m_inverse * y.back());
    MatrixXd h = gamma * m_inverse;
    for (int i = 0; i < pairs; ++i) {
      const double rho = 1.0 / y[i].dot(s[i]);
      if (dfp) {
        const VectorXd hy = h * y[i];
        h = h - hy * hy.transpose() / y[i].dot(hy) + rho * s[i] * s[i].transpose();
      } else {
        const MatrixXd v = MatrixXd::Identity(n, n) - rho * y[i] * s[i].transpose();
        h = v.transpose() * h * v + rho * s[i] * s[i].transpose();
      }
    }
    return h;
  };
  const MatrixXd m1 = random_quadratic(n, rng).a, m2 = f.a;
  const MatrixXd m1_inverse = m1.inverse(), m2_inverse = m2.inverse();
  const VectorXd v = random_vector(rng, n, 1.0);
  for (bool dfp : {false, true}) {
    SCOPED_TRACE(dfp ? "limited dfp" : "lbfgs");
    auto h = dfp ? make_limited_dfp(pairs, InitialScaling::kLatestPair) : make_lbfgs(pairs);
    const auto set = [&](const MatrixXd& m) {
      h->set_preconditioner([m](const VectorXd& r, VectorXd& z) { z = m.llt().solve(r); });
    };
    set(m1);
    EXPECT_LT((h->apply(v) - m1_inverse * v).norm(), 1e-12 * (m1_inverse * v).norm()) << "no pairs: H = M⁻¹";
    for (int i = 0; i < pairs; ++i) ASSERT_TRUE(h->update(s[i], y[i]));
    const VectorXd expected1 = dense_recursion(m1_inverse, dfp) * v;
    EXPECT_LT((h->apply(v) - expected1).norm(), 1e-10 * expected1.norm());
    set(m2);
    const VectorXd expected2 = dense_recursion(m2_inverse, dfp) * v;
    EXPECT_LT((h->apply(v) - expected2).norm(), 1e-10 * expected2.norm());
    EXPECT_GT((expected2 - expected1).norm(), 1e-3 * expected1.norm()) << "the two preconditioners differ";
  }
  EXPECT_THROW(make_dense_dfp(n)->set_preconditioner([](const VectorXd& r, VectorXd& z) { z = r; }), InputError);
}

// With the exact Hessian of a quadratic as M, the first direction −M⁻¹∇f is
// the Newton step, tried first at t = 1 and accepted: one iteration.
TEST(QuasiNewtonSolve, ThePreconditionedFirstStepIsNewtonsOnAQuadratic) {
  Rng rng(5);
  const Quadratic f = random_quadratic(12, rng);
  const Objective objective{[&](const VectorXd& x) { return 0.5 * x.dot(f.a * x) - f.b.dot(x); },
                            [&](const VectorXd& x, VectorXd& g) {
                              g = f.a * x - f.b;
                              return 0.5 * x.dot(f.a * x) - f.b.dot(x);
                            },
                            {}};
  for (bool dfp : {false, true}) {
    auto h = dfp ? make_limited_dfp(5, InitialScaling::kLatestPair) : make_lbfgs(5);
    QuasiNewtonControl c;
    c.tolerance = 1e-10;
    c.max_iterations = 100;
    c.record = [](int, double, double, double) { return true; };
    int builds = 0;
    c.precondition_every = 3;
    c.precondition = [&](const VectorXd&, InverseHessianApproximation& approximation) {
      ++builds;
      approximation.set_preconditioner([&](const VectorXd& r, VectorXd& z) { z = f.a.llt().solve(r); });
      return std::string();
    };
    VectorXd x = random_vector(rng, 12, 1.0);
    const QuasiNewtonResult r = minimize_quasi_newton(objective, *h, c, x);
    EXPECT_EQ(r.status, Status::kConverged) << r.message;
    EXPECT_EQ(r.iterations, 1) << (dfp ? "dfp" : "lbfgs");
    EXPECT_EQ(builds, 1);
    // Without it the same start takes several iterations (the test can tell).
    auto plain = dfp ? make_limited_dfp(5, InitialScaling::kLatestPair) : make_lbfgs(5);
    c.precondition = nullptr;
    x = random_vector(rng, 12, 1.0);
    EXPECT_GT(minimize_quasi_newton(objective, *plain, c, x).iterations, 3);
  }
}

// ---------------------------------------------------------------------------
// 3. Solves on the small scenes

Objective path_objective(const PathEnergy& e) {
  return {[&e](const VectorXd& x) { return e.energy(x); },
          [&e](const VectorXd& x, VectorXd& g) { return e.gradient(x, g); },
          {}};
}

QuasiNewtonControl control_to(double tolerance, int max_iterations) {
  QuasiNewtonControl c;
  c.tolerance = tolerance;
  c.max_iterations = max_iterations;
  c.record = [](int, double, double, double) { return true; };
  return c;
}

// A preconditioner that cannot be built ends the solve with kError and its reason.
TEST(QuasiNewtonSolve, APreconditionerFailureEndsTheSolveWithItsReason) {
  const SmallScene s = small_scenes()[2];
  const PathEnergy e = make_energy(s.scene, s.steps);
  QuasiNewtonControl c = control_to(1e-8, 100);
  c.precondition_every = 2;
  int builds = 0;
  c.precondition = [&](const VectorXd&, InverseHessianApproximation&) {
    return ++builds < 3 ? std::string() : std::string("no factor today");
  };
  VectorXd x = e.linear_interpolation();
  const QuasiNewtonResult r = minimize_quasi_newton(path_objective(e), *make_lbfgs(5), c, x);
  EXPECT_EQ(r.status, Status::kError);
  EXPECT_EQ(r.message, "no factor today");
  EXPECT_EQ(r.iterations, 4) << "built before iterations 1, 3 and (failing) 5";
}

// Every accepted step of dfp and lbfgs up to the paper's criterion satisfies
// both strong Wolfe conditions, recomputed here from E and ∇E at both ends.
TEST(QuasiNewtonSolve, StrongWolfeHoldsAtEveryAcceptedStep) {
  for (const SmallScene& s : small_scenes()) {
    const PathEnergy e = make_energy(s.scene, s.steps);
    for (bool dfp : {true, false}) {
      SCOPED_TRACE(s.label + (dfp ? " dfp" : " lbfgs"));
      const auto h = dfp ? make_limited_dfp(default_memory(), InitialScaling::kLatestPair) : make_lbfgs(default_memory());
      // DFP needs thousands of iterations on the plate and the double square: check the first 300.
      QuasiNewtonControl c = control_to(paper_gradient_tolerance(e), 300);
      int steps = 0, failures = 0;
      c.on_step = [&](const VectorXd& x, const VectorXd& d, double t) {
        VectorXd g0, g1;
        const double value0 = e.gradient(x, g0), value1 = e.gradient(x + t * d, g1);
        const auto holds = strong_wolfe_holds(value0, g0.dot(d), t, value1, g1.dot(d));
        failures += !holds;
        if (!holds && failures <= 3) ADD_FAILURE() << "step " << steps + 1 << ": " << holds.message();
        ++steps;
      };
      VectorXd x = e.linear_interpolation();
      const QuasiNewtonResult r = minimize_quasi_newton(path_objective(e), *h, c, x);
      EXPECT_TRUE(r.status == Status::kConverged || r.status == Status::kMaxIterations) << r.message;
      EXPECT_EQ(steps, r.iterations);
      EXPECT_EQ(failures, 0);
      std::printf("%s %s: %d steps checked (%s)\n", s.label.c_str(), dfp ? "dfp" : "lbfgs", steps, r.message.c_str());
    }
  }
}

// Preconditioned by the projected Hessian, dfp and lbfgs reach the tight
// tolerance of the second-order backends (1e-9 ‖∇E₀‖) on every small scene
// and agree with newton as they do (E to 1e-8, shells to 1e-6), in far fewer
// iterations than without (printed; e.g. the first-order tolerances of
// backend_interface_test need thousands on the plate).
TEST(QuasiNewtonSolve, PreconditionedAgreesWithNewtonToTheTightTolerance) {
  for (const SmallScene& s : small_scenes()) {
    PathEnergy e = make_energy(s.scene, s.steps);
    for (Backend backend : {Backend::kDfp, Backend::kLbfgs}) {
      BackendCase c;
      c.label = to_string(backend) + " preconditioned";
      c.backend = backend;
      c.precondition_every = 10;
      c.max_iterations = 1000;
      expect_agrees_with_newton(c, e, s.label);
    }
  }
}

// The limited-memory DFP with m >= iterations and the first pair's scaling
// is the dense DFP in another form: the same iterates up to round-off. (With
// m = 3 it is not: the comparison can tell them apart.)
TEST(QuasiNewtonSolve, LimitedDfpWithFullMemoryReproducesTheDenseIterates) {
  const SmallScene s = small_scenes()[2];  // the sphere, 486 unknowns
  const PathEnergy e = make_energy(s.scene, s.steps);
  constexpr int kIterations = 40;
  auto iterates = [&](InverseHessianApproximation& h) {
    std::vector<VectorXd> xs;
    QuasiNewtonControl c = control_to(0.0, kIterations);
    c.on_step = [&](const VectorXd& x, const VectorXd& d, double t) { xs.push_back(x + t * d); };
    VectorXd x = e.linear_interpolation();
    const QuasiNewtonResult r = minimize_quasi_newton(path_objective(e), h, c, x);
    EXPECT_EQ(r.status, Status::kMaxIterations) << r.message;
    return xs;
  };
  const auto dense = iterates(*make_dense_dfp(e.num_unknowns()));
  const auto limited = iterates(*make_limited_dfp(kIterations, InitialScaling::kFirstPair));
  const auto short_memory = iterates(*make_limited_dfp(3, InitialScaling::kFirstPair));
  ASSERT_EQ(dense.size(), std::size_t(kIterations));
  ASSERT_EQ(limited.size(), dense.size());
  double worst = 0.0, short_worst = 0.0;
  for (std::size_t k = 0; k < dense.size(); ++k) {
    const double scale = (dense[k] - dense.front()).norm() + dense[k].norm();
    worst = std::max(worst, (limited[k] - dense[k]).norm() / scale);
    short_worst = std::max(short_worst, (short_memory[k] - dense[k]).norm() / scale);
  }
  std::printf("max relative iterate difference over %d iterations: full memory %.2e, m = 3 %.2e\n", kIterations,
              worst, short_worst);
  // The two forms round differently, and 40 quasi-Newton iterations amplify
  // it: measured 6e-11 and 1.7e-10 with two orders of the gradient's
  // summation (both rounding-level); forgetting pairs (m = 3) gives 9e-4.
  EXPECT_LT(worst, 1e-8);
  EXPECT_GT(short_worst, 1e-5);
}

// ---------------------------------------------------------------------------
// 4. Limits: the round-off floor, the size of the dense inverse (the
// interface every backend shares is tested in backend_interface_test)

// Driven to tolerance 0, the solve ends at the round-off floor, in bounded
// time, with a status and a message that say so: a line-search failure
// (no trial step decreases E or ‖∇E‖) or the shared stall rule (100
// iterations within E's round-off), whichever comes first; the floor is
// below 1e-13 of the start's ‖∇E‖.
TEST(QuasiNewtonSolve, ToleranceZeroEndsAtTheRoundOffFloor) {
  const SmallScene s = small_scenes()[2];
  PathEnergy e = make_energy(s.scene, s.steps);
  for (Backend backend : {Backend::kDfp, Backend::kLbfgs}) {
    SCOPED_TRACE(to_string(backend));
    SolverOptions o;
    o.backend = backend;
    o.gradient_tolerance = 0.0;
    o.max_iterations = 5000;
    o.threads = 1;
    VectorXd x = e.linear_interpolation();
    const SolverSummary r = solve(e, o, x);
    ASSERT_TRUE(r.status == Status::kLineSearchFailed || r.status == Status::kStalled) << r.message;
    EXPECT_NE(r.message.find(r.status == Status::kStalled ? "round-off" : "line search failed"), std::string::npos)
        << r.message;
    EXPECT_LT(r.iterations, o.max_iterations);
    EXPECT_LT(r.gradient_norm, 1e-10 * r.initial_gradient_norm);
    std::printf("%s to tolerance 0: %s\n", to_string(backend).c_str(), r.message.c_str());
  }
}

// Near the round-off of E the plain sufficient decrease test compares
// noise and fails; the approximate Wolfe conditions (LineSearchOptions::
// energy_slack) judge such a step by its slope. lbfgs with the plain test
// stops at some ‖∇E‖ with a line-search failure; with the slack it goes on
// to a tenth of that.
TEST(QuasiNewtonSolve, EnergySlackReachesBelowThePlainTestsFloor) {
  const SmallScene s = small_scenes()[2];
  const PathEnergy e = make_energy(s.scene, s.steps);
  const auto run = [&](double slack, double tolerance) {
    QuasiNewtonControl c = control_to(tolerance, 20000);
    c.line_search.energy_slack = slack;
    VectorXd x = e.linear_interpolation();
    return minimize_quasi_newton(path_objective(e), *make_lbfgs(default_memory()), c, x);
  };
  const QuasiNewtonResult plain = run(0.0, 0.0);
  ASSERT_EQ(plain.status, Status::kLineSearchFailed) << plain.message;
  const QuasiNewtonResult slack = run(1e-12, 0.1 * plain.gradient_norm);
  EXPECT_EQ(slack.status, Status::kConverged) << slack.message;
  const QuasiNewtonResult floor = run(1e-12, 0.0);
  std::printf("lbfgs: plain test fails at |grad E| = %.3e after %d iterations (E = %.15e); with the slack "
              "%.3e after %d; its own floor %.3e after %d (%s)\n",
              plain.gradient_norm, plain.iterations, plain.value, slack.gradient_norm, slack.iterations,
              floor.gradient_norm, floor.iterations, floor.message.c_str());
}

TEST(QuasiNewtonSolve, DenseInverseOnlyForSmallProblems) {
  SolverOptions o;
  o.backend = Backend::kDfp;
  o.dense_inverse = true;
  const SmallScene s = small_scenes()[2];
  PathEnergy small = make_energy(s.scene, s.steps);
  VectorXd x = small.linear_interpolation();
  EXPECT_TRUE(solve(small, o, x).converged());
  PathEnergy large = make_energy(small_scenes()[0].scene, 20);  // 3 · 121 · 19 = 6897 unknowns
  x = large.linear_interpolation();
  try {
    solve(large, o, x);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("too many for the dense inverse"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace shellnewton
