#pragma once
// The bookkeeping every backend shares: evaluation counts, timings, the
// iteration history, the progress callback, and the summary at the end.

#include <chrono>
#include <exception>
#include <memory>
#include <string>
#include <vector>
#include <shellnewton/solver.h>

namespace shellnewton::detail {

class SparseCholesky;
class ShellPreconditioner;

class SolveMonitor {
 public:
  SolveMonitor(PathEnergy& energy, const SolverOptions& options, SolverSummary& summary);
  ~SolveMonitor();

  PathEnergy& path() { return energy_; }
  double tolerance() const { return summary_.gradient_tolerance; }

  // Evaluations, counted and timed (energy alone counts as line search).
  double energy(const Eigen::VectorXd& x);
  double gradient(const Eigen::VectorXd& x, Eigen::VectorXd& grad);
  double hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper, Eigen::VectorXd& grad);
  /// E at `trial`, or +∞ when the step from x to it turns a face normal of an
  /// interior shell by more than a right angle: a face flipping over, which
  /// no quadratic model of E foresees and from which a solve does not return
  /// (docs/folds.md, "Steps that flip a face"). The line searches and the
  /// trust region judge their trial points by it.
  double step_energy(const Eigen::VectorXd& x, const Eigen::VectorXd& trial);
  /// Whether the step from x to `trial` turns a face normal of an interior
  /// shell by more than a right angle (counted for the message).
  bool flips_a_face(const Eigen::VectorXd& x, const Eigen::VectorXd& trial);
  /// hessian() with PathEnergy::projected_hessian (counted as a Hessian).
  double projected_hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper, Eigen::VectorXd& grad);

  /// Times a block of linear algebra (factorisations, solves).
  template <class F>
  auto linear_algebra(F&& work) {
    const auto start = Clock::now();
    struct Add {
      double& total;
      Clock::time_point start;
      ~Add() { total += seconds_since(start); }
    } add{summary_.timings.factorization, start};
    return work();
  }
  void count_linear_solve() { ++summary_.linear_solves; }
  void count_factorization() { ++summary_.factorizations; }
  /// The summary, for the counts only some backends have (krylov_iterations, …).
  SolverSummary& summary() { return summary_; }
  const SolverOptions& options() const { return options_; }
  /// The Cholesky factor of the whole path Hessian over the free unknowns,
  /// for the backends that factorise it (newton, kinsol direct) and for the
  /// end-point check: one symbolic analysis per solve, not one each (on the
  /// finger the analysis is a quarter of the check's time).
  SparseCholesky& path_cholesky();
  void release_path_cholesky();
  /// What newton-cg leaves the end-point check (second_order_check.h): its
  /// Hessian's storage, to be assembled anew in place, and its
  /// preconditioner at the last iterate, for the estimate (any positive
  /// definite M serves there; this one saves the shell blocks'
  /// factorisations). `exact_at`, if given, is the point where `hessian`
  /// holds the exact Hessian, which the check then need not assemble. Both
  /// hand over by swapping (Eigen's sparse matrices copy on moving); take_
  /// wants an empty `hessian` and leaves it empty and `preconditioner` null
  /// where nothing was left; it returns whether `hessian` is the exact
  /// Hessian at x.
  void leave_for_the_check(Eigen::SparseMatrix<double>& hessian, std::unique_ptr<ShellPreconditioner> preconditioner,
                           const Eigen::VectorXd* exact_at = nullptr);
  bool take_left_for_the_check(Eigen::SparseMatrix<double>& hessian, std::unique_ptr<ShellPreconditioner>& preconditioner,
                               const Eigen::VectorXd& x);

  /// Records an iteration (0: the start) and calls the progress callback.
  /// Returns false when the callback asks to stop, and when the time limit
  /// or the stall rule (SolverOptions::max_time, stall_iterations) does:
  /// the backend then finishes as interrupted, and finish() puts the status
  /// and message of the cause in its place. After a saddle escape the
  /// backend's iterations follow on the escape's, whose record stands for the
  /// backend's start (iteration 0 is not recorded again).
  /// `x` is the iterate the record is about (SolverOptions::iterate_observer).
  bool record(int iteration, const Eigen::VectorXd& x, double path_energy, double gradient_norm, double step_length,
              double regularization = 0.0);
  /// Records a step along negative curvature from a saddle (its length
  /// `step_length`) to `x`; the backend's next run continues the numbering.
  bool record_saddle_escape(const Eigen::VectorXd& x, double path_energy, double gradient_norm, double step_length);

  /// Fills the summary's end state.
  void finish(Status status, std::string message, double path_energy, double gradient_norm);
  double seconds() const { return seconds_since(start_); }

 private:
  using Clock = std::chrono::steady_clock;
  // Counts a trial point that the fold barrier put outside the domain.
  void count_fold(const Eigen::VectorXd& x, double value);
  static double seconds_since(Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
  }
  PathEnergy& energy_;
  std::unique_ptr<SparseCholesky> path_cholesky_;
  Eigen::SparseMatrix<double> hessian_for_the_check_;
  std::unique_ptr<ShellPreconditioner> preconditioner_for_the_check_;
  Eigen::VectorXd hessian_for_the_check_exact_at_;  // empty: not known to be the exact Hessian anywhere
  const SolverOptions& options_;
  SolverSummary& summary_;
  Clock::time_point start_ = Clock::now();
  long fold_rejections_ = 0;
  long flip_rejections_ = 0;
  // The unnormalised face normals of the interior shells at flip_origin_,
  // the start of the steps flips_a_face judged last: a line search tries
  // several steps from one point.
  Eigen::VectorXd flip_origin_;
  std::vector<Eigen::Vector3d> origin_normals_;
  std::vector<Eigen::Vector3d> interior_face_normals(const Eigen::VectorXd& x) const;
  // Set by record() to stop the solve for a reason of the monitor's own.
  Status stop_status_ = Status::kInterrupted;
  std::string stop_message_;
  int iteration_offset_ = 0;     // iterations before the backend's current run
  bool restarted_ = false;       // the backend runs again after a saddle escape
  // The stall rule: the last iteration with progress, E and ‖∇E‖ then.
  int progress_iteration_ = 0;
  double best_energy_ = 0.0, best_gradient_norm_ = 0.0;
  bool should_stop(const IterationRecord& record);
};

