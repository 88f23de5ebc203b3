#pragma once
/// @file
/// Minimising the path energy: options and summary shared by every backend,
/// and the entry point solve(). Adding a backend is one file under
/// src/solvers/ and one line in the backend table (src/solvers/solve.cpp).

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <shellnewton/path_energy.h>
#include <string>
#include <utility>
#include <vector>

namespace shellnewton {

enum class Backend { kNewton, kNewtonCG, kKinsol, kIpopt, kDfp, kLbfgs };

/// How the kinsol backend solves each Newton system.
enum class KinsolLinearSolver {
  kDirect,  ///< sparse direct factorisation of the exact Hessian
  kKrylov,  ///< Newton–Krylov: Hessian–vector products with a preconditioner
};
/// "direct", "krylov".
std::string to_string(KinsolLinearSolver solver);
/// The inverse of to_string; throws InputError for an unknown name.
KinsolLinearSolver kinsol_linear_solver_from_string(const std::string& name);

/// Which Hessian the kinsol backend takes as the Jacobian of ∇E.
enum class KinsolJacobian {
  kPhased,  ///< its semidefinite projection far from the root, the exact Hessian near it (seeks minima)
  kExact,   ///< the exact Hessian throughout: Newton's method on ∇E = 0 (lands on saddles too)
};
/// "phased", "exact".
std::string to_string(KinsolJacobian jacobian);
/// The inverse of to_string; throws InputError for an unknown name.
KinsolJacobian kinsol_jacobian_from_string(const std::string& name);

/// How the end point's second-order check decides that H is positive definite
/// (src/solvers/second_order_check.h, docs/stability.md, "The check at scale").
enum class SecondOrderMethod {
  kAutomatic,  ///< the inertia where its factor fits (memory, 32-bit indices), else the estimate
  kInertia,    ///< a Cholesky factorisation of the whole path's H + δI: exact, the factor of a direct solver
  kEstimate,   ///< Lanczos preconditioned by the shell blocks' factors: no factor of the whole path, an estimate
};
/// "auto", "inertia", "estimate".
std::string to_string(SecondOrderMethod method);
/// The inverse of to_string; throws InputError for an unknown name.
SecondOrderMethod second_order_method_from_string(const std::string& name);

/// "newton", "newton-cg", "kinsol", "ipopt", "dfp", "lbfgs".
std::string to_string(Backend backend);
/// The inverse of to_string; throws InputError for an unknown name.
Backend backend_from_string(const std::string& name);
/// dfp and lbfgs: the backends that use gradients only, no Hessian.
bool gradient_only(Backend backend);

/// How a solve ended. The unknowns hold the best iterate found (the
/// minimiser when `kConverged`); a solve that fails before its first step
/// throws instead and leaves them unchanged.
enum class Status {
  kConverged,         ///< ‖∇E‖ <= the gradient tolerance at a verified minimum (second-order check)
  kMaxIterations,     ///< the iteration limit was reached first
  kLineSearchFailed,  ///< no step decreased E (e.g. at the round-off floor of ‖∇E‖)
  kSaddle,            ///< a stationary point that is not a minimum
  kInterrupted,       ///< the progress callback (or SIGINT in the CLI) asked to stop
  kError,             ///< the backend failed (its message says how)
  kStalled,           ///< neither E (beyond its round-off) nor ‖∇E‖ decreased for SolverOptions::stall_iterations
  kTimeLimit,         ///< SolverOptions::max_time ran out
  kStationary,        ///< ‖∇E‖ <= the tolerance, not checked for a minimum (the check is off, or its factor does not fit)
};
/// "converged", "max_iterations", "line_search_failed", "saddle", "interrupted", "error", "stalled",
/// "time_limit", "stationary".
std::string to_string(Status status);

/// One iteration as reported by every backend.
struct IterationRecord {
  int iteration = 0;         ///< 0 is the start
  double path_energy = 0.0;  ///< E after the iteration
  double gradient_norm = 0.0;
  double step_length = 0.0;  ///< line-search step (or trust-region radius) taken; 0 at the start
  double seconds = 0.0;      ///< wall time since the solve started
  double regularization = 0.0;  ///< shift added to the Hessian (newton: τ; ipopt: β or its inertia correction; kinsol: the Levenberg σ), else 0
  long energy_evaluations = 0;    ///< cumulative, as in the summary, after the iteration
  long gradient_evaluations = 0;  ///< cumulative, as in the summary, after the iteration
  /// A step from a saddle along negative curvature (step_length: its length
  /// in the 2-norm), after which the backend starts again.
  bool saddle_escape = false;
};

struct SolverOptions {
  Backend backend = Backend::kNewton;
  /// Stop when the 2-norm of ∇E over the free unknowns is <= this. A negative
  /// value selects the paper's criterion ‖∇E‖² < 1e-8·K·n, i.e. 1e-4·sqrt(K·n)
  /// (n vertices per shell).
  double gradient_tolerance = -1.0;
  int max_iterations = 200;
  int threads = 0;  ///< 0: OpenMP's default
  /// At most this many threads: far more makes OpenMP fail to start them (a crash).
  static constexpr int kMaxThreads = 1024;
  /// The fold barrier δ of the solve (PathEnergy::set_fold_barrier; 0 <= δ < 2):
  /// no iterate has an edge with |n + n'| < δ. The default and why: docs/folds.md.
  double fold_barrier = 1e-3;

