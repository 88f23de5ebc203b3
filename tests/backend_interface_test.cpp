// What every backend must do alike through solve() (include/shellnewton/
// solver.h), tested once over all of them (BackendCase, solver_support.h:
// newton, newton-cg, kinsol direct and krylov, ipopt, dfp, lbfgs): the
// iteration limit and the progress callback, a converged start and K = 1,
// invalid input (options, collapsed starts, sizes), the threads option, the
// counts in the summary, independence of rigid motions of the start, and
// agreement with newton on the small scenes. What only one backend does is
// in its own test file.
//
// Every solve runs on one thread (ctest runs two test processes at once);
// random motions have fixed seeds.

#include <gtest/gtest.h>

#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <ostream>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <stdexcept>
#include <string>
#include <vector>

#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;
using test_support::Rng;
using test_support::VectorXd;

std::string case_name(const ::testing::TestParamInfo<BackendCase>& c) { return c.param.label; }

// ---------------------------------------------------------------------------
// 1. The solver interface, on the plate flat to rolled (K = 3): far from
// converged after a few iterations.

class BackendInterface : public ::testing::TestWithParam<BackendCase> {
 protected:
  Scene scene_ = bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply");
  PathEnergy energy_ = make_energy(scene_, 3);
  VectorXd start_ = energy_.linear_interpolation();

  SolverOptions options() const { return GetParam().options(energy_, start_); }

  // A solve from the start limited to `limit` iterations whose progress
  // callback keeps every record and asks to stop at iteration `stop_at`
  // (never if < 0).
  SolverSummary solve_until(int limit, int stop_at, VectorXd& x, std::vector<IterationRecord>& seen) {
    SolverOptions o = options();
    o.max_iterations = limit;
    seen.clear();
    o.progress = [stop_at, &seen](const IterationRecord& r) {
      seen.push_back(r);
      return r.iteration != stop_at;
    };
    x = start_;
    return solve(energy_, o, x);
  }

  ::testing::AssertionResult consistent(const SolverSummary& s) const {
    return counts_consistent(s, energy_.steps() - 1, GetParam().variant);
  }
};

// The callback saw every record of the history.
::testing::AssertionResult saw_the_history(const std::vector<IterationRecord>& seen, const SolverSummary& s) {
  if (seen.size() != s.history.size())
    return ::testing::AssertionFailure() << seen.size() << " records seen, " << s.history.size() << " in the history";
  for (std::size_t k = 0; k < seen.size(); ++k)
    if (seen[k].iteration != s.history[k].iteration || seen[k].path_energy != s.history[k].path_energy)
      return ::testing::AssertionFailure() << "record " << k << " differs";
  return ::testing::AssertionSuccess();
}

// The iteration limit stops with the iterate reached (0: the start, no
// Hessian); false from the callback stops after that iteration (0: at the
// start), with the iterate a solve limited to that many iterations reaches.
TEST_P(BackendInterface, LimitAndCallbackStopWithTheIterate) {
  std::vector<VectorXd> limited;  // the iterate after each limit
  std::vector<double> limited_energy;
  for (int limit : {0, 1, 2, 3}) {
    SCOPED_TRACE("limit " + std::to_string(limit));
    VectorXd x;
    std::vector<IterationRecord> seen;
    const SolverSummary s = solve_until(limit, -1, x, seen);
    print_history(GetParam().label + ", plate K=3, limit " + std::to_string(limit), s);
    EXPECT_EQ(s.status, Status::kMaxIterations) << s.message;
    EXPECT_FALSE(s.converged());
    EXPECT_EQ(s.iterations, limit);
    EXPECT_TRUE(saw_the_history(seen, s));
    EXPECT_TRUE(consistent(s));
    if (GetParam().monotone) {
      EXPECT_TRUE(decreases_monotonically(s));
    }
    EXPECT_NEAR(s.path_energy, energy_.energy(x), 1e-13 * s.path_energy);
    EXPECT_NEAR(s.gradient_norm, gradient_norm(energy_, x), 1e-12 * s.gradient_norm);
    if (limit == 0) {
      EXPECT_EQ(x, start_);
      EXPECT_EQ(s.hessian_evaluations, 0);
      EXPECT_EQ(s.path_energy, energy_.energy(start_));
    } else {
      ASSERT_FALSE(GetParam().limit_word.empty());
      EXPECT_NE(s.message.find(GetParam().limit_word), std::string::npos) << s.message;
      EXPECT_NE(x, start_);
      EXPECT_LT(s.path_energy, energy_.energy(start_));
    }
    limited.push_back(x);
    limited_energy.push_back(s.path_energy);
  }
  for (int stop_at : {0, 2}) {
    SCOPED_TRACE("stop at " + std::to_string(stop_at));
    VectorXd x;
    std::vector<IterationRecord> seen;
    const SolverSummary s = solve_until(kMaxIterations, stop_at, x, seen);
    EXPECT_EQ(s.status, Status::kInterrupted) << s.message;
    EXPECT_EQ(s.iterations, stop_at);
    EXPECT_TRUE(saw_the_history(seen, s));
    EXPECT_TRUE(consistent(s));
    EXPECT_EQ(x, limited[static_cast<std::size_t>(stop_at)]);
    EXPECT_EQ(s.path_energy, limited_energy[static_cast<std::size_t>(stop_at)]);
    if (stop_at == 0) {
      EXPECT_EQ(s.hessian_evaluations, 0);
    }
  }
}

