#include <climits>
#include <cmath>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>

#include "solvers/monitor.h"
#include "solvers/saddle_escape.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace shellnewton {
namespace {

struct BackendEntry {
  Backend backend;
  const char* name;
  void (*minimize)(detail::SolveMonitor&, const SolverOptions&, Eigen::VectorXd&);  // null: not built yet
};

constexpr BackendEntry kBackends[] = {
    {Backend::kNewton, "newton", detail::minimize_newton},
    {Backend::kNewtonCG, "newton-cg", detail::minimize_newton_cg},
    {Backend::kKinsol, "kinsol", detail::minimize_kinsol},
    {Backend::kIpopt, "ipopt", detail::minimize_ipopt},
    {Backend::kDfp, "dfp", detail::minimize_dfp},
    {Backend::kLbfgs, "lbfgs", detail::minimize_lbfgs},
};

const BackendEntry& entry(Backend backend) {
  for (const auto& e : kBackends)
    if (e.backend == backend) return e;
  throw InternalError("unknown backend");
}

}  // namespace

std::string to_string(Backend backend) { return entry(backend).name; }

Backend backend_from_string(const std::string& name) {
  std::string known;
  for (const auto& e : kBackends) {
    if (name == e.name) return e.backend;
    known += (known.empty() ? "" : ", ") + std::string(e.name);
  }
  throw InputError("unknown backend '" + name + "' (known: " + known + ")");
}

bool gradient_only(Backend backend) { return backend == Backend::kDfp || backend == Backend::kLbfgs; }

std::string to_string(KinsolLinearSolver solver) {
  return solver == KinsolLinearSolver::kDirect ? "direct" : "krylov";
}

KinsolLinearSolver kinsol_linear_solver_from_string(const std::string& name) {
  for (auto solver : {KinsolLinearSolver::kDirect, KinsolLinearSolver::kKrylov})
    if (name == to_string(solver)) return solver;
  throw InputError("unknown kinsol linear solver '" + name + "' (known: direct, krylov)");
}

std::string to_string(KinsolJacobian jacobian) { return jacobian == KinsolJacobian::kPhased ? "phased" : "exact"; }

KinsolJacobian kinsol_jacobian_from_string(const std::string& name) {
  for (auto jacobian : {KinsolJacobian::kPhased, KinsolJacobian::kExact})
    if (name == to_string(jacobian)) return jacobian;
  throw InputError("unknown kinsol jacobian '" + name + "' (known: phased, exact)");
}

std::string to_string(SecondOrderMethod method) {
  switch (method) {
    case SecondOrderMethod::kAutomatic: return "auto";
    case SecondOrderMethod::kInertia: return "inertia";
    case SecondOrderMethod::kEstimate: return "estimate";
  }
  return "?";
}

SecondOrderMethod second_order_method_from_string(const std::string& name) {
  for (auto method : {SecondOrderMethod::kAutomatic, SecondOrderMethod::kInertia, SecondOrderMethod::kEstimate})
    if (name == to_string(method)) return method;
  throw InputError("unknown second-order method '" + name + "' (known: auto, inertia, estimate)");
}

std::string to_string(Status status) {
  switch (status) {
    case Status::kConverged: return "converged";
    case Status::kMaxIterations: return "max_iterations";
    case Status::kLineSearchFailed: return "line_search_failed";
    case Status::kSaddle: return "saddle";
    case Status::kInterrupted: return "interrupted";
    case Status::kError: return "error";
    case Status::kStalled: return "stalled";
    case Status::kTimeLimit: return "time_limit";
    case Status::kStationary: return "stationary";
  }
  return "error";
}

std::string SolverOptions::validate() const {
  if (std::isnan(gradient_tolerance)) return "invalid gradient tolerance: NaN";
  if (max_iterations < 0) return "invalid max iterations " + std::to_string(max_iterations) + ": must be >= 0";
  if (threads < 0) return "invalid threads " + std::to_string(threads) + ": must be >= 1 (or 0 for the default)";
  if (threads > kMaxThreads)
    return "invalid threads " + std::to_string(threads) + ": must be at most " + std::to_string(kMaxThreads);
  if (!(fold_barrier >= 0 && fold_barrier < 2))
    return "invalid fold barrier " + std::to_string(fold_barrier) + ": must be in [0, 2)";
  if (!(max_time >= 0) || std::isinf(max_time))
    return "invalid max time " + std::to_string(max_time) + ": must be finite and >= 0 (0: no limit)";
  if (max_saddle_escapes < 0) return "invalid max saddle escapes " + std::to_string(max_saddle_escapes) + ": must be >= 0";
  if (stall_iterations < 0) return "invalid stall iterations " + std::to_string(stall_iterations) + ": must be >= 0";
  if (memory < 0) return "invalid memory " + std::to_string(memory) + ": must be >= 1 (or 0 for the default)";
  if (precondition_every < 0)
    return "invalid precondition-every " + std::to_string(precondition_every) + ": must be >= 0 (0: no preconditioner)";
  if (precondition_every > 0 && dense_inverse && backend == Backend::kDfp)
    return "precondition-every: the dense inverse of dfp takes no preconditioner";
  if (!(wolfe_c1 > 0 && wolfe_c1 < wolfe_c2 && wolfe_c2 < 1))
    return "invalid strong Wolfe constants c1 = " + std::to_string(wolfe_c1) + ", c2 = " + std::to_string(wolfe_c2) +
           ": need 0 < c1 < c2 < 1";
  for (const auto& [name, value] : ipopt_options)
    if (name.empty() || value.empty()) return "invalid ipopt option '" + name + "=" + value + "': expected name=value";
  if (backend == Backend::kIpopt)
    if (std::string why = detail::ipopt_options_error(*this); !why.empty()) return why;
  if (!entry(backend).minimize) return "the " + to_string(backend) + " backend is not available in this build";
  return {};
}

double paper_gradient_tolerance(const PathEnergy& energy) {
  return 1e-4 * std::sqrt(static_cast<double>(energy.steps()) * energy.num_vertices());
}

SolverSummary solve(PathEnergy& energy, const SolverOptions& options, Eigen::VectorXd& x) {
  if (const std::string why = options.validate(); !why.empty()) throw InputError(why);
  if (x.size() != energy.num_unknowns())
    throw InputError("solve: the start has " + std::to_string(x.size()) + " unknowns, the problem " +
                     std::to_string(energy.num_unknowns()));
  SolverSummary summary;
  summary.backend = options.backend;
  if (options.threads > 0) energy.set_threads(options.threads);
  detail::SolveMonitor monitor(energy, options, summary);
  // The barrier holds for this solve only: the caller's energy is left as it was.
  struct RestoreFoldBarrier {
    PathEnergy& energy;
    double previous;
    ~RestoreFoldBarrier() { energy.set_fold_barrier(previous); }
  } restore{energy, energy.fold_barrier()};
  energy.set_fold_barrier(options.fold_barrier);
  detail::minimize_checked(monitor, entry(options.backend).minimize, options, x);
  return summary;
}

void retain_freed_memory() {
#ifdef __GLIBC__
  mallopt(M_MMAP_MAX, 0);              // every block from the heap, where freed ones are reused
  mallopt(M_TRIM_THRESHOLD, INT_MAX);  // and the heap is not trimmed back
#endif
}

}  // namespace shellnewton