  // Backend-specific options (ignored by the other backends).
  KinsolLinearSolver kinsol_linear_solver = KinsolLinearSolver::kDirect;  ///< kinsol
  KinsolJacobian kinsol_jacobian = KinsolJacobian::kPhased;              ///< kinsol
  /// ipopt: (name, value) pairs set after shellnewton's own Ipopt options;
  /// the value is taken as an integer, a number or a string, as Ipopt's
  /// option type for the name says.
  std::vector<std::pair<std::string, std::string>> ipopt_options;
  /// dfp, lbfgs: correction pairs kept (the memory m); 0: the backend's default.
  int memory = 0;
  /// dfp: keep the dense inverse-Hessian approximation (small problems only).
  bool dense_inverse = false;
  /// dfp, lbfgs: start the approximation from H₀ = γ M⁻¹, M newton-cg's
  /// preconditioner (the shell blocks of the projected Hessian, coupled in
  /// time), rebuilt at the iterate every this many iterations; 0: H₀ = γ I,
  /// the paper's method (docs/backends.md, "dfp and lbfgs with a preconditioner").
  int precondition_every = 0;
  /// dfp, lbfgs: strong Wolfe constants of the line search, 0 < c1 < c2 < 1.
  double wolfe_c1 = 1e-4;
  double wolfe_c2 = 0.9;
  /// Called after every iteration (and at the start); returning false stops
  /// the solve with status kInterrupted. An exception it throws ends the
  /// solve and reaches the caller of solve(), with every backend.
  std::function<bool(const IterationRecord&)> progress;
  /// Called after every iteration (and at the start), before `progress`,
  /// with the record and the iterate x it is about (the unknowns of E;
  /// PathEnergy::shells gives the shells): for benchmarks that measure the
  /// distance to a reference minimiser along a run. Not called for the
  /// two-step problems of temporal refinement (refine_in_time).
  std::function<void(const IterationRecord&, const Eigen::VectorXd& x)> iterate_observer;

  /// newton: the start is a path solved on this mesh (--init, or a cascade
  /// level after temporal refinement), so the first factorisation is of the
  /// exact Hessian, which preconditions CG on the first (projected) step's
  /// system and serves the exact systems after it (docs/backends.md, "newton").
  bool warm_start = false;

  // Every backend (src/solvers/second_order_check.h, saddle_escape.h, monitor.h).
  /// At a stationary end point (‖∇E‖ <= tolerance) verify from the exact
  /// Hessian that it is a minimum (else kSaddle); false skips it (huge
  /// problems) and such an end point is kStationary.
  bool second_order_check = true;
  /// By its inertia or by an estimate of its lowest eigenvalue.
  SecondOrderMethod second_order_method = SecondOrderMethod::kAutomatic;
  /// Bytes that a Cholesky factor of the whole path's Hessian may take
  /// (newton's, and the second-order check's); 0: this machine's physical
  /// memory. newton refuses a larger factor with an InputError before
  /// factorising; the check is then skipped and the end point is kStationary.
  double factor_memory_limit = 0.0;
  /// At a saddle: at most this many steps along negative curvature, each
  /// followed by the backend again (0: report the saddle).
  int max_saddle_escapes = 3;
  /// Stop (kTimeLimit) after an iteration that ends past this many seconds; 0: no limit.
  double max_time = 0.0;
  /// Stop (kStalled) when E has not decreased beyond its round-off and ‖∇E‖
  /// not below half its smallest value for this many iterations; 0: never.
  int stall_iterations = 100;

