// The cascade driver (the paper's §8, Fig. 13): level by level, coarsest
// first, a path is started (linear interpolation, prolongation of the
// coarser level's path, or a given path), refined in time up to the level's
// K, and solved; the finest level may go on refining K (a given K, or
// `--steps auto`). Coarse levels are solved loosely: their paths are starts.

#include <algorithm>
#include <chrono>
#include <memory>
#include <cmath>
#include <numeric>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>

#include "solvers/monitor.h"

namespace shellnewton {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

double paper_tolerance(int steps, int vertices) {
  return 1e-4 * std::sqrt(static_cast<double>(steps) * static_cast<double>(vertices));
}

/// K on each level, coarsest first (CascadeOptions::coarsest_steps).
std::vector<int> steps_schedule(const CascadeOptions& options, int levels) {
  int coarsest = options.coarsest_steps;
  if (coarsest == 0) {
    coarsest = options.steps;
    for (int halvings = levels - 1; halvings > 0; --halvings)
      if (options.steps % (1 << halvings) == 0 && options.steps >> halvings >= 2) {
        coarsest = options.steps >> halvings;
        break;
      }
  }
  std::vector<int> steps;
  for (int l = 0, k = coarsest; l < levels; ++l, k = std::min(2 * k, options.steps)) steps.push_back(k);
  return steps;
}

Backend level_backend(const CascadeOptions& options, int level) {
  if (options.backends.empty()) return options.base.backend;
  return options.backends[options.backends.size() == 1 ? 0 : static_cast<std::size_t>(level)];
}

/// The driver's state while it goes through the levels.
class Cascade {
 public:
  Cascade(const CascadeLevels& levels, const Material& material, const CascadeOptions& options)
      : levels_(levels), material_(material), options_(options),
        steps_(steps_schedule(options, static_cast<int>(levels.levels.size()))) {}

  CascadeResult run(const std::vector<Vertices>* initial_path) {
    const int count = static_cast<int>(levels_.levels.size());
    std::vector<Vertices> shells;
    for (int l = 0; l < count && !stopped_; ++l) {
      const Clock::time_point started = Clock::now();
      const Level& level = levels_.levels[static_cast<std::size_t>(l)];
      LevelSummary summary;
      summary.vertices = level.topology.num_vertices;
      summary.faces = level.topology.num_faces();
      summary.steps = steps_[static_cast<std::size_t>(l)];
      summary.backend = level_backend(options_, l);
      if (l > 0) {
        shells = levels_.prolongate(l - 1, shells);
        summary.start = "prolongation";
      } else if (initial_path) {
        shells = *initial_path;
        summary.start = "initial_path";
      } else {
        const PathEnergy linear(level.topology, level.start, level.end, steps_[0], material_, level.fixed_vertices);
        shells = linear.shells(linear.linear_interpolation());
        summary.start = "linear_interpolation";
      }
      const bool collapsed = (l > 0 || initial_path) && replace_collapsed_start(l, summary, shells);
      // A warm start (SolverOptions::warm_start) is a path solved on this
      // mesh: the user's, or temporal refinement's, whose two-step solves
      // relax the prolongated shells too. A bare prolongation is not (on the
      // finger's finest of four levels its exact Hessian is indefinite).
      warm_ = initial_path && !collapsed;
      if (steps_of(shells) < steps_[static_cast<std::size_t>(l)]) {
        refine(l, summary, shells, steps_[static_cast<std::size_t>(l)]);
        summary.start += ", temporal refinement";
        warm_ = !collapsed;
      }
      // (The minimum at η / 10 is not a warm start for η: the stiff energy's
      // exact Hessian there can be far from positive definite.)
      if (l == 0 && options_.eta_from > 0) continue_in_eta(l, summary, shells);
      // The finest level goes on doubling K (each doubling a level in time)
      // up to the requested K, or until E settles (--steps auto).
      const bool finest = l == count - 1;
      while (!stopped_) {
        solve_level(l, summary, shells);
        const int steps = steps_of(shells);
        const bool last_solve =
            finest &&
            (options_.auto_steps ? steps_converged() || 2 * steps > options_.max_steps : steps >= options_.steps);
        if (!last_solve) stop_if_out_of_time(l, "solve with K = " + std::to_string(steps));
        if (!finest || last_solve || stopped_) break;
        refine(l, summary, shells, 2 * steps);
        warm_ = true;
      }
      summary.seconds = seconds_since(started);
      result_.per_level.push_back(summary);
    }
    // A stop on a coarser level: the path so far, carried to the finest level unsolved.
    for (int l = static_cast<int>(result_.per_level.size()); l < count; ++l)
      shells = levels_.prolongate(l - 1, shells);
    finish(shells);
    return std::move(result_);
  }

