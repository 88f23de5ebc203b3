// SUNDIALS KINSOL on ∇E = 0: Newton's method for the stationary points of E
// with KINSOL's line search on ½‖∇E‖². The Jacobian
// (SolverOptions::kinsol_jacobian): phased, the Hessian's semidefinite
// projection far from the root and the exact Hessian near it (the rule newton
// and newton-cg share, hessian_phase.h), so that the iterates head for a
// minimum; or exact throughout, the plain root finder that lands on saddles
// too. Linear solvers (SolverOptions::kinsol_linear_solver): direct, a custom
// SUNLinearSolver (CHOLMOD LLᵀ, MUMPS LDLᵀ when the exact Hessian is
// indefinite), or krylov, SPGMR on Hessian products preconditioned by CHOLMOD.
// A Levenberg shift ∝ ‖∇E‖ lifts the rigid motions; shellnewton's test of ‖∇E‖
// stops the solve; the shared second-order check tells a minimum from a
// saddle (second_order_check.h).
// The design and the measurements behind it: docs/backends.md, "kinsol".

#include <kinsol/kinsol.h>
#include <kinsol/kinsol_ls.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_spgmr.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <exception>
#include <memory>
#include <shellnewton/errors.h>
#include <string>
#include <utility>

#include "linalg/sparse_cholesky.h"
#include "linalg/sparse_ldlt.h"
#include "solvers/hessian_phase.h"
#include "solvers/monitor.h"
#include "solvers/rigid_modes.h"

namespace shellnewton::detail {
namespace {

constexpr int kKrylovDimension = 50;  // SPGMR's maxl (no restarts)
constexpr int kRefreshAfter = 10;     // Krylov iterations of a solve beyond which the preconditioner is refactorised
constexpr double kRigidShiftFactor = 0.1;  // c in σ = c ‖∇E‖ / r (docs/backends.md)
constexpr int kMaxShiftIncreases = 40;
constexpr double kMaxStepRms = 1.0;  // the longest Newton step: RMS vertex motion / r (docs/backends.md)
constexpr double kEnergyRoundOff = 1e-13;  // relative: rises of E below this are round-off

Eigen::Map<Eigen::VectorXd> view(N_Vector v) { return {N_VGetArrayPointer(v), N_VGetLength(v)}; }

// Owners of the SUNDIALS objects.
struct ContextDeleter {
  void operator()(SUNContext c) const { SUNContext_Free(&c); }
};
struct VectorDeleter {
  void operator()(N_Vector v) const { N_VDestroy(v); }
};
struct MatrixDeleter {
  void operator()(SUNMatrix m) const { SUNMatDestroy(m); }
};
struct SolverDeleter {
  void operator()(SUNLinearSolver s) const { SUNLinSolFree(s); }
};
struct KinsolDeleter {
  void operator()(void* memory) const { KINFree(&memory); }
};
using Context = std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter>;
using Vector = std::unique_ptr<std::remove_pointer_t<N_Vector>, VectorDeleter>;
using Matrix = std::unique_ptr<std::remove_pointer_t<SUNMatrix>, MatrixDeleter>;
using LinearSolver = std::unique_ptr<std::remove_pointer_t<SUNLinearSolver>, SolverDeleter>;
using Kinsol = std::unique_ptr<void, KinsolDeleter>;

// Factorises H + τI for the first τ of start, 4·start, 16·start, … (start >=
// floor) that is positive definite; returns that τ, or −1 if none was found.
double factorize_positive_definite(SolveMonitor& monitor, SparseCholesky& cholesky,
                                   const Eigen::SparseMatrix<double>& hessian, double start, double floor) {
  return monitor.linear_algebra([&] {
    double shift = start;
    for (int attempt = 0; attempt < kMaxShiftIncreases; ++attempt) {
      monitor.count_factorization();
      if (cholesky.factorize(hessian, shift)) return shift;
      shift = std::max(4.0 * shift, floor);
    }
    return -1.0;
  });
}


class KinsolMinimizer {
 public:
  KinsolMinimizer(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x)
      : monitor_(monitor), options_(options), x_(x), krylov_(options.kinsol_linear_solver == KinsolLinearSolver::kKrylov),
        cholesky_(monitor.path_cholesky()) {
    const PathEnergy& path = monitor.path();
    if (has_rigid_modes(path, x)) rigid_radius_ = rms_radius(path.shells(x).front());
    if (options.kinsol_jacobian == KinsolJacobian::kExact) use_exact_jacobian();
  }

