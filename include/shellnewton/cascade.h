#pragma once
/// @file
/// The multilevel cascade in space and time (the paper's §8, Fig. 13): a
/// geodesic is solved first on a coarse mesh with few steps, then carried to
/// finer meshes (prolongation, multilevel.h) and to more steps (temporal
/// refinement) and solved again, level by level, so that the fine problem
/// starts close to its minimiser. Also: reading a path that `solve` wrote, to
/// start from it.

#include <functional>
#include <optional>
#include <shellnewton/energy.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/output.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

namespace shellnewton {

/// Temporal refinement of a path of K steps (K+1 shells, end shells included)
/// to `steps` = K·2^m steps: m rounds, each of which halves every step. A new
/// shell between shells k and k+1 is the middle shell of the discrete
/// geodesic with two steps between them (those two fixed, the fixed vertices
/// at their midpoints, as the linear interpolation puts them), solved with
/// `options` from the midpoint of its neighbours. The K problems of a round
/// are independent: with newton, newton-cg, dfp and lbfgs they are solved in
/// parallel, one thread each (options.threads of them at a time, 0: OpenMP's
/// default); ipopt and kinsol run them one after another with all threads
/// (MUMPS' sequential library and Ipopt's interface to it keep process-wide
/// state). options.gradient_tolerance is that of the refined path (negative:
/// the paper's criterion for it); each problem gets the share of one new
/// shell, in its own units (a two-step path energy is K times smaller than
/// the refined path's terms of the same shell): tolerance / (K·sqrt(K)).
/// options.progress is called for every problem's iterations, one call at a
/// time; when it returns false, every problem stops and the path of that
/// round is returned, its new shells the problems' best so far (fewer steps
/// than asked when more rounds were due). Throws InputError when `steps` is
/// not K·2^m.
/// @param[out] summaries  optional: one per problem solved, in path order
std::vector<Vertices> refine_in_time(const Topology& topology, const std::vector<Vertices>& shells,
                                     const Material& material, const std::vector<int>& fixed, int steps,
                                     const SolverOptions& options, std::vector<SolverSummary>* summaries = nullptr);

/// Whether `steps` is reached from `from` by halving every step m >= 0 times.
bool reachable_by_refinement(int from, int steps);

/// The levels a cascade runs on, coarsest first (the last is the problem
/// itself), and how a path is carried from level l to level l+1.
struct CascadeLevels {
  std::vector<Level> levels;
  /// The K+1 shells of a path on level l to level l+1 (Hierarchy::prolongate).
  std::function<std::vector<Vertices>(int l, const std::vector<Vertices>& shells)> prolongate;
};

/// The levels of `hierarchy`, prolongated by Hierarchy::prolongate (the
/// result keeps the hierarchy).
CascadeLevels cascade_levels(Hierarchy hierarchy);

/// One level: the problem itself, nothing to prolongate.
CascadeLevels single_level(const Topology& topology, const Vertices& start, const Vertices& end,
                           const std::vector<int>& fixed);

/// `--steps auto`: the path energy of the finest level after each K.
struct StepsSample {
  int steps = 0;
  double path_energy = 0.0;
  int iterations = 0;
  double seconds = 0.0;
  Status status = Status::kError;
};

/// E_K ≈ E_∞ + c·K^−p fitted through the last three samples (K, 2K, 4K).
struct StepsExtrapolation {
  bool valid = false;  ///< false: fewer than three samples, or differences that do not shrink geometrically
  double path_energy = 0.0;  ///< E_∞
  /// With four or more samples, |E_∞ − the previous three samples' E_∞|;
  /// with three, |E_∞ − E_4K| (the correction itself).
  double error = 0.0;
  double order = 0.0;        ///< p
  double coefficient = 0.0;  ///< c
  std::string message;       ///< why not valid
};

/// The fit of StepsExtrapolation over `samples` (K doubling from one to the next).
StepsExtrapolation extrapolate_steps(const std::vector<StepsSample>& samples);

/// What `--steps auto` did.
struct StepsRefinement {
  double tolerance = 0.0;     ///< relative change of E that stops the refinement
  bool converged = false;     ///< the last change was below the tolerance
  std::vector<StepsSample> samples;
  StepsExtrapolation extrapolation;
};

/// What a stage of the cascade is about to do (CascadeOptions::on_stage).
struct CascadeStage {
  enum class Kind { kSolve, kRefineInTime, kEtaContinuation };
  Kind kind = Kind::kSolve;
  int level = 0;  ///< 0: the coarsest
  int levels = 1;
  int vertices = 0;
  int steps = 0;  ///< K of the path solved (kRefineInTime: K after the refinement)
  Backend backend = Backend::kNewton;
  double eta = 0.0;  ///< kEtaContinuation: the bending weight of this solve
};

struct CascadeOptions {
  /// K on the finest level. With auto_steps: the start K of the finest level
  /// (0: that of the coarsest level).
  int steps = 8;
  /// K on the coarsest level; 0: the default rule, steps / 2^(L−1) or, when
  /// that is no integer >= 2, the smallest K >= 2 that doubles to `steps`
  /// within the levels (steps itself if none does). K doubles from each level
  /// to the next until it reaches `steps`; the finest level refines the rest.
  int coarsest_steps = 0;
  /// Refine K on the finest level until the path energy changes by less than
  /// steps_tolerance (relative), at least twice (so that the extrapolation
  /// has three samples), at most to max_steps.
  bool auto_steps = false;
  double steps_tolerance = 1e-3;
  int max_steps = 64;
  /// Continuation in η for stiff bending (docs/stability.md): when > 0, the
  /// first solve (coarsest level) is preceded by solves at η = eta_from,
  /// 10·eta_from, … below the material's η, each started from the end of the
  /// one before and solved to the paper's criterion (or the level's tolerance
  /// when looser): minima at a smaller η are close to the stiff one and easier
  /// to reach from the linear interpolation. 0: none; else 0 < eta_from < η.
  double eta_from = 0.0;
  /// One backend per level, coarsest first, or one for every level; empty:
  /// base.backend everywhere.
  std::vector<Backend> backends;
  /// The finest level's solver: its tolerance (negative: the paper's
  /// criterion), iteration limit (per solve), time limit (max_time: for the
  /// whole cascade, each solve getting what is left), threads, backend options and
  /// progress callback (called for every solve and temporal refinement; when
  /// it returns false the cascade stops). A coarser level is solved to the
  /// looser of the paper's criterion and the finest tolerance scaled by
  /// sqrt(its unknowns / the finest level's): its path is only a start.
  SolverOptions base;
  /// Called before every stage (optional).
  std::function<void(const CascadeStage&)> on_stage;
  /// Solves one level's path (optional; default solve()). A solve that ends
  /// with status kError stops the cascade there.
  std::function<SolverSummary(PathEnergy&, const SolverOptions&, Eigen::VectorXd&)> level_solver;