 private:
  static int steps_of(const std::vector<Vertices>& shells) { return static_cast<int>(shells.size()) - 1; }
  /// Level::fixed_vertices are sorted and unique.
  static int free_vertices(const Level& level) {
    return level.topology.num_vertices - static_cast<int>(level.fixed_vertices.size());
  }

  /// The tolerance of a solve of level l with K steps: the finest level's
  /// own, or, for a start of it, the looser of the paper's criterion and
  /// the finest tolerance scaled to the unknowns.
  double tolerance(int l, int steps) const {
    const int count = static_cast<int>(levels_.levels.size());
    const Level& level = levels_.levels[static_cast<std::size_t>(l)];
    const Level& finest_level = levels_.levels.back();
    const int final_steps = options_.auto_steps ? steps : options_.steps;
    const double finest = options_.base.gradient_tolerance >= 0
                              ? options_.base.gradient_tolerance
                              : paper_tolerance(final_steps, finest_level.topology.num_vertices);
    if ((l == count - 1 && steps >= final_steps) || final_steps < 2) return finest;
    const double share = std::sqrt(static_cast<double>(free_vertices(level)) * (steps - 1) /
                                   (static_cast<double>(free_vertices(finest_level)) * (final_steps - 1)));
    return std::max(paper_tolerance(steps, level.topology.num_vertices), finest * share);
  }

  /// The tolerance of a start (a stage of continuation in η, the two-step
  /// problems of temporal refinement): the looser of the level's and the
  /// paper's criterion. A start's error is dominated by what the next solve
  /// changes anyway (the old shells of a refined path are not the refined
  /// path's), so solving it to the finest tolerance buys nothing.
  double start_tolerance(int l, int steps) const {
    const int vertices = levels_.levels[static_cast<std::size_t>(l)].topology.num_vertices;
    return std::max(tolerance(l, steps), paper_tolerance(steps, vertices));
  }

  SolverOptions level_options(int l, int steps) const {
    SolverOptions options = options_.base;
    options.backend = level_backend(options_, l);
    options.gradient_tolerance = tolerance(l, steps);
    // The time limit is the cascade's: each solve gets what is left (a
    // solve given none stops after its first iteration).
    if (options.max_time > 0) options.max_time = std::max(options.max_time - seconds_since(started_), 1e-9);
    return options;
  }

  /// After a solve that more stages follow: when it ended at its time limit
  /// and the cascade's has passed, the cascade stops there.
  void stop_if_out_of_time(int l, const std::string& where, Status status) {
    if (status == Status::kTimeLimit && options_.base.max_time > 0 && seconds_since(started_) >= options_.base.max_time)
      stop(l, where, Status::kTimeLimit);
  }
  void stop_if_out_of_time(int l, const std::string& where) { stop_if_out_of_time(l, where, last_.status); }

  CascadeStage stage(CascadeStage::Kind kind, int l, int steps, double eta = 0.0) const {
    const Level& level = levels_.levels[static_cast<std::size_t>(l)];
    return {kind, l, static_cast<int>(levels_.levels.size()), level.topology.num_vertices, steps,
            level_backend(options_, l), eta};
  }

  /// A start with a collapsed triangle or a fold (the solve's fold barrier;
  /// a prolongated vertex can fold a triangle that the coarse mesh did not
  /// have) becomes the level's linear interpolation with as many steps,
  /// before temporal refinement or a solve meets it.
  /// Returns whether it did.
  bool replace_collapsed_start(int l, LevelSummary& summary, std::vector<Vertices>& shells) const {
    const Level& level = levels_.levels[static_cast<std::size_t>(l)];
    PathEnergy energy(level.topology, level.start, level.end, steps_of(shells), material_, level.fixed_vertices);
    energy.set_fold_barrier(options_.base.fold_barrier);
    if (std::isfinite(energy.energy(energy.unknowns(shells)))) return false;
    shells = energy.shells(energy.linear_interpolation());
    summary.start += " (collapsed triangle: linear interpolation instead)";
    return true;
  }