// The iterate observer sees every record of the history, before the
// progress callback, with the iterate it is about: E there is the record's
// E, and the last iterate is the one returned.
TEST_P(BackendInterface, IterateObserverSeesEveryIterate) {
  SolverOptions o = options();
  o.max_iterations = 4;
  std::vector<IterationRecord> seen;
  std::vector<VectorXd> iterates;
  long progress_calls = 0;
  o.iterate_observer = [&](const IterationRecord& r, const VectorXd& x) {
    EXPECT_EQ(static_cast<long>(seen.size()), progress_calls) << "observer after the progress callback";
    seen.push_back(r);
    iterates.push_back(x);
  };
  o.progress = [&progress_calls](const IterationRecord&) { return ++progress_calls > 0; };
  VectorXd x = start_;
  const SolverSummary s = solve(energy_, o, x);
  EXPECT_TRUE(saw_the_history(seen, s));
  ASSERT_FALSE(iterates.empty());
  EXPECT_EQ(iterates.front(), start_);
  EXPECT_EQ(iterates.back(), x);
  for (std::size_t k = 0; k < iterates.size(); ++k) {
    ASSERT_EQ(iterates[k].size(), start_.size());
    EXPECT_NEAR(energy_.energy(iterates[k]), seen[k].path_energy, 1e-12 * std::abs(seen[k].path_energy))
        << "record " << k;
  }
}

// An exception thrown by the progress callback reaches the caller of
// solve(), as it left the callback, whatever solver library runs in between
// (Ipopt and KINSOL call it from their C++ and C frames), at the start and
// after an iteration.
TEST_P(BackendInterface, ProgressCallbackExceptionsReachTheCaller) {
  struct CallbackError : std::runtime_error {
    using std::runtime_error::runtime_error;
  };
  for (int throw_at : {0, 2}) {
    SCOPED_TRACE("throw at " + std::to_string(throw_at));
    SolverOptions o = options();
    o.progress = [throw_at](const IterationRecord& r) {
      if (r.iteration == throw_at) throw CallbackError("stop at " + std::to_string(throw_at));
      return true;
    };
    VectorXd x = start_;
    try {
      solve(energy_, o, x);
      ADD_FAILURE() << "no exception";
    } catch (const CallbackError& e) {
      EXPECT_EQ(std::string(e.what()), "stop at " + std::to_string(throw_at));
    } catch (const std::exception& e) {
      ADD_FAILURE() << "another exception: " << e.what();
    }
  }
}

// Nothing to do: a start within the tolerance (its Hessian is indefinite:
// the second-order check reports a saddle, here not left), or K = 1 (no
// unknowns, E = W[start, end]). Without the check the start is stationary.
TEST_P(BackendInterface, ReturnsAtOnceWhenThereIsNothingToDo) {
  SolverOptions o = options();
  o.gradient_tolerance = 2.0 * gradient_norm(energy_, start_);
  o.max_saddle_escapes = 0;
  VectorXd x = start_;
  const SolverSummary s = solve(energy_, o, x);
  EXPECT_EQ(s.status, Status::kSaddle) << s.message;
  EXPECT_EQ(s.iterations, 0);
  EXPECT_EQ(s.hessian_evaluations, 0);  // the check's own Hessian is not the backend's
  EXPECT_TRUE(s.second_order_checked);
  EXPECT_GE(s.negative_eigenvalues, 1);
  EXPECT_LT(s.lowest_eigenvalue, 0.0);
  EXPECT_EQ(s.rigid_modes, 6 * (energy_.steps() - 1));
  EXPECT_EQ(x, start_);
  o.second_order_check = false;
  const SolverSummary unchecked = solve(energy_, o, x);
  EXPECT_EQ(unchecked.status, Status::kStationary) << unchecked.message;
  EXPECT_EQ(unchecked.hessian_evaluations, 0);
  EXPECT_EQ(x, start_);

  PathEnergy single_step = make_energy(scene_, 1);
  VectorXd none = single_step.linear_interpolation();
  ASSERT_EQ(none.size(), 0);
  SolverOptions defaults;  // the paper's tolerance
  defaults.backend = GetParam().backend;
  defaults.kinsol_linear_solver = GetParam().variant;
  defaults.threads = 1;
  const SolverSummary k1 = solve(single_step, defaults, none);
  EXPECT_EQ(k1.status, Status::kConverged) << k1.message;
  EXPECT_EQ(k1.iterations, 0);
  EXPECT_EQ(k1.gradient_norm, 0.0);
  EXPECT_EQ(k1.path_energy, single_step.energy(none));
  EXPECT_NEAR(k1.path_energy,
              deformation_energy(scene_.topology, kMaterial, scene_.start, scene_.end).total(kMaterial.eta),
              1e-13 * k1.path_energy);
}