  /// Empty when valid, else the first invalid option in one line.
  std::string validate() const;
};

/// Wall time spent in each part of a solve.
struct Timings {
  double assembly = 0.0;       ///< gradient and Hessian evaluations
  double factorization = 0.0;  ///< linear algebra: factorisations and solves
  double line_search = 0.0;    ///< energy evaluations of the line search
  double total = 0.0;
  double second_order_check = 0.0;  ///< the end-point checks (a Hessian and factorisations each; not in the counts or the parts above, in total)
};

struct SolverSummary {
  Backend backend = Backend::kNewton;
  Status status = Status::kError;
  std::string message = "solve() was not called";
  int iterations = 0;
  long energy_evaluations = 0;
  long gradient_evaluations = 0;
  long hessian_evaluations = 0;
  long linear_solves = 0;
  long factorizations = 0;  ///< numeric factorisations, failed ones (indefinite) included
  long krylov_iterations = 0;     ///< newton (CG on a reused factorisation), newton-cg, kinsol (krylov): inner CG/Krylov iterations
  long inertia_corrections = 0;   ///< ipopt: Hessian regularisations for wrong inertia
  long skipped_updates = 0;       ///< dfp, lbfgs: quasi-Newton updates skipped (yᵀs <= 0)
  long barrier_steps = 0;         ///< dfp, lbfgs: steps that met only the sufficient decrease, E = +∞ (a fold, a flip, a collapse) just beyond
  double path_energy = std::numeric_limits<double>::quiet_NaN();
  double gradient_norm = std::numeric_limits<double>::quiet_NaN();
  double initial_gradient_norm = std::numeric_limits<double>::quiet_NaN();
  double gradient_tolerance = std::numeric_limits<double>::quiet_NaN();
  bool paper_criterion_met = false;  ///< ‖∇E‖² < 1e-8·K·n at the end
  Timings timings;
  std::vector<IterationRecord> history;
  // The second-order check of the end point (second_order_check.h).
  bool second_order_checked = false;  ///< the end point was checked
  bool second_order_estimated = false;  ///< by the estimate (SecondOrderMethod::kEstimate), not by its inertia
  int negative_eigenvalues = -1;      ///< its index over the free unknowns less the rigid modes (0: a minimum; -1: unknown)
  double lowest_eigenvalue = std::numeric_limits<double>::quiet_NaN();  ///< at a saddle: the most negative eigenvalue (Lanczos)
  int rigid_modes = 0;                ///< rigid modes the fixed vertices leave, over all interior shells
  int saddle_escapes = 0;             ///< steps taken along negative curvature

  bool converged() const { return status == Status::kConverged; }
};

/// The paper's stopping threshold on ‖∇E‖: 1e-4·sqrt(K·n).
double paper_gradient_tolerance(const PathEnergy& energy);

/// Minimises E over the unknowns `x`, starting from `x` (options.threads, when
/// set, becomes the energy's thread count). Throws InputError
/// for invalid options or a start with E = +∞, InternalError when a
/// factorisation library fails, and passes on the progress callback's
/// exceptions; every other outcome is a status in the summary (see Status
/// for what `x` then holds).
SolverSummary solve(PathEnergy& energy, const SolverOptions& options, Eigen::VectorXd& x);

/// Process-wide, for programs that run large solves (the command-line tool
/// and the benchmarks call it first): glibc's malloc keeps freed memory for
/// reuse instead of returning large blocks to the system. MUMPS allocates and
/// frees its factor workspace at every factorisation, and with glibc's
/// defaults those pages are mapped and faulted in afresh each time (ipopt on
/// the finger: 865 000 page faults, 166 000 with this). The process keeps its
/// peak memory until it exits. No-op with other C libraries.
void retain_freed_memory();

}  // namespace shellnewton