  /// Solves level l's path `shells` (K = its steps) with `material` to
  /// `tolerance`, from where the shells are; they become the end of the
  /// solve, whose summary is last_. An interrupted or failed solve stops the
  /// cascade, `where` naming it.
  const SolverSummary& solve_path(int l, const Material& material, double tolerance, std::vector<Vertices>& shells,
                                  const std::string& where, bool warm = false) {
    const Level& level = levels_.levels[static_cast<std::size_t>(l)];
    PathEnergy energy(level.topology, level.start, level.end, steps_of(shells), material, level.fixed_vertices);
    Eigen::VectorXd x = energy.unknowns(shells);
    SolverOptions options = level_options(l, steps_of(shells));
    options.gradient_tolerance = tolerance;
    options.warm_start = warm;
    last_ = options_.level_solver ? options_.level_solver(energy, options, x) : solve(energy, options, x);
    last_level_ = l;
    shells = energy.shells(x);
    if (last_.status == Status::kInterrupted || last_.status == Status::kError) stop(l, where, last_.status);
    return last_;
  }

  /// The solves at η = eta_from, 10·eta_from, … < η before the level's first
  /// solve, each from the end of the one before and to the paper's criterion
  /// (a start). A stage that ends short of it (a cap, a fold) still hands on
  /// its best iterate.
  void continue_in_eta(int l, LevelSummary& summary, std::vector<Vertices>& shells) {
    const int steps = steps_of(shells);
    summary.start += ", continuation in eta";
    for (double eta = options_.eta_from; eta < material_.eta * (1 - 1e-12) && !stopped_; eta *= 10) {
      if (options_.on_stage) options_.on_stage(stage(CascadeStage::Kind::kEtaContinuation, l, steps, eta));
      Material material = material_;
      material.eta = eta;
      const std::string where = "continuation in eta at eta = " + detail::format(eta);
      const SolverSummary& solved = solve_path(l, material, start_tolerance(l, steps), shells, where);
      summary.eta_continuation.push_back({eta, solved.status, solved.iterations, solved.path_energy,
                                          solved.gradient_norm, solved.timings.total});
      stop_if_out_of_time(l, where);
      if (stopped_) summary.status = solved.status;
    }
  }

  void refine(int l, LevelSummary& summary, std::vector<Vertices>& shells, int steps) {
    const Clock::time_point started = Clock::now();
    if (options_.on_stage) options_.on_stage(stage(CascadeStage::Kind::kRefineInTime, l, steps));
    const Level& level = levels_.levels[static_cast<std::size_t>(l)];
    std::vector<SolverSummary> problems;
    SolverOptions options = level_options(l, steps);
    options.gradient_tolerance = start_tolerance(l, steps);
    shells = refine_in_time(level.topology, shells, material_, level.fixed_vertices, steps, options, &problems);
    const std::string where = "temporal refinement to K = " + std::to_string(steps);
    for (const SolverSummary& problem : problems) {
      summary.refinement_iterations += problem.iterations;
      stop_if_out_of_time(l, where, problem.status);
      if (problem.status == Status::kInterrupted) stop(l, where);
      if (stopped_) summary.status = stop_status_;
    }
    summary.refinement_seconds += seconds_since(started);
  }

  void solve_level(int l, LevelSummary& summary, std::vector<Vertices>& shells) {
    const int steps = steps_of(shells);
    if (options_.on_stage) options_.on_stage(stage(CascadeStage::Kind::kSolve, l, steps));
    const SolverSummary& solved =
        solve_path(l, material_, tolerance(l, steps), shells, "solve with K = " + std::to_string(steps), warm_);
    summary.steps = steps;
    summary.status = solved.status;
    summary.iterations += solved.iterations;
    summary.path_energy = solved.path_energy;
    summary.gradient_norm = solved.gradient_norm;
    summary.gradient_tolerance = solved.gradient_tolerance;
    if (l == static_cast<int>(levels_.levels.size()) - 1 && options_.auto_steps)
      samples_.push_back({steps, solved.path_energy, solved.iterations, solved.timings.total, solved.status});
  }