  void run();

 private:
  enum class Stop { kNone, kConverged, kInterrupted, kError };

  // KINSOL's callbacks.
  static int residual(N_Vector u, N_Vector f, void* self);
  static int jacobian(N_Vector u, N_Vector, SUNMatrix, void* self, N_Vector, N_Vector);
  static int preconditioner_setup(N_Vector u, N_Vector, N_Vector, N_Vector, void* self);
  int setup_preconditioner(const Eigen::VectorXd& u);
  static int preconditioner_solve(N_Vector, N_Vector, N_Vector, N_Vector, N_Vector v, void* self);
  static int hessian_times(N_Vector v, N_Vector Hv, N_Vector, booleantype*, void* self);
  static void error_handler(int, const char*, const char*, char* message, void* self);
  // Our SUNLinearSolver: the direct factorisations, or a decorator around
  // SPGMR. Counts and times factorisations, solves and Krylov iterations,
  // and keeps the Newton direction.
  static SUNLinearSolver_Type inner_type(SUNLinearSolver s);
  static int inner_initialize(SUNLinearSolver s);
  static int inner_setup(SUNLinearSolver s, SUNMatrix A);
  static int inner_solve(SUNLinearSolver s, SUNMatrix A, N_Vector x, N_Vector b, realtype tol);
  static int inner_set_atimes(SUNLinearSolver s, void* data, SUNATimesFn atimes);
  static int inner_set_preconditioner(SUNLinearSolver s, void* data, SUNPSetupFn setup, SUNPSolveFn solve);
  static int inner_set_scaling(SUNLinearSolver s, N_Vector s1, N_Vector s2);
  static int inner_iterations(SUNLinearSolver s);
  static realtype inner_residual_norm(SUNLinearSolver s);
  static sunindextype inner_last_flag(SUNLinearSolver s);
  static int free_solver(SUNLinearSolver s);
  LinearSolver make_linear_solver(SUNContext context);
  int factorize_jacobian();
  // Runs a callback body; an exception (from a factorisation, a solve, an
  // assembly or the progress callback) must not cross KINSOL's C frames: it
  // stops KINSOL and is rethrown to the caller once KINSol has returned, as
  // the other backends let it propagate.
  template <class F>
  int guarded(F&& work);

  bool start_iteration(const Eigen::VectorXd& u);
  void use_exact_jacobian() {
    exact_jacobian_ = true;
    phase_.stop_projecting();
  }
  void assemble(const Eigen::VectorXd& u);
  // Whether an exact J that is not positive definite may be replaced by the
  // projected one (the phased Jacobian before its projected phase stalled).
  bool may_fall_back() const { return !exact_jacobian_ && phase_.exact() && phase_.falls_back(); }
  void fall_back_to_projected();
  void record(const Eigen::VectorXd& u);
  void accept(const Eigen::VectorXd& u, double energy, const Eigen::VectorXd& grad);
  double rigid_shift(double gradient_norm) const {
    return rigid_radius_ > 0 ? kRigidShiftFactor * gradient_norm / rigid_radius_ : 0.0;
  }
  void record_last_iterate();
  void finish_at_the_end(int flag);
  void finish_stationary();
  std::string descent_report() const;
  std::string jacobian_report() const;

  SolveMonitor& monitor_;
  const SolverOptions& options_;
  Eigen::VectorXd& x_;
  const bool krylov_;
  double rigid_radius_ = 0.0;  // > 0 when the rigid motions are free

  // The last accepted iterate and the Newton direction from it.
  Eigen::VectorXd iterate_, direction_;
  double energy_ = 0.0, gradient_norm_ = 0.0;
  int iteration_ = 0, energy_rises_ = 0;
  long setups_ = 0;
  Stop stop_ = Stop::kNone;
  std::string restart_;  // why KINSOL was started again, for the message
  std::string error_;  // the reason of Stop::kError, or KINSOL's last message
  ExceptionTrap trap_;  // the first exception a callback threw (see guarded)