// Invalid options, starts with a degenerate triangle (det A = 0, E = +∞) and
// unknowns of the wrong size are rejected before the first step.
TEST_P(BackendInterface, InvalidInputThrowsAndLeavesXAlone) {
  const auto expect_rejected = [this](const SolverOptions& o, VectorXd x, const std::string& what) {
    SCOPED_TRACE(what);
    const VectorXd before = x;
    EXPECT_THROW(solve(energy_, o, x), InputError);
    EXPECT_EQ(x, before);
  };
  const auto expect_invalid = [&](const SolverOptions& o, const std::string& what) {
    EXPECT_FALSE(o.validate().empty()) << what;
    expect_rejected(o, start_, what);
  };
  SolverOptions o = options();
  o.threads = -1;
  expect_invalid(o, "threads -1");
  o = options();
  o.gradient_tolerance = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(o, "NaN tolerance");
  o = options();
  o.max_iterations = -1;
  expect_invalid(o, "max iterations -1");
  o = options();
  o.ipopt_options = {{"", "1"}};
  expect_invalid(o, "ipopt option without a name");
  o = options();
  o.precondition_every = -1;
  expect_invalid(o, "precondition every -1");
  if (o.backend == Backend::kDfp) {
    o = options();
    o.precondition_every = 10;
    o.dense_inverse = true;
    expect_invalid(o, "a preconditioned dense inverse");
  }
  EXPECT_TRUE(options().validate().empty());

  // A vertex of face 0 of shell 1 moved onto another, a vertex of face 5 of
  // shell 2 moved to the midpoint of the opposite edge, all of shell 1 at one point.
  const Faces& faces = energy_.topology().faces;
  std::vector<Vertices> shells = energy_.shells(start_);
  shells[1].row(faces(0, 1)) = shells[1].row(faces(0, 0));
  std::vector<VectorXd> collapsed = {energy_.unknowns(shells)};
  shells = energy_.shells(start_);
  shells[2].row(faces(5, 0)) = 0.5 * (shells[2].row(faces(5, 1)) + shells[2].row(faces(5, 2)));
  collapsed.push_back(energy_.unknowns(shells));
  collapsed.push_back(start_);
  collapsed.back().head(3 * energy_.num_free_vertices()).setZero();
  for (std::size_t k = 0; k < collapsed.size(); ++k) {
    ASSERT_EQ(energy_.energy(collapsed[k]), std::numeric_limits<double>::infinity()) << "collapse " << k;
    expect_rejected(options(), collapsed[k], "collapse " + std::to_string(k));
  }

  for (Eigen::Index size : {energy_.num_unknowns() - 1, energy_.num_unknowns() + 3, Eigen::Index{0}})
    expect_rejected(options(), VectorXd::Zero(size), "size " + std::to_string(size));
}

INSTANTIATE_TEST_SUITE_P(Backends, BackendInterface, ::testing::ValuesIn(backend_cases()), case_name);

// solve() sets the energy's threads before it calls the backend, so one
// backend (the default, newton) tells; two threads cost more than the rest
// of a test on the loaded two cores of the CI.
TEST(SolverInterface, ThreadsOptionSetsTheEnergysThreads) {
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), 3);
  const VectorXd start = e.linear_interpolation();
  SolverOptions o = tight_options(e, start);
  o.max_iterations = 0;
  o.threads = 2;
  VectorXd x = start;
  solve(e, o, x);
  EXPECT_EQ(e.threads(), 2);
  o.threads = 0;  // the default leaves the energy's count alone
  solve(e, o, x);
  EXPECT_EQ(e.threads(), 2);
}

// retain_freed_memory(): a large block freed and allocated again is the same
// memory, so touching it again costs no page faults (with glibc's defaults
// the block is a fresh mapping each time: one fault per 4 KiB page).
long minor_page_faults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