  /// --steps auto: at least three samples, the last change below the tolerance.
  bool steps_converged() const {
    const std::size_t n = samples_.size();
    return n >= 3 && std::abs(samples_[n - 1].path_energy - samples_[n - 2].path_energy) <=
                         options_.steps_tolerance * std::abs(samples_[n - 1].path_energy);
  }

  void stop(int l, const std::string& where, Status status = Status::kInterrupted) {
    if (stopped_) return;
    stopped_ = true;
    stop_status_ = status;
    const char* what = status == Status::kError       ? "failed"
                       : status == Status::kTimeLimit ? "stopped at the time limit"
                                                      : "interrupted";
    stopped_in_ = std::string(what) + " on level " + std::to_string(l + 1) + " of " +
                  std::to_string(levels_.levels.size()) + " (" + where + ")";
  }

  /// The result: the last solve, with the figures of the final path (which
  /// differs from that solve's path when the cascade stopped before the end).
  void finish(std::vector<Vertices>& shells) {
    const Level& finest = levels_.levels.back();
    result_.steps = steps_of(shells);
    result_.summary = last_;
    SolverSummary& summary = result_.summary;
    if (stopped_) {
      if (last_level_ < 0) summary.backend = level_backend(options_, 0);
      summary.status = stop_status_;
      summary.message = stopped_in_ + (last_level_ >= 0 ? ": " + last_.message : "");
      PathEnergy energy(finest.topology, finest.start, finest.end, result_.steps, material_, finest.fixed_vertices);
      Eigen::VectorXd grad;
      summary.path_energy = energy.gradient(energy.unknowns(shells), grad);
      summary.gradient_norm = grad.norm();
      summary.paper_criterion_met = summary.gradient_norm < paper_tolerance(result_.steps, finest.topology.num_vertices);
    }
    result_.shells = std::move(shells);
    if (options_.auto_steps) {
      StepsRefinement refinement;
      refinement.tolerance = options_.steps_tolerance;
      refinement.samples = samples_;
      refinement.converged = !stopped_ && steps_converged();
      refinement.extrapolation = extrapolate_steps(samples_);
      result_.steps_auto = std::move(refinement);
    }
  }

  const CascadeLevels& levels_;
  const Material& material_;
  const CascadeOptions& options_;
  const Clock::time_point started_ = Clock::now();
  std::vector<int> steps_;
  bool warm_ = false;  ///< whether the level's next solve starts from a path solved on its mesh
  bool stopped_ = false;
  Status stop_status_ = Status::kInterrupted;
  std::string stopped_in_;
  SolverSummary last_;
  int last_level_ = -1;  ///< the level of last_; -1: no solve yet
  std::vector<StepsSample> samples_;
  CascadeResult result_;
};

}  // namespace

std::string CascadeOptions::validate(int levels) const {
  if (levels < 1) return "levels: " + std::to_string(levels) + " levels: must be >= 1";
  if (steps < 1) return "steps: " + std::to_string(steps) + ": the number of steps K must be >= 1";
  if (coarsest_steps < 0) return "coarsest steps: " + std::to_string(coarsest_steps) + ": must be >= 1 (0: the rule)";
  if (coarsest_steps > 0 && !reachable_by_refinement(coarsest_steps, steps))
    return "coarsest steps: " + std::to_string(steps) + " steps cannot be reached from " +
           std::to_string(coarsest_steps) + " by halving steps";
  if (!(steps_tolerance > 0 && std::isfinite(steps_tolerance)))
    return "steps-tol: " + std::to_string(steps_tolerance) + ": must be finite and > 0";
  if (!(eta_from >= 0 && std::isfinite(eta_from)))
    return "eta-from: " + detail::format(eta_from) + ": must be finite and >= 0 (0: no continuation in eta)";
  if (auto_steps && max_steps < steps)
    return "max steps: " + std::to_string(max_steps) + ": must be >= the start K " + std::to_string(steps);
  if (backends.size() > 1 && backends.size() != static_cast<std::size_t>(levels))
    return "backend: " + std::to_string(backends.size()) + " backends for " + std::to_string(levels) +
           " levels: give one, or one per level (coarsest first)";
  for (std::size_t l = 0; l < std::max<std::size_t>(1, backends.size()); ++l) {
    SolverOptions options = base;
    if (!backends.empty()) options.backend = backends[l];
    if (std::string why = options.validate(); !why.empty()) return why;
  }
  return {};
}

