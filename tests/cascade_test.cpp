// The cascade in time and space (include/shellnewton/cascade.h): temporal
// refinement (a better start than the linear interpolation, the old shells
// kept, the same result on one thread or two), the K → ∞ extrapolation, and
// the driver on one level and on a two-level stand-in whose levels are the
// same mesh (its schedule, its tolerances, interruption, --steps auto).
//
// Solves run on one thread unless the test is about threads.

#include <gtest/gtest.h>

#include <cmath>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <vector>

#include "solver_support.h"

namespace shellnewton {
namespace {

using namespace test_support;

/// The plate121 pair with corners and centre fixed, and its path energy.
struct PinnedPlate {
  Scene scene = pinned_plate();
  PathEnergy energy(int steps) const { return make_energy(scene, steps); }
};

/// The converged path of `steps` steps on `scene` (newton, tight).
std::vector<Vertices> converged_path(const Scene& scene, int steps) {
  PathEnergy e = make_energy(scene, steps);
  VectorXd x = e.linear_interpolation();
  const SolverSummary s = solve(e, tight_options(e, x), x);
  EXPECT_TRUE(s.converged()) << s.message;
  return e.shells(x);
}

SolverOptions one_thread(Backend backend = Backend::kNewton) {
  SolverOptions o;
  o.backend = backend;
  o.threads = 1;
  return o;
}

TEST(ReachableByRefinement, OnlyKTimesAPowerOfTwo) {
  EXPECT_TRUE(reachable_by_refinement(4, 4));
  EXPECT_TRUE(reachable_by_refinement(4, 8));
  EXPECT_TRUE(reachable_by_refinement(3, 24));
  EXPECT_FALSE(reachable_by_refinement(4, 12));
  EXPECT_FALSE(reachable_by_refinement(8, 4));
  EXPECT_FALSE(reachable_by_refinement(0, 4));
  EXPECT_FALSE(reachable_by_refinement(3, 9));
}

TEST(RefineInTime, ConvergedK4GivesABetterK8StartThanTheLinearInterpolation) {
  const PinnedPlate plate;
  const std::vector<Vertices> coarse = converged_path(plate.scene, 4);
  std::vector<SolverSummary> problems;
  const std::vector<Vertices> refined =
      refine_in_time(plate.scene.topology, coarse, kMaterial, plate.scene.fixed, 8, one_thread(), &problems);
  ASSERT_EQ(refined.size(), 9u);
  ASSERT_EQ(problems.size(), 4u);
  for (const SolverSummary& s : problems) EXPECT_TRUE(s.converged()) << s.message;
  for (int k = 0; k <= 4; ++k) EXPECT_EQ(max_vertex_distance(refined[2 * k], coarse[k]), 0.0) << "old shell " << k;

  const PathEnergy fine = plate.energy(8);
  const double refined_energy = fine.energy(fine.unknowns(refined));
  const double linear_energy = fine.energy(fine.linear_interpolation());
  std::printf("K = 8 start: refined E = %.10g, linear interpolation E = %.10g\n", refined_energy, linear_energy);
  EXPECT_LT(refined_energy, linear_energy);
  // Fixed vertices sit where the linear interpolation puts them.
  const std::vector<Vertices> linear = fine.shells(fine.linear_interpolation());
  for (int k = 1; k < 8; k += 2)
    for (int v : plate.scene.fixed) EXPECT_NEAR((refined[k].row(v) - linear[k].row(v)).norm(), 0.0, 1e-14);
}

TEST(RefineInTime, TwoRoundsAndTheSameShellsOnOneThreadOrTwo) {
  const PinnedPlate plate;
  const std::vector<Vertices> coarse = converged_path(plate.scene, 2);
  SolverOptions two = one_thread(Backend::kLbfgs);
  two.threads = 2;
  std::vector<SolverSummary> problems;
  const std::vector<Vertices> serial =
      refine_in_time(plate.scene.topology, coarse, kMaterial, plate.scene.fixed, 8, one_thread(Backend::kLbfgs));
  const std::vector<Vertices> parallel =
      refine_in_time(plate.scene.topology, coarse, kMaterial, plate.scene.fixed, 8, two, &problems);
  ASSERT_EQ(parallel.size(), 9u);
  EXPECT_EQ(problems.size(), 2u + 4u);  // two problems for 2 → 4, four for 4 → 8
  for (std::size_t k = 0; k < serial.size(); ++k) EXPECT_EQ(max_vertex_distance(serial[k], parallel[k]), 0.0) << k;
}

// Where the midpoint of a step folds an edge (|n + n'| below the fold
// barrier, E = +inf there) the middle shell starts from a copy of the step's
// first shell instead: a hinge of two triangles whose free tip passes from
// above the other triangle to below it, all but through the fold (n + n' = 0)
// at the midpoint.
TEST(RefineInTime, AStepWhoseMidpointFoldsStartsFromItsFirstShell) {
  Faces faces(2, 3);
  faces << 0, 1, 2, 1, 0, 3;
  const Topology topology = build_topology(faces, 4, "hinge");
  Vertices above(4, 3), below(4, 3);
  above << 0, 0, 0, 1, 0, 0, 0.5, 1, 0, 0.5, 1, 0.5;
  below = above;
  below(3, 2) = -0.499;  // the midpoint's tip at height 5e-4: |n + n'| ≈ 5e-4
  const std::vector<int> fixed{0, 1, 2};
  PathEnergy midpoint(topology, above, below, 2, kMaterial, fixed);
  SolverOptions options = one_thread();
  midpoint.set_fold_barrier(options.fold_barrier);
  ASSERT_GT(options.fold_barrier, 0.0);
  ASSERT_FALSE(std::isfinite(midpoint.energy(midpoint.linear_interpolation()))) << "the midpoint is a fold";
  midpoint.set_fold_barrier(0.0);
  ASSERT_TRUE(std::isfinite(midpoint.energy(midpoint.linear_interpolation()))) << "without the barrier it is not";
  midpoint.set_fold_barrier(options.fold_barrier);

  std::vector<SolverSummary> problems;
  const std::vector<Vertices> refined = refine_in_time(topology, {above, below}, kMaterial, fixed, 2, options, &problems);
  ASSERT_EQ(refined.size(), 3u);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_TRUE(std::isfinite(midpoint.energy(midpoint.unknowns(refined))));
  EXPECT_NE(refined[1](3, 2), 0.0) << "the middle tip stays off the fold";
}

TEST(RefineInTime, RejectsAKThatHalvingDoesNotReach) {
  const PinnedPlate plate;
  const PathEnergy e = plate.energy(4);
  const std::vector<Vertices> path = e.shells(e.linear_interpolation());
  EXPECT_THROW(refine_in_time(plate.scene.topology, path, kMaterial, plate.scene.fixed, 6, one_thread()), InputError);
  EXPECT_THROW(refine_in_time(plate.scene.topology, path, kMaterial, plate.scene.fixed, 2, one_thread()), InputError);
}

TEST(RefineInTime, AStopFromTheProgressCallbackStopsEveryProblem) {
  const PinnedPlate plate;
  const std::vector<Vertices> coarse = plate.energy(4).shells(plate.energy(4).linear_interpolation());
  SolverOptions o = one_thread(Backend::kLbfgs);
  o.threads = 2;
  int calls = 0;
  o.progress = [&calls](const IterationRecord&) { return ++calls < 6; };
  std::vector<SolverSummary> problems;
  const std::vector<Vertices> refined =
      refine_in_time(plate.scene.topology, coarse, kMaterial, plate.scene.fixed, 16, o, &problems);
  EXPECT_EQ(refined.size(), 9u) << "the round that was stopped";
  ASSERT_EQ(problems.size(), 4u);
  for (const SolverSummary& s : problems) EXPECT_EQ(s.status, Status::kInterrupted);
}

std::vector<StepsSample> samples_of(double limit, double c, double p, std::vector<int> steps) {
  std::vector<StepsSample> samples;
  for (int k : steps) samples.push_back({k, limit + c * std::pow(k, -p), 1, 0.1, Status::kConverged});
  return samples;
}

TEST(ExtrapolateSteps, RecoversAPowerLaw) {
  const StepsExtrapolation three = extrapolate_steps(samples_of(50.0, 12.0, 2.0, {2, 4, 8}));
  ASSERT_TRUE(three.valid) << three.message;
  EXPECT_NEAR(three.path_energy, 50.0, 1e-12);
  EXPECT_NEAR(three.order, 2.0, 1e-12);
  EXPECT_NEAR(three.coefficient, 12.0, 1e-9);
  EXPECT_NEAR(three.error, 12.0 / 64.0, 1e-12) << "with three samples: the correction to E_8";
  const StepsExtrapolation four = extrapolate_steps(samples_of(50.0, 12.0, 2.0, {2, 4, 8, 16}));
  ASSERT_TRUE(four.valid);
  EXPECT_LT(four.error, 1e-12) << "two exact fits agree";
}

TEST(ExtrapolateSteps, SaysWhenThereIsNoFit) {
  EXPECT_FALSE(extrapolate_steps(samples_of(50.0, 12.0, 2.0, {2, 4})).valid);
  std::vector<StepsSample> rising = samples_of(50.0, 12.0, 2.0, {2, 4, 8});
  rising[2].path_energy = rising[1].path_energy + 0.01;  // not a geometric decrease
  const StepsExtrapolation fit = extrapolate_steps(rising);
  EXPECT_FALSE(fit.valid);
  EXPECT_FALSE(fit.message.empty());
  EXPECT_FALSE(extrapolate_steps(samples_of(50.0, 12.0, 2.0, {2, 4, 12})).valid) << "K must double";
}

/// Two levels that are the same mesh, prolongation the identity: the
/// driver's bookkeeping without decimation.
CascadeLevels same_mesh_twice(const Scene& scene) {
  CascadeLevels levels = single_level(scene.topology, scene.start, scene.end, scene.fixed);
  levels.levels.push_back(levels.levels.front());
  levels.prolongate = [](int, const std::vector<Vertices>& shells) { return shells; };
  return levels;
}

// K steps, one thread, to kRelativeTolerance of the linear interpolation's gradient.
CascadeOptions tight_cascade_options(const Scene& scene, int steps) {
  const PathEnergy e = make_energy(scene, steps);
  CascadeOptions o;
  o.steps = steps;
  o.base = one_thread();
  o.base.gradient_tolerance = kRelativeTolerance * gradient_norm(e, e.linear_interpolation());
  return o;
}

TEST(SolveCascade, OneLevelIsOneSolve) {
  const PinnedPlate plate;
  const CascadeOptions o = tight_cascade_options(plate.scene, 4);
  const CascadeResult r = solve_cascade(single_level(plate.scene.topology, plate.scene.start, plate.scene.end,
                                                     plate.scene.fixed),
                                        kMaterial, o);
  PathEnergy e = plate.energy(4);
  VectorXd x = e.linear_interpolation();
  const SolverSummary direct = solve(e, o.base, x);
  ASSERT_TRUE(r.summary.converged()) << r.summary.message;
  EXPECT_EQ(r.summary.iterations, direct.iterations);
  EXPECT_EQ(r.summary.path_energy, direct.path_energy);
  ASSERT_EQ(r.per_level.size(), 1u);
  EXPECT_EQ(r.per_level[0].start, "linear_interpolation");
  EXPECT_EQ(r.per_level[0].iterations, direct.iterations);
  EXPECT_FALSE(r.steps_auto);
}

TEST(SolveCascade, TwoLevelsDoubleKAndReachTheSingleLevelMinimum) {
  const PinnedPlate plate;
  CascadeOptions o = tight_cascade_options(plate.scene, 8);
  o.backends = {Backend::kLbfgs, Backend::kNewton};
  std::vector<CascadeStage> stages;
  o.on_stage = [&stages](const CascadeStage& s) { stages.push_back(s); };
  const CascadeResult r = solve_cascade(same_mesh_twice(plate.scene), kMaterial, o);
  ASSERT_TRUE(r.summary.converged()) << r.summary.message;
  ASSERT_EQ(r.per_level.size(), 2u);
  EXPECT_EQ(r.steps, 8);
  EXPECT_EQ(r.per_level[0].steps, 4);
  EXPECT_EQ(r.per_level[0].backend, Backend::kLbfgs);
  EXPECT_EQ(r.per_level[1].steps, 8);
  EXPECT_EQ(r.per_level[1].start, "prolongation, temporal refinement");
  EXPECT_GT(r.per_level[1].refinement_iterations, 0);
  EXPECT_GT(r.per_level[0].gradient_tolerance, r.per_level[1].gradient_tolerance) << "the coarse level is a start";
  ASSERT_EQ(stages.size(), 3u);  // solve K = 4, refine to 8, solve K = 8
  EXPECT_EQ(stages[1].kind, CascadeStage::Kind::kRefineInTime);
  EXPECT_EQ(stages[2].backend, Backend::kNewton);

  PathEnergy e = plate.energy(8);
  VectorXd x = e.linear_interpolation();
  const SolverSummary single = solve(e, o.base, x);
  ASSERT_TRUE(single.converged());
  EXPECT_NEAR(r.summary.path_energy, single.path_energy, 1e-9 * single.path_energy);
  EXPECT_LT(r.per_level[1].iterations, single.iterations) << "the cascade starts the fine solve closer";
}

// Temporal refinement makes a start: its two-step problems are solved to the
// looser of the level's tolerance and the paper's criterion, so a tighter
// final tolerance does not make them work harder (it did when they were
// solved to the finest tolerance).
TEST(SolveCascade, TemporalRefinementIsSolvedAsAStart) {
  const PinnedPlate plate;
  CascadeOptions loose = tight_cascade_options(plate.scene, 8);
  loose.base.gradient_tolerance *= 1e3;
  CascadeOptions tight = tight_cascade_options(plate.scene, 8);
  const CascadeResult a = solve_cascade(same_mesh_twice(plate.scene), kMaterial, loose);
  const CascadeResult b = solve_cascade(same_mesh_twice(plate.scene), kMaterial, tight);
  ASSERT_TRUE(a.summary.converged()) << a.summary.message;
  ASSERT_TRUE(b.summary.converged()) << b.summary.message;
  const double paper = 1e-4 * std::sqrt(8.0 * plate.scene.topology.num_vertices);
  ASSERT_LT(loose.base.gradient_tolerance, paper) << "both finest tolerances below the paper's criterion";
  EXPECT_GT(b.per_level[1].refinement_iterations, 0);
  EXPECT_EQ(a.per_level[1].refinement_iterations, b.per_level[1].refinement_iterations);
  EXPECT_GT(b.per_level[1].iterations, a.per_level[1].iterations) << "the path solve does work harder";
}

// SolverOptions::warm_start marks the solves that start from a path solved
// on their mesh: after temporal refinement, or the user's path; not the
// coarsest level's linear interpolation, nor a bare prolongation.
TEST(SolveCascade, WarmStartsAreThePathsSolvedOnTheirMesh) {
  const PinnedPlate plate;
  const auto warm_starts = [&](CascadeOptions o, const CascadeLevels& levels,
                               const std::vector<Vertices>* initial_path = nullptr) {
    std::vector<bool> warm;
    o.level_solver = [&warm](PathEnergy& level, const SolverOptions& options, VectorXd& x) {
      warm.push_back(options.warm_start);
      return solve(level, options, x);
    };
    EXPECT_TRUE(solve_cascade(levels, kMaterial, o, initial_path).summary.converged());
    return warm;
  };
  const CascadeOptions o = tight_cascade_options(plate.scene, 8);
  EXPECT_EQ(warm_starts(o, same_mesh_twice(plate.scene)), (std::vector<bool>{false, true})) << "K = 4, refined to 8";
  CascadeOptions no_refinement = o;
  no_refinement.coarsest_steps = 8;
  EXPECT_EQ(warm_starts(no_refinement, same_mesh_twice(plate.scene)), (std::vector<bool>{false, false}))
      << "a bare prolongation";
  const std::vector<Vertices> path = converged_path(plate.scene, 4);
  EXPECT_EQ(warm_starts(o, single_level(plate.scene.topology, plate.scene.start, plate.scene.end, plate.scene.fixed),
                        &path),
            (std::vector<bool>{true}))
      << "the user's K = 4 path, refined to 8";
}

TEST(SolveCascade, AStopOnTheCoarseLevelStillGivesAFinePath) {
  const PinnedPlate plate;
  CascadeOptions o;
  o.steps = 8;
  o.base = one_thread();
  int calls = 0;
  o.base.progress = [&calls](const IterationRecord&) { return ++calls < 3; };
  const CascadeResult r = solve_cascade(same_mesh_twice(plate.scene), kMaterial, o);
  EXPECT_EQ(r.summary.status, Status::kInterrupted);
  EXPECT_NE(r.summary.message.find("level 1 of 2"), std::string::npos) << r.summary.message;
  EXPECT_EQ(r.per_level.size(), 1u);
  EXPECT_EQ(r.steps, 4) << "the path so far is not refined in time";
  const PathEnergy e = plate.energy(4);
  EXPECT_DOUBLE_EQ(r.summary.path_energy, e.energy(e.unknowns(r.shells)));
}

// The time limit is the cascade's, not each solve's: a coarse level that
// uses it up stops the cascade there (status and message say so), and the
// finer level is not started with a time limit of its own.
TEST(SolveCascade, TheTimeLimitBoundsTheWholeCascade) {
  const PinnedPlate plate;
  CascadeOptions o;
  o.steps = 8;
  o.base = one_thread();
  o.base.backend = Backend::kDfp;  // thousands of iterations to the paper's criterion on the plate
  o.base.max_iterations = 1000000;
  o.base.max_time = 0.3;
  const CascadeResult r = solve_cascade(same_mesh_twice(plate.scene), kMaterial, o);
  EXPECT_EQ(r.summary.status, Status::kTimeLimit) << r.summary.message;
  EXPECT_NE(r.summary.message.find("stopped at the time limit on level 1 of 2"), std::string::npos)
      << r.summary.message;
  EXPECT_EQ(r.per_level.size(), 1u) << "level 2 never started";
  EXPECT_EQ(r.steps, 4);

  // So with continuation in eta: the first stage uses it up, no other starts.
  o.eta_from = 1e-3;
  o.steps = 4;
  const CascadeResult stiff = solve_cascade(single_level(plate.scene.topology, plate.scene.start, plate.scene.end,
                                                         plate.scene.fixed),
                                            Material{kMaterial.lambda, kMaterial.mu, 1.0}, o);
  EXPECT_EQ(stiff.summary.status, Status::kTimeLimit) << stiff.summary.message;
  EXPECT_NE(stiff.summary.message.find("on level 1 of 1 (continuation in eta at eta = 1.000e-03)"), std::string::npos)
      << "message: " << stiff.summary.message;
  ASSERT_EQ(stiff.per_level.size(), 1u);
  EXPECT_EQ(stiff.per_level[0].eta_continuation.size(), 1u);
  EXPECT_EQ(stiff.per_level[0].status, Status::kTimeLimit);
}

TEST(SolveCascade, AutoStepsRefinesUntilESettles) {
  const PinnedPlate plate;
  CascadeOptions o;
  o.steps = 2;
  o.auto_steps = true;
  o.steps_tolerance = 0.1;
  o.base = one_thread();
  const CascadeResult r = solve_cascade(single_level(plate.scene.topology, plate.scene.start, plate.scene.end,
                                                     plate.scene.fixed),
                                        kMaterial, o);
  ASSERT_TRUE(r.steps_auto);
  const StepsRefinement& auto_steps = *r.steps_auto;
  ASSERT_GE(auto_steps.samples.size(), 3u);
  EXPECT_TRUE(auto_steps.converged);
  const std::size_t n = auto_steps.samples.size();
  EXPECT_EQ(r.steps, auto_steps.samples.back().steps);
  const double last = auto_steps.samples[n - 1].path_energy, previous = auto_steps.samples[n - 2].path_energy;
  EXPECT_LE(std::abs(last - previous), 0.1 * last);
  if (n > 3) {
    const double before = auto_steps.samples[n - 3].path_energy;
    EXPECT_GT(std::abs(previous - before), 0.1 * previous) << "it went on only while E changed";
  }
  for (std::size_t i = 1; i < n; ++i) EXPECT_EQ(auto_steps.samples[i].steps, 2 * auto_steps.samples[i - 1].steps);
  for (const StepsSample& s : auto_steps.samples) std::printf("  K = %d: E = %.10g, %d iterations\n", s.steps, s.path_energy, s.iterations);
  std::printf("steps auto: %zu samples, last K = %d, E = %.10g; extrapolation %s %.10g +- %.2e (order %.2f)\n", n,
              r.steps, last, auto_steps.extrapolation.valid ? "" : auto_steps.extrapolation.message.c_str(),
              auto_steps.extrapolation.path_energy, auto_steps.extrapolation.error, auto_steps.extrapolation.order);
}

TEST(SolveCascade, ContinuationInEtaClimbsToTheStiffMinimum) {
  const PinnedPlate plate;
  const Material stiff{kMaterial.lambda, kMaterial.mu, 10.0};
  const int steps = 2;
  PathEnergy e = make_energy(plate.scene, steps, stiff);
  VectorXd x = e.linear_interpolation();
  SolverOptions direct_options = one_thread();
  direct_options.gradient_tolerance = 1e-7;  // above the round-off floor of the stiff gradient (7e-9 at E = 2e2)
  direct_options.max_iterations = 2000;
  const SolverSummary direct = solve(e, direct_options, x);
  ASSERT_TRUE(direct.converged()) << direct.message;

  CascadeOptions o;
  o.steps = steps;
  o.base = direct_options;
  o.eta_from = 0.1;
  std::vector<CascadeStage> stages;
  o.on_stage = [&stages](const CascadeStage& s) { stages.push_back(s); };
  const CascadeResult r = solve_cascade(single_level(plate.scene.topology, plate.scene.start, plate.scene.end,
                                                     plate.scene.fixed),
                                        stiff, o);
  ASSERT_TRUE(r.summary.converged()) << r.summary.message;  // a verified minimum at eta = 10
  // Here the climb ends at another minimum than the direct solve, a lower one (37.76 against 43.62).
  EXPECT_LT(r.summary.path_energy, 0.9 * direct.path_energy);
  ASSERT_EQ(r.per_level.size(), 1u);
  const LevelSummary& level = r.per_level[0];
  EXPECT_EQ(level.start, "linear_interpolation, continuation in eta");
  ASSERT_EQ(level.eta_continuation.size(), 2u) << "eta = 0.1 and 1, below 10";
  ASSERT_EQ(stages.size(), 3u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(stages[static_cast<std::size_t>(i)].kind, CascadeStage::Kind::kEtaContinuation);
    EXPECT_DOUBLE_EQ(stages[static_cast<std::size_t>(i)].eta, level.eta_continuation[static_cast<std::size_t>(i)].eta);
    EXPECT_EQ(level.eta_continuation[static_cast<std::size_t>(i)].status, Status::kConverged);
  }
  EXPECT_DOUBLE_EQ(level.eta_continuation[0].eta, 0.1);
  EXPECT_DOUBLE_EQ(level.eta_continuation[1].eta, 1.0);
  // Each stage's E is at its own η: it grows with η.
  EXPECT_LT(level.eta_continuation[0].path_energy, level.eta_continuation[1].path_energy);
  EXPECT_LT(level.eta_continuation[1].path_energy, r.summary.path_energy);
  EXPECT_EQ(stages[2].kind, CascadeStage::Kind::kSolve);
  EXPECT_LT(level.iterations, direct.iterations) << "the last stage starts near the stiff minimum";
  std::printf("eta = 10, K = 2: direct %d iterations; continuation %d + %d + %d\n", direct.iterations,
              level.eta_continuation[0].iterations, level.eta_continuation[1].iterations, level.iterations);

  o.eta_from = 10.0;
  EXPECT_THROW(solve_cascade(single_level(plate.scene.topology, plate.scene.start, plate.scene.end, plate.scene.fixed),
                             stiff, o),
               InputError)
      << "eta-from must be below eta";
  o.eta_from = -1.0;
  EXPECT_NE(o.validate(1).find("eta-from"), std::string::npos);
}

TEST(CascadeOptions, ABackendListMustFitTheLevels) {
  CascadeOptions o;
  o.backends = {Backend::kLbfgs, Backend::kNewton};
  EXPECT_TRUE(o.validate(2).empty());
  EXPECT_NE(o.validate(3).find("2 backends for 3 levels"), std::string::npos) << o.validate(3);
  o.backends = {Backend::kLbfgs};
  EXPECT_TRUE(o.validate(3).empty());
  o.coarsest_steps = 3;
  EXPECT_FALSE(o.validate(3).empty()) << "8 is not 3·2^m";
  o.coarsest_steps = 0;
  o.steps_tolerance = 0;
  EXPECT_FALSE(o.validate(1).empty());
}

}  // namespace
}  // namespace shellnewton
