#include "cli/guarded_solve.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <new>
#include <shellnewton/errors.h>
#include <vector>

namespace shellnewton::cli {
namespace {

struct InjectedFault {
  std::string kind;  // empty: none
  int iteration = -1;
};

InjectedFault injected_fault() {
  const char* text = std::getenv("SHELLNEWTON_INJECT_FAULT");
  if (!text) return {};
  const std::string spec = text;
  const auto colon = spec.find(':');
  InjectedFault fault;
  fault.kind = spec.substr(0, colon);
  if (colon == std::string::npos || (fault.kind != "bad_alloc" && fault.kind != "internal"))
    throw InputError("SHELLNEWTON_INJECT_FAULT=" + spec + ": expected bad_alloc:N or internal:N");
  fault.iteration = std::atoi(spec.c_str() + colon + 1);
  return fault;
}

[[noreturn]] void raise(const InjectedFault& fault) {
  if (fault.kind == "bad_alloc") throw std::bad_alloc();
  throw InternalError("injected internal error at iteration " + std::to_string(fault.iteration));
}

/// The summary of a solve that failed with `failure`, `x` replaced by the
/// best valid path held (see guarded_solve).
SolverSummary failed_summary(PathEnergy& energy, const SolverOptions& options, const Eigen::VectorXd& start,
                             Eigen::VectorXd& x, std::vector<IterationRecord> history, const std::string& failure,
                             double seconds) {
  const double start_energy = energy.energy(start);
  const double left_energy = x.size() == start.size() ? energy.energy(x) : std::nan("");
  const bool keep_left = std::isfinite(left_energy) && left_energy <= start_energy && x != start;
  if (!keep_left) x = start;
  Eigen::VectorXd gradient;
  SolverSummary summary;
  summary.backend = options.backend;
  summary.status = Status::kError;
  summary.path_energy = energy.gradient(x, gradient);
  summary.gradient_norm = gradient.norm();
  summary.gradient_tolerance =
      options.gradient_tolerance >= 0 ? options.gradient_tolerance : paper_gradient_tolerance(energy);
  summary.paper_criterion_met = summary.gradient_norm < paper_gradient_tolerance(energy);
  summary.initial_gradient_norm = history.empty() ? std::nan("") : history.front().gradient_norm;
  summary.iterations = history.empty() ? 0 : history.back().iteration;
  summary.history = std::move(history);
  summary.timings.total = seconds;
  summary.message = failure + "; the path written is " +
                    (keep_left ? "the iterate the solver held" : "the start (the solver held no better valid path)");
  return summary;
}

}  // namespace

GuardedSolve guarded_solve(PathEnergy& energy, SolverOptions options, Eigen::VectorXd& x) {
  const auto started = std::chrono::steady_clock::now();
  const InjectedFault fault = injected_fault();
  std::vector<IterationRecord> history;
  const auto progress = options.progress;
  options.progress = [&](const IterationRecord& record) {
    history.push_back(record);
    if (record.iteration == fault.iteration) raise(fault);
    return !progress || progress(record);
  };
  const Eigen::VectorXd start = x;
  GuardedSolve result;
  try {
    result.summary = solve(energy, options, x);
    return result;
  } catch (const InputError&) {
    throw;
  } catch (const std::bad_alloc&) {
    result.failure = "out of memory during the solve (std::bad_alloc)";
  } catch (const std::exception& e) {
    result.failure = std::string("the solve failed: ") + e.what();
  } catch (...) {
    result.failure = "the solve failed: an unknown exception";
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  result.summary = failed_summary(energy, options, start, x, std::move(history), result.failure, seconds);
  return result;
}

}  // namespace shellnewton::cli