CascadeLevels cascade_levels(Hierarchy hierarchy) {
  auto shared = std::make_shared<const Hierarchy>(std::move(hierarchy));
  CascadeLevels levels;
  for (int l = 0; l < shared->num_levels(); ++l) levels.levels.push_back(shared->level(l));
  levels.prolongate = [shared](int l, const std::vector<Vertices>& shells) { return shared->prolongate(l, shells); };
  return levels;
}

CascadeLevels single_level(const Topology& topology, const Vertices& start, const Vertices& end,
                           const std::vector<int>& fixed) {
  Level level;
  level.topology = topology;
  level.start = start;
  level.end = end;
  level.finest_vertex.resize(static_cast<std::size_t>(topology.num_vertices));
  std::iota(level.finest_vertex.begin(), level.finest_vertex.end(), 0);
  level.fixed_vertices = fixed;
  return {{std::move(level)}, nullptr};
}

StepsExtrapolation extrapolate_steps(const std::vector<StepsSample>& samples) {
  StepsExtrapolation fit;
  const std::size_t n = samples.size();
  if (n < 3) {
    fit.message = "needs three K, has " + std::to_string(n);
    return fit;
  }
  // Through (K, E_1), (2K, E_2), (4K, E_3): E_1 − E_2 = c K^−p (1 − 2^−p) and
  // E_2 − E_3 = 2^−p (E_1 − E_2), so 2^p is the ratio of the differences.
  auto through = [&](std::size_t last, StepsExtrapolation& out) {
    const StepsSample &a = samples[last - 2], &b = samples[last - 1], &c = samples[last];
    if (b.steps != 2 * a.steps || c.steps != 2 * b.steps) {
      out.message = "K does not double between the last three samples";
      return false;
    }
    const double d1 = a.path_energy - b.path_energy, d2 = b.path_energy - c.path_energy;
    if (!(d1 != 0 && d2 / d1 > 0 && d2 / d1 < 1)) {
      out.message = "the differences of E do not shrink geometrically (" + std::to_string(d1) + ", " +
                    std::to_string(d2) + ")";
      return false;
    }
    const double ratio = d1 / d2;  // 2^p
    out.order = std::log2(ratio);
    out.path_energy = c.path_energy - d2 / (ratio - 1);
    out.coefficient = (c.path_energy - out.path_energy) * std::pow(static_cast<double>(c.steps), out.order);
    out.valid = true;
    return true;
  };
  if (!through(n - 1, fit)) return fit;
  StepsExtrapolation previous;
  fit.error = n >= 4 && through(n - 2, previous) ? std::abs(fit.path_energy - previous.path_energy)
                                                 : std::abs(fit.path_energy - samples[n - 1].path_energy);
  return fit;
}

CascadeResult solve_cascade(const CascadeLevels& levels, const Material& material, const CascadeOptions& options,
                            const std::vector<Vertices>* initial_path) {
  const int count = static_cast<int>(levels.levels.size());
  if (const std::string why = options.validate(count); !why.empty()) throw InputError(why);
  if (count > 1 && !levels.prolongate) throw InputError("cascade: several levels and no prolongation");
  if (initial_path) {
    if (count != 1) throw InputError("init: an initial path is a path on the finest mesh: use one level");
    const int from = static_cast<int>(initial_path->size()) - 1;
    if (!reachable_by_refinement(from, options.steps))
      throw InputError("init: " + std::to_string(options.steps) + " steps cannot be reached from the " +
                       std::to_string(from) + " of the initial path by halving steps");
  }
  material.validate();
  if (options.eta_from > 0 && !(options.eta_from < material.eta))
    throw InputError("eta-from: " + detail::format(options.eta_from) + ": must be below eta = " +
                     detail::format(material.eta) + " (the continuation goes up to eta)");
  return Cascade(levels, material, options).run(initial_path);
}

}  // namespace shellnewton