  // The last residual evaluation (KINSOL evaluates trial points only).
  Eigen::VectorXd evaluated_x_, evaluated_grad_;
  double evaluated_energy_ = 0.0;
  bool collapsed_ = false;  // the last evaluation had E = +∞

  // The linearisation at the current iterate: the phase's Hessian.
  HessianPhase phase_;
  Eigen::SparseMatrix<double> hessian_;
  double shift_ = 0.0;  // σ

  SparseCholesky preconditioner_;
  bool preconditioner_analysed_ = false, preconditioner_ready_ = false;
  bool preconditioner_exact_ = false;  // of the exact Hessian (else of the projected one)
  int last_krylov_iterations_ = 0;

  // direct: the factorisation of J = H + σI.
  SparseCholesky& cholesky_;  // the monitor's path factor
  SparseLdlt ldlt_;
  bool ldlt_analysed_ = false, positive_definite_ = false;
  // J's inertia over the Newton systems, for the message.
  int direct_systems_ = 0, indefinite_systems_ = 0, most_negative_pivots_ = 0;
  int projected_systems_ = 0, shifted_systems_ = 0;  // phased: Newton systems with the projected / a shifted J
  bool exact_jacobian_ = false;  // J = H + σI, indefinite or not (KinsolJacobian::kExact, or after a restart)
  double ladder_shift_ = 0.0;    // phased: the last τ of the shift ladder