  /// Empty when valid for `levels` levels, else the first invalid option in one line.
  std::string validate(int levels) const;
};

/// The outcome of a cascade.
struct CascadeResult {
  int steps = 0;                 ///< K of the final path
  std::vector<Vertices> shells;  ///< the final path on the finest level, K+1 shells
  /// The finest level's last solve, with path_energy and gradient_norm
  /// those of `shells` (also when the cascade stopped on a coarser level:
  /// the path so far is then carried to the finest level unsolved, and the
  /// status says why).
  SolverSummary summary;
  std::vector<LevelSummary> per_level;  ///< coarsest first
  std::optional<StepsRefinement> steps_auto;
};

/// Solves the cascade on `levels` with `material`: the coarsest level from
/// the linear interpolation of its end shells, or, when `initial_path` is
/// given (one level only: a path on that level, with a K that refinement
/// takes to options.steps), from that path. Throws InputError for invalid
/// options or an initial path that does not fit.
CascadeResult solve_cascade(const CascadeLevels& levels, const Material& material, const CascadeOptions& options,
                            const std::vector<Vertices>* initial_path = nullptr);

/// Reads the path that write_solve_output() wrote into `directory`: its
/// report.json (for K and the shell names) and the K+1 shells. Checks that
/// every shell has the connectivity of `topology` and that the end shells are
/// `start` and `end` (to 1e-12 of the shells' size: the files hold doubles).
/// Throws InputError ("<directory or file>: <problem>", one line) otherwise.
std::vector<Vertices> read_solved_path(const std::string& directory, const Topology& topology, const Vertices& start,
                                       const Vertices& end);

}  // namespace shellnewton