TEST(SolverInterface, RetainFreedMemoryReusesALargeFreedBlock) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator quarantines freed blocks instead of reusing them";
#endif
  retain_freed_memory();
  constexpr std::size_t kBytes = std::size_t{256} << 20;
  static char* volatile kept;  // so that the compiler keeps the allocations
  const auto touch = [] {
    char* block = static_cast<char*>(std::malloc(kBytes));
    ASSERT_NE(block, nullptr);
    std::memset(block, 1, kBytes);
    kept = block;
    std::free(kept);
  };
  touch();  // the heap grows once
  const long before = minor_page_faults();
  touch();
  const long faults = minor_page_faults() - before;
  std::printf("%ld page faults touching a freed 256 MiB block again (%zu pages)\n", faults, kBytes / 4096);
  EXPECT_LT(faults, static_cast<long>(kBytes / 4096 / 10));
}

// ---------------------------------------------------------------------------
// 2. Rigid motions of the interior shells (no fixed vertices)
//
// E is invariant under an independent rigid motion of each interior shell,
// so the solution from a moved start is the same path up to a rigid motion
// per shell: the same E, and the shells within 1e-6 of the unit plate after
// alignment. A converged shell is within ‖∇E‖ / λ_min of the minimiser
// (λ_min = 8e-3 beyond the rigid modes on the plate, K = 4); newton's final
// gradients (2e-11 and 1.2e-8) bound that by 1.4e-6, measured 2e-8 to 4e-8.

class BackendRigidMotions : public ::testing::TestWithParam<BackendCase> {};

TEST_P(BackendRigidMotions, SolutionIndependentOfRigidMotionsOfTheStart) {
  const BackendCase& c = GetParam();
  PathEnergy e = make_energy(bundled_scene("plate/plate121.ply", "plate/plate121_rolledA.ply"), c.rigid_motion_steps);
  const VectorXd start = e.linear_interpolation();
  std::vector<Vertices> moved_shells = e.shells(start);
  Rng rng(21);
  for (int k = 1; k < e.steps(); ++k) moved_shells[k] = random_rigid_motion(rng, 1.0)(moved_shells[k]);
  const VectorXd moved_start = e.unknowns(moved_shells);
  ASSERT_NEAR(e.energy(moved_start), e.energy(start), 1e-12 * e.energy(start));

  const SolverOptions o = c.options(e, start);
  VectorXd x = start, y = moved_start;
  const std::string label = c.label + " plate K=" + std::to_string(e.steps());
  const SolverSummary a = solve_and_print(label, e, o, x);
  const SolverSummary b = solve_and_print(label + ", moved start", e, o, y);
  ASSERT_EQ(a.status, Status::kConverged) << a.message;
  ASSERT_EQ(b.status, Status::kConverged) << b.message;
  EXPECT_NEAR(b.path_energy, a.path_energy, 1e-10 * a.path_energy);
  std::printf("relative energy difference %.2e\n", std::abs(b.path_energy - a.path_energy) / a.path_energy);
  const std::vector<Vertices> shells_a = e.shells(x), shells_b = e.shells(y);
  for (int k = 1; k < e.steps(); ++k) {
    const double distance = aligned_distance(shells_b[k], shells_a[k]);
    EXPECT_LE(distance, 1e-6) << "shell " << k;
    std::printf("shell %d: %.2e apart after rigid alignment\n", k, distance);
  }
}

std::vector<BackendCase> rigid_motion_cases() {
  std::vector<BackendCase> cases;
  for (const BackendCase& c : backend_cases())
    if (c.rigid_motion_steps > 0) cases.push_back(c);
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Backends, BackendRigidMotions, ::testing::ValuesIn(rigid_motion_cases()), case_name);

// ---------------------------------------------------------------------------
// 3. Agreement with newton on the small scenes (expect_agrees_with_newton)

struct SceneCase {
  BackendCase backend;
  SmallScene scene;
};

void PrintTo(const SceneCase& c, std::ostream* os) { *os << c.backend.label << "_" << c.scene.label; }

class BackendSmallScenes : public ::testing::TestWithParam<SceneCase> {};

TEST_P(BackendSmallScenes, ReachesTheToleranceAndAgreesWithNewton) {
  const SceneCase& c = GetParam();
  PathEnergy e = make_energy(c.scene.scene, c.scene.steps);
  expect_agrees_with_newton(c.backend, e, c.scene.label);
}

// Every backend but newton (the reference) on every small scene but its slow one.
std::vector<SceneCase> scene_cases() {
  std::vector<SceneCase> cases;
  const std::vector<SmallScene> scenes = small_scenes();
  for (const BackendCase& c : backend_cases())
    for (const SmallScene& scene : scenes)
      if (c.backend != Backend::kNewton && scene.label != c.slow_scene) cases.push_back({c, scene});
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Backends, BackendSmallScenes, ::testing::ValuesIn(scene_cases()),
                         [](const ::testing::TestParamInfo<SceneCase>& c) {
                           return c.param.backend.label + "_" + c.param.scene.label;
                         });

}  // namespace
}  // namespace shellnewton