  SUNLinearSolver inner_ = nullptr;  // krylov: SPGMR
};

// ---------------------------------------------------------------------------
// Callbacks

int KinsolMinimizer::residual(N_Vector u, N_Vector f, void* self) {
  auto& m = *static_cast<KinsolMinimizer*>(self);
  return m.guarded([&] {
    m.evaluated_x_ = view(u);
    m.evaluated_energy_ = m.monitor_.gradient(m.evaluated_x_, m.evaluated_grad_);
    m.collapsed_ = !std::isfinite(m.evaluated_energy_);
    if (m.collapsed_) return 1;  // recoverable: KINSOL shortens the step
    view(f) = m.evaluated_grad_;
    return 0;
  });
}

// Where KINSOL starts a nonlinear iteration at u: assemble the Jacobian,
// record the iterate reached (all but the first setup of a KINSol call), and
// decide whether to go on. Returns false to stop KINSOL.
bool KinsolMinimizer::start_iteration(const Eigen::VectorXd& u) {
  if (setups_++ > 0) record(u);
  if (stop_ != Stop::kNone) return false;
  assemble(u);
  return true;
}

// The phase's Jacobian at u (docs/backends.md, "kinsol"): the exact Hessian,
// or its semidefinite projection lifted off its null space.
void KinsolMinimizer::assemble(const Eigen::VectorXd& u) {
  Eigen::VectorXd grad;
  if (phase_.exact()) {
    monitor_.hessian(u, hessian_, grad);
    shift_ = rigid_shift(grad.norm());
  } else {
    monitor_.projected_hessian(u, hessian_, grad);
    shift_ = std::max(rigid_shift(grad.norm()), negligible_shift(hessian_));
  }
}

// The exact Hessian at the iterate is not positive definite (HessianPhase):
// the projected one is this iteration's Jacobian.
void KinsolMinimizer::fall_back_to_projected() {
  phase_.indefinite(gradient_norm_);
  assemble(iterate_);
}

void KinsolMinimizer::accept(const Eigen::VectorXd& u, double energy, const Eigen::VectorXd& grad) {
  // The line-search step t of u = iterate + t · direction (t also absorbs
  // KINSOL's halvings and step-length cap). The iterates resolve t only to
  // about ε‖u‖/‖direction‖: a full step within that of 1 is reported as 1.
  const double length = std::max(direction_.norm(), 1e-300);
  double step = (u - iterate_).dot(direction_) / (length * length);
  if (std::abs(step - 1.0) <= 4 * DBL_EPSILON * u.norm() / length) step = 1.0;
  iterate_ = u;
  energy_rises_ += energy > energy_ + kEnergyRoundOff * std::abs(energy_);
  energy_ = energy;
  gradient_norm_ = grad.norm();
  if (!monitor_.record(++iteration_, iterate_, energy_, gradient_norm_, step, shift_))
    stop_ = Stop::kInterrupted;
  else if (gradient_norm_ <= monitor_.tolerance())
    stop_ = Stop::kConverged;
  phase_.after_step(step == 1.0, gradient_norm_);
}

int KinsolMinimizer::jacobian(N_Vector u, N_Vector, SUNMatrix, void* self, N_Vector, N_Vector) {
  auto& m = *static_cast<KinsolMinimizer*>(self);
  // J is a placeholder: our linear solver factorises the Hessian itself.
  return m.guarded([&] { return m.start_iteration(view(u)) ? 0 : -1; });
}

int KinsolMinimizer::preconditioner_setup(N_Vector u, N_Vector, N_Vector, N_Vector, void* self) {
  auto& m = *static_cast<KinsolMinimizer*>(self);
  return m.guarded([&] { return m.setup_preconditioner(view(u)); });
}

// Assembles H at u (a new iterate) and refreshes the preconditioner's
// factorisation when CG needed more than kRefreshAfter iterations with it.
int KinsolMinimizer::setup_preconditioner(const Eigen::VectorXd& u) {
  if (!start_iteration(u)) return -1;
  const bool phase_turned = preconditioner_exact_ != phase_.exact();
  if (preconditioner_ready_ && !phase_turned && last_krylov_iterations_ <= kRefreshAfter) {
    projected_systems_ += !phase_.exact();
    return 0;
  }
  if (!preconditioner_analysed_) monitor_.linear_algebra([&] { preconditioner_.analyze(hessian_); });
  preconditioner_analysed_ = true;
  // The ladder starts from σ at every refresh (~4 factorisations a refresh
  // on the finger: 211 for 56 iterations). Starting it a quarter below the
  // last shift that worked, as newton does, stalled the end on the finger
  // (|grad E| ~3e-4 with steps ~0.01 for 50 iterations): the preconditioner
  // stays shifted where H is already positive definite.
  double shift = factorize_positive_definite(monitor_, preconditioner_, hessian_, shift_, negligible_shift(hessian_));
  if (shift > shift_ && may_fall_back()) {
    fall_back_to_projected();  // H + σI needed a shift
    shift = factorize_positive_definite(monitor_, preconditioner_, hessian_, shift_, negligible_shift(hessian_));
  }
  preconditioner_exact_ = phase_.exact();
  projected_systems_ += !phase_.exact();
  preconditioner_ready_ = shift >= 0;
  if (!preconditioner_ready_) {
    stop_ = Stop::kError;
    error_ = "the preconditioner H + tau I could not be made positive definite";
    return -1;
  }
  return 0;
}

int KinsolMinimizer::preconditioner_solve(N_Vector, N_Vector, N_Vector, N_Vector, N_Vector v, void* self) {
  auto& m = *static_cast<KinsolMinimizer*>(self);
  return m.guarded([&] {
    view(v) = m.preconditioner_.solve(view(v));
    return 0;
  });
}

int KinsolMinimizer::hessian_times(N_Vector v, N_Vector Hv, N_Vector, booleantype*, void* self) {
  const auto& m = *static_cast<const KinsolMinimizer*>(self);
  const auto in = view(v);
  view(Hv) = m.hessian_.selfadjointView<Eigen::Upper>() * in + m.shift_ * in;
  return 0;
}

void KinsolMinimizer::error_handler(int, const char*, const char* function, char* message, void* self) {
  static_cast<KinsolMinimizer*>(self)->error_ = std::string(function) + ": " + message;
}

// ---------------------------------------------------------------------------
// Our linear solver

KinsolMinimizer& owner(SUNLinearSolver s) { return *static_cast<KinsolMinimizer*>(s->content); }

SUNLinearSolver_Type KinsolMinimizer::inner_type(SUNLinearSolver s) {
  const KinsolMinimizer& m = owner(s);
  return m.krylov_ ? SUNLinSolGetType(m.inner_) : SUNLINEARSOLVER_DIRECT;
}
int KinsolMinimizer::inner_initialize(SUNLinearSolver s) {
  const KinsolMinimizer& m = owner(s);
  return m.krylov_ ? SUNLinSolInitialize(m.inner_) : SUNLS_SUCCESS;
}

template <class F>
int KinsolMinimizer::guarded(F&& work) {
  return trap_.run(std::forward<F>(work), SUNLS_PACKAGE_FAIL_UNREC);
}

// phased: J is positive definite, the phase's Hessian (HessianPhase) with
// newton's shift ladder where the exact one is indefinite; exact: J = H + σI
// by CHOLMOD's LLᵀ if positive definite, else by MUMPS' LDLᵀ.
int KinsolMinimizer::factorize_jacobian() {
  const auto factorize_cholesky = [&](double shift) {
    return monitor_.linear_algebra([&] {
      if (!cholesky_.analysed()) cholesky_.analyze(hessian_, SparseCholesky::Ordering::kVertexNestedDissection);
      monitor_.count_factorization();
      return cholesky_.factorize(hessian_, shift);
    });
  };
  ++direct_systems_;
  positive_definite_ = factorize_cholesky(shift_);
  if (!positive_definite_ && may_fall_back()) {
    fall_back_to_projected();
    positive_definite_ = factorize_cholesky(shift_);
  }
  projected_systems_ += !phase_.exact();
  if (!positive_definite_ && !exact_jacobian_) {
    const double floor = phase_.exact() ? resolved_eigenvalue(hessian_) : negligible_shift(hessian_);
    const double shift = factorize_positive_definite(monitor_, cholesky_, hessian_,
                                                     shift_ + std::max(floor, 0.25 * ladder_shift_), floor);
    if (shift < 0) {
      stop_ = Stop::kError;
      error_ = "the Jacobian H + tau I could not be made positive definite";
      return SUNLS_PACKAGE_FAIL_UNREC;
    }
    positive_definite_ = true;
    ladder_shift_ = shift - shift_;
    shift_ = shift;
    ++shifted_systems_;
    return SUNLS_SUCCESS;
  }
  if (positive_definite_) return SUNLS_SUCCESS;
  return monitor_.linear_algebra([&] {
    if (!ldlt_analysed_) ldlt_.analyze(hessian_);
    ldlt_analysed_ = true;
    monitor_.count_factorization();
    if (ldlt_.factorize(hessian_, shift_)) {
      ++indefinite_systems_;
      most_negative_pivots_ = std::max(most_negative_pivots_, ldlt_.negative_pivots());
      return SUNLS_SUCCESS;
    }
    stop_ = Stop::kError;
    error_ = "the Jacobian H + " + format(shift_) + " I is singular (a zero pivot in its LDL^T factorisation)";
    return SUNLS_PACKAGE_FAIL_UNREC;
  });
}

int KinsolMinimizer::inner_setup(SUNLinearSolver s, SUNMatrix A) {
  KinsolMinimizer& m = owner(s);
  // The preconditioner setup (inside SPGMR's) counts and times itself.
  return m.krylov_ ? SUNLinSolSetup(m.inner_, A) : m.guarded([&] { return m.factorize_jacobian(); });
}

int KinsolMinimizer::inner_solve(SUNLinearSolver s, SUNMatrix A, N_Vector x, N_Vector b, realtype tol) {
  KinsolMinimizer& m = owner(s);
  const int flag = m.monitor_.linear_algebra([&] {
    if (m.krylov_) return SUNLinSolSolve(m.inner_, A, x, b, tol);
    return m.guarded([&] {
      view(x) = m.positive_definite_ ? m.cholesky_.solve(view(b)) : m.ldlt_.solve(view(b));
      return SUNLS_SUCCESS;
    });
  });
  m.monitor_.count_linear_solve();
  if (m.krylov_) {
    m.last_krylov_iterations_ = SUNLinSolNumIters(m.inner_);
    m.monitor_.summary().krylov_iterations += m.last_krylov_iterations_;
  }
  m.direction_ = view(x);
  return flag;
}

int KinsolMinimizer::inner_set_atimes(SUNLinearSolver s, void* data, SUNATimesFn atimes) {
  return SUNLinSolSetATimes(owner(s).inner_, data, atimes);
}
int KinsolMinimizer::inner_set_preconditioner(SUNLinearSolver s, void* data, SUNPSetupFn setup, SUNPSolveFn solve) {
  return SUNLinSolSetPreconditioner(owner(s).inner_, data, setup, solve);
}
int KinsolMinimizer::inner_set_scaling(SUNLinearSolver s, N_Vector s1, N_Vector s2) {
  return SUNLinSolSetScalingVectors(owner(s).inner_, s1, s2);
}
int KinsolMinimizer::inner_iterations(SUNLinearSolver s) { return SUNLinSolNumIters(owner(s).inner_); }
realtype KinsolMinimizer::inner_residual_norm(SUNLinearSolver s) { return SUNLinSolResNorm(owner(s).inner_); }
sunindextype KinsolMinimizer::inner_last_flag(SUNLinearSolver s) {
  const KinsolMinimizer& m = owner(s);
  return m.krylov_ ? SUNLinSolLastFlag(m.inner_) : SUNLS_SUCCESS;
}
int KinsolMinimizer::free_solver(SUNLinearSolver s) {
  SUNLinSolFreeEmpty(s);
  return 0;
}

LinearSolver KinsolMinimizer::make_linear_solver(SUNContext context) {
  SUNLinearSolver s = SUNLinSolNewEmpty(context);
  if (!s) throw InternalError("SUNLinSolNewEmpty failed");
  s->content = this;
  s->ops->gettype = inner_type;
  s->ops->initialize = inner_initialize;
  s->ops->setup = inner_setup;
  s->ops->solve = inner_solve;
  s->ops->lastflag = inner_last_flag;
  s->ops->free = free_solver;
  if (!krylov_) return LinearSolver(s);
  // Only what SPGMR has: KINSOL reads the iterative interface from these.
  if (inner_->ops->setatimes) s->ops->setatimes = inner_set_atimes;
  if (inner_->ops->setpreconditioner) s->ops->setpreconditioner = inner_set_preconditioner;
  if (inner_->ops->setscalingvectors) s->ops->setscalingvectors = inner_set_scaling;
  if (inner_->ops->numiters) s->ops->numiters = inner_iterations;
  if (inner_->ops->resnorm) s->ops->resnorm = inner_residual_norm;
  return LinearSolver(s);
}

// ---------------------------------------------------------------------------
// The solve

void check(int flag, const char* call) {
  if (flag < 0) throw InternalError(std::string(call) + " failed with flag " + std::to_string(flag));
}

// KINSOL's name for its return flag; SUNDIALS 6.4 names some flags "NONE"
// (KIN_SYSFUNC_FAIL among them), and those are named here.
std::string flag_name(int flag) {
  switch (flag) {
    case KIN_SYSFUNC_FAIL: return "KIN_SYSFUNC_FAIL";
    case KIN_REPTD_SYSFUNC_ERR: return "KIN_REPTD_SYSFUNC_ERR";
    default: break;
  }
  char* name = KINGetReturnFlagName(flag);
  std::string s = name;
  std::free(name);
  return s == "NONE" ? "KINSOL flag " + std::to_string(flag) : s;
}

// Where KINSOL's line search gave up (or met E = +inf).
bool line_search_failure(int flag) {
  switch (flag) {
    case KIN_LINESEARCH_NONCONV:
    case KIN_LINESEARCH_BCFAIL:
    case KIN_MXNEWT_5X_EXCEEDED:
    case KIN_STEP_LT_STPTOL:
    case KIN_SYSFUNC_FAIL:
    case KIN_REPTD_SYSFUNC_ERR:
      return true;
    default:
      return false;
  }
}

void KinsolMinimizer::run() {
  Eigen::VectorXd grad;
  energy_ = monitor_.gradient(x_, grad);
  if (!std::isfinite(energy_)) throw InputError("the start path has a collapsed triangle (E = +inf)");
  gradient_norm_ = grad.norm();
  iterate_ = x_;
  if (!monitor_.record(0, iterate_, energy_, gradient_norm_, 0.0))
    return monitor_.finish(Status::kInterrupted, "interrupted at the start", energy_, gradient_norm_);
  if (gradient_norm_ <= monitor_.tolerance()) return finish_stationary();
  if (options_.max_iterations == 0)
    return monitor_.finish(Status::kMaxIterations, "stopped after 0 iterations with gradient norm " + format(gradient_norm_),
                           energy_, gradient_norm_);

  SUNContext raw_context = nullptr;
  check(SUNContext_Create(nullptr, &raw_context), "SUNContext_Create");
  const Context context(raw_context);
  const sunindextype n = x_.size();
  const Vector u(N_VMake_Serial(n, x_.data(), raw_context)), scale(N_VNew_Serial(n, raw_context));
  N_VConst(1.0, scale.get());
  const Kinsol kinsol(KINCreate(raw_context));
  if (!u || !scale || !kinsol) throw InternalError("could not allocate the KINSOL objects");
  void* mem = kinsol.get();
  check(KINInit(mem, residual, u.get()), "KINInit");
  check(KINSetUserData(mem, this), "KINSetUserData");
  check(KINSetErrHandlerFn(mem, error_handler, this), "KINSetErrHandlerFn");
  check(KINSetNumMaxIters(mem, options_.max_iterations), "KINSetNumMaxIters");
  check(KINSetMaxSetupCalls(mem, 1), "KINSetMaxSetupCalls");  // a fresh Jacobian at every iterate
  check(KINSetFuncNormTol(mem, DBL_MIN), "KINSetFuncNormTol");
  check(KINSetScaledStepTol(mem, DBL_EPSILON), "KINSetScaledStepTol");
  // The exact Newton step of an indefinite J can be far longer than the
  // shells (its first trial point then folds them, which is fatal to the line
  // search): KINSOL shortens it to kMaxStepRms · r RMS per vertex.
  const double radius = rms_radius(monitor_.path().shells(x_).front());
  check(KINSetMaxNewtonStep(mem, kMaxStepRms * radius * std::sqrt(static_cast<double>(n) / 3.0)),
        "KINSetMaxNewtonStep");

  // KINSOL's matrix-based interface (direct) needs a SUNMatrix to hand to
  // the Jacobian callback: an empty placeholder, the factorisations work on
  // the Hessian we assemble.
  Matrix matrix;
  LinearSolver spgmr;
  if (krylov_) {
    spgmr.reset(SUNLinSol_SPGMR(u.get(), SUN_PREC_RIGHT, kKrylovDimension, raw_context));
    if (!spgmr) throw InternalError("could not create SPGMR");
    inner_ = spgmr.get();
  } else {
    matrix.reset(SUNSparseMatrix(n, n, 1, CSC_MAT, raw_context));
    if (!matrix) throw InternalError("could not create the placeholder SUNMatrix");
  }
  const LinearSolver solver = make_linear_solver(raw_context);
  check(KINSetLinearSolver(mem, solver.get(), matrix.get()), "KINSetLinearSolver");
  if (krylov_) {
    check(KINSetPreconditioner(mem, preconditioner_setup, preconditioner_solve), "KINSetPreconditioner");
    check(KINSetJacTimesVecFn(mem, hessian_times), "KINSetJacTimesVecFn");
  } else {
    check(KINSetJacFn(mem, jacobian), "KINSetJacFn");
  }

  int flag = KINSol(mem, u.get(), KIN_LINESEARCH, scale.get(), scale.get());
  trap_.rethrow();
  if (!exact_jacobian_ && stop_ == Stop::kNone && line_search_failure(flag)) {
    // The direction of a positive definite J other than the exact Hessian
    // need not descend on ½‖∇E‖²: KINSOL starts again from the iterate
    // reached, with the exact Jacobian.
    record_last_iterate();
    restart_ = "; after iteration " + std::to_string(iteration_) + " (" + flag_name(flag) +
               ") KINSOL started again with the exact Jacobian";
    use_exact_jacobian();
    setups_ = 0;
    check(KINSetNumMaxIters(mem, std::max(1, options_.max_iterations - iteration_)), "KINSetNumMaxIters");
    if (stop_ == Stop::kNone && iteration_ < options_.max_iterations) {
      flag = KINSol(mem, u.get(), KIN_LINESEARCH, scale.get(), scale.get());
      trap_.rethrow();
    }
  }
  finish_at_the_end(flag);
}

// Records the iterate u that KINSOL reached, with E and ∇E from its last
// residual evaluation when that was at u.
void KinsolMinimizer::record(const Eigen::VectorXd& u) {
  Eigen::VectorXd grad = evaluated_grad_;
  double energy = evaluated_energy_;
  if (u != evaluated_x_ || collapsed_) energy = monitor_.gradient(u, grad);
  accept(u, energy, grad);
}

// x_ holds KINSOL's last iterate: record it unless the setup already did.
void KinsolMinimizer::record_last_iterate() {
  if (stop_ == Stop::kNone && x_ != iterate_) record(x_);
}

void KinsolMinimizer::finish_at_the_end(int flag) {
  record_last_iterate();
  const std::string end = "gradient norm " + format(gradient_norm_) + " (tolerance " + format(monitor_.tolerance()) + ")";
  if (stop_ == Stop::kInterrupted)
    return monitor_.finish(Status::kInterrupted,
                           "interrupted after iteration " + std::to_string(iteration_) + jacobian_report(), energy_,
                           gradient_norm_);
  if (stop_ == Stop::kConverged) return finish_stationary();
  if (stop_ == Stop::kError) return monitor_.finish(Status::kError, error_, energy_, gradient_norm_);
  const std::string name = flag_name(flag);
  switch (flag) {
    case KIN_MAXITER_REACHED:
      return monitor_.finish(Status::kMaxIterations,
                             name + ": stopped after " + std::to_string(iteration_) + " iterations with " + end +
                                 jacobian_report(),
                             energy_, gradient_norm_);
    case KIN_SUCCESS:
    case KIN_INITIAL_GUESS_OK:
    case KIN_STEP_LT_STPTOL:
    case KIN_LINESEARCH_NONCONV:
    case KIN_LINESEARCH_BCFAIL:
    case KIN_MXNEWT_5X_EXCEEDED:
      return monitor_.finish(Status::kLineSearchFailed,
                             name + ": KINSOL's line search on |grad E|^2 made no more progress at " + end +
                                 jacobian_report(),
                             energy_, gradient_norm_);
    case KIN_SYSFUNC_FAIL:
    case KIN_REPTD_SYSFUNC_ERR:
      if (collapsed_)
        return monitor_.finish(Status::kLineSearchFailed,
                               name + ": a line-search trial point had E = +inf (a collapsed triangle or a fold) at " +
                                   end + jacobian_report(),
                               energy_, gradient_norm_);
      break;
    default:
      break;
  }
  monitor_.finish(Status::kError, name + ": " + (error_.empty() ? "KINSOL failed" : error_), energy_, gradient_norm_);
}

std::string KinsolMinimizer::descent_report() const {
  if (iteration_ == 0) return "";
  if (energy_rises_ == 0) return "; E decreased in every iteration";
  return "; E rose in " + std::to_string(energy_rises_) + " of " + std::to_string(iteration_) + " iterations";
}

// In how many Newton systems J was the projected Hessian, shifted by the
// ladder or (direct) indefinite and solved by LDLᵀ; and a restart, if any.
std::string KinsolMinimizer::jacobian_report() const {
  std::string report;
  const std::string systems = " of " + std::to_string(monitor_.summary().linear_solves) + " Newton systems";
  if (projected_systems_ > 0) report += "; J the projected Hessian in " + std::to_string(projected_systems_) + systems;
  if (shifted_systems_ > 0) report += "; J shifted into positive definiteness in " + std::to_string(shifted_systems_) + systems;
  if (!krylov_ && indefinite_systems_ > 0)
    report += "; J indefinite in " + std::to_string(indefinite_systems_) + " of " + std::to_string(direct_systems_) +
              " Newton systems (LDL^T; up to " + std::to_string(most_negative_pivots_) + " negative eigenvalues)";
  return report + restart_;
}

// The iterate meets the tolerance: stationary. Whether it is a minimum or a
// saddle, the shared second-order check decides (second_order_check.h).
void KinsolMinimizer::finish_stationary() {
  monitor_.finish(Status::kConverged,
                  "gradient norm " + format(gradient_norm_) + " <= tolerance " + format(monitor_.tolerance()) +
                      descent_report() + jacobian_report(),
                  energy_, gradient_norm_);
}

}  // namespace

void minimize_kinsol(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  set_blas_threads(options.threads);
  KinsolMinimizer(monitor, options, x).run();
}

}  // namespace shellnewton::detail
