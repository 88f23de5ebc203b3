// Temporal refinement (the paper's §8): K steps become 2K by a new shell in
// the middle of every step, the middle shell of the discrete geodesic with
// two steps between the step's ends. The K small problems are independent
// and are solved in parallel where the backend's libraries allow it.

#include <omp.h>

#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <optional>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/path_energy.h>

#include "solvers/monitor.h"

namespace shellnewton {
namespace {

/// Backends whose libraries may run in several threads at once (CHOLMOD with
/// one BLAS thread, or no library at all).
bool solves_in_parallel(Backend backend) {
  return backend == Backend::kNewton || backend == Backend::kNewtonCG || backend == Backend::kDfp ||
         backend == Backend::kLbfgs;
}

/// The middle shell of the two-step geodesic from `a` to `b`. It starts from
/// their midpoint, or, when a triangle collapses or an edge folds there (the
/// solve's fold barrier), from a copy of `a` (W[a, a] = 0 and W[a, b] is
/// finite for the shells of a path).
Vertices middle_shell(const Topology& topology, const Vertices& a, const Vertices& b, const Material& material,
                      const std::vector<int>& fixed, const SolverOptions& options, SolverSummary& summary) {
  PathEnergy energy(topology, a, b, 2, material, fixed);
  energy.set_fold_barrier(options.fold_barrier);
  Eigen::VectorXd x = energy.linear_interpolation();
  if (!std::isfinite(energy.energy(x))) x = energy.unknowns({a, a, b});
  summary = solve(energy, options, x);
  return energy.shells(x)[1];
}

/// One round: K steps to 2K.
std::vector<Vertices> halve_steps(const Topology& topology, const std::vector<Vertices>& shells,
                                  const Material& material, const std::vector<int>& fixed,
                                  const SolverOptions& options, std::vector<SolverSummary>& summaries) {
  const int steps = static_cast<int>(shells.size()) - 1;
  const int refined_steps = 2 * steps;
  SolverOptions each = options;
  {
    const double tolerance =
        options.gradient_tolerance >= 0
            ? options.gradient_tolerance
            : 1e-4 * std::sqrt(static_cast<double>(refined_steps) * static_cast<double>(topology.num_vertices));
    each.gradient_tolerance = tolerance / (steps * std::sqrt(static_cast<double>(steps)));
  }
  const int workers = options.threads > 0 ? options.threads : omp_get_max_threads();
  const bool parallel = solves_in_parallel(options.backend) && steps > 1 && workers > 1;
  if (parallel) each.threads = 1;

  // The progress callback is the caller's: one call at a time, and a stop
  // asked by one problem stops them all.
  // Their unknowns are not the caller's path's (SolverOptions::iterate_observer).
  each.iterate_observer = nullptr;
  std::mutex progress_lock;
  std::atomic<bool> stop{false};
  each.progress = [&](const IterationRecord& record) {
    if (stop) return false;
    if (!options.progress) return true;
    const std::lock_guard<std::mutex> lock(progress_lock);
    if (!options.progress(record)) stop = true;
    return !stop;
  };

  std::vector<Vertices> middles(static_cast<std::size_t>(steps));
  summaries.assign(static_cast<std::size_t>(steps), SolverSummary{});
  std::vector<std::exception_ptr> failures(static_cast<std::size_t>(steps));
  std::optional<detail::SerialBlas> serial_blas;  // one BLAS thread per problem, restored after
  if (parallel) serial_blas.emplace();
  const auto solve_step = [&](int k) {
    const auto i = static_cast<std::size_t>(k);
    try {
      middles[i] = middle_shell(topology, shells[i], shells[i + 1], material, fixed, each, summaries[i]);
    } catch (const InputError& e) {
      failures[i] = std::make_exception_ptr(
          InputError("temporal refinement of step " + std::to_string(k + 1) + ": " + e.what()));
    } catch (...) {
      failures[i] = std::current_exception();
    }
  };
  // Not even an inactive parallel region around serial solves: within one,
  // each of CHOLMOD's own OpenMP regions starts a nested team of threads
  // anew (docs/multilevel.md, "Temporal refinement").
  if (parallel) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(workers)
    for (int k = 0; k < steps; ++k) solve_step(k);
  } else {
    for (int k = 0; k < steps; ++k) solve_step(k);
  }
  for (const std::exception_ptr& failure : failures)
    if (failure) std::rethrow_exception(failure);

  std::vector<Vertices> refined;
  refined.reserve(static_cast<std::size_t>(refined_steps) + 1);
  for (int k = 0; k < steps; ++k) {
    refined.push_back(shells[static_cast<std::size_t>(k)]);
    refined.push_back(std::move(middles[static_cast<std::size_t>(k)]));
  }
  refined.push_back(shells.back());
  return refined;
}

}  // namespace

bool reachable_by_refinement(int from, int steps) {
  if (from < 1 || steps < from || steps % from != 0) return false;
  const int factor = steps / from;
  return (factor & (factor - 1)) == 0;
}

std::vector<Vertices> refine_in_time(const Topology& topology, const std::vector<Vertices>& shells,
                                     const Material& material, const std::vector<int>& fixed, int steps,
                                     const SolverOptions& options, std::vector<SolverSummary>* summaries) {
  if (shells.size() < 2) throw InputError("temporal refinement: a path needs at least two shells");
  const int from = static_cast<int>(shells.size()) - 1;
  if (!reachable_by_refinement(from, steps))
    throw InputError("temporal refinement: " + std::to_string(steps) + " steps cannot be reached from " +
                     std::to_string(from) + " by halving steps (only " + std::to_string(from) + "·2^m)");
  if (summaries) summaries->clear();
  std::vector<Vertices> path = shells;
  while (static_cast<int>(path.size()) - 1 < steps) {
    std::vector<SolverSummary> round;
    path = halve_steps(topology, path, material, fixed, options, round);
    bool interrupted = false;
    for (SolverSummary& summary : round) {
      interrupted = interrupted || summary.status == Status::kInterrupted;
      if (summaries) summaries->push_back(std::move(summary));
    }
    if (interrupted) break;
  }
  return path;
}

}  // namespace shellnewton