/// RMS distance of a shell's vertices from their centroid: the length that
/// turns a rotation's angle into a displacement, so that a Hessian's
/// rotation modes have Rayleigh quotients of order ‖∇E‖ / r.
double rms_radius(const Vertices& shell);

/// β = 1e-8 · max |diag H|: the smallest shift that counts for a Hessian
/// (it lifts a semidefinite Hessian's null space off zero, e.g. the shells'
/// translations in a projected one).
double negligible_shift(const Eigen::SparseMatrix<double>& hessian);

/// 1e-12 · max |diag H|: the smallest eigenvalue an exact Hessian resolves,
/// 10⁴ times the round-off ε max |H| of its entries. Not β: with stiff
/// bending max |diag H| is the bending stiffness of the finest edges, and
/// β (5 on the finger at η = 100) exceeds the soft membrane modes'
/// eigenvalues, so that H + βI damps them and passes for positive definite
/// where H is not (docs/stability.md, "The shift floor: newton at η = 100").
double resolved_eigenvalue(const Eigen::SparseMatrix<double>& hessian);

/// A number in a solver's message: scientific notation, 4 significant digits.
std::string format(double value);

/// Keeps exceptions out of a solver library that calls our callbacks (Ipopt
/// swallows them, KINSOL's C frames must not see them): run() returns
/// `on_exception` instead and keeps the first exception, which rethrow()
/// passes to the caller once the library has returned.
class ExceptionTrap {
 public:
  template <class F, class R>
  R run(F&& work, R on_exception) {
    try {
      return work();
    } catch (...) {
      if (!caught_) caught_ = std::current_exception();
      return on_exception;
    }
  }
  void rethrow() const {
    if (caught_) std::rethrow_exception(caught_);
  }

 private:
  std::exception_ptr caught_;
};

/// CHOLMOD and MUMPS call the BLAS that libblas.so.3 selects. When it is
/// OpenBLAS, whose thread pool does not follow OpenMP, gives it `threads`
/// threads (0: leaves it alone); with any other BLAS (found by dlsym, no
/// link-time dependency) it does nothing.
void set_blas_threads(int threads);

/// One OpenBLAS thread while alive (process-wide; the previous count after),
/// for BLAS called from OpenMP threads or on small dense blocks, where
/// OpenBLAS's pool costs more than it gives: newton-cg on the finger (its
/// shell blocks by CHOLMOD) took 16 s with 2 OpenBLAS threads, 25 s with the
/// blocks one after another on 2 OpenBLAS threads, 4 s with 1. No-op for
/// other BLAS.
class SerialBlas {
 public:
  SerialBlas();
  ~SerialBlas();
  SerialBlas(const SerialBlas&) = delete;
  SerialBlas& operator=(const SerialBlas&) = delete;

 private:
  int previous_ = 0;  // 0: nothing to restore
};

// The backends. Each minimises E from x, reporting through the monitor.
void minimize_newton(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);
void minimize_ipopt(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);
/// Empty if Ipopt accepts options.ipopt_options (names and values), else why not.
std::string ipopt_options_error(const SolverOptions& options);
void minimize_newton_cg(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);
void minimize_kinsol(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);
void minimize_dfp(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);
void minimize_lbfgs(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x);

}  // namespace shellnewton::detail
