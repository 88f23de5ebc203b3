// The ipopt backend: Ipopt 3.11 (filter line search, inertia-corrected
// Newton steps on the KKT system, factorised by MUMPS) on the exact gradient
// of the path energy. eval_h gives a semidefinite projection of the Hessian
// far from the minimiser and the exact Hessian near it, the exact one only
// when a short CG probe finds no negative curvature (option
// shellnewton_hessian; indefiniteness_probe.h), and for good once the
// projected phase has stalled (hessian_phase.h). Linear gauge constraints
// align each interior shell with its start, removing the rigid motions;
// the intermediate callback stops Ipopt on shellnewton's test of ‖∇E‖. The
// design and the measurements behind it: docs/backends.md, "ipopt".

#include <coin/IpIpoptApplication.hpp>
#include <coin/IpIpoptCalculatedQuantities.hpp>
#include <coin/IpIpoptData.hpp>
#include <coin/IpOrigIpoptNLP.hpp>
#include <coin/IpTNLP.hpp>
#include <coin/IpTNLPAdapter.hpp>
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <exception>
#include <limits>
#include <optional>
#include <shellnewton/errors.h>
#include <string>
#include <utility>
#include <vector>

#include "solvers/hessian_phase.h"
#include "solvers/indefiniteness_probe.h"
#include "solvers/monitor.h"
#include "solvers/rigid_modes.h"

namespace shellnewton::detail {
namespace {

using Ipopt::Index;
using Ipopt::Number;

// ---------------------------------------------------------------------------
// The gauge: J (x − x⁰) = 0, J sparse with constant entries (docs/backends.md, "ipopt").

struct Gauge {
  int rows = 0;
  std::vector<Index> row, column;  // triplets of J
  std::vector<double> value;
};

// One row per rigid mode of each interior shell (rigid_modes.h): the mode's
// generator over the shell's free unknowns at the start.
Gauge rigid_gauge(const PathEnergy& path, const Eigen::VectorXd& start) {
  Gauge gauge;
  const Eigen::Index block = 3 * static_cast<Eigen::Index>(path.num_free_vertices());
  const std::vector<Eigen::MatrixXd> bases = rigid_mode_bases(path, start);
  for (std::size_t shell = 0; shell < bases.size(); ++shell)
    for (Eigen::Index m = 0; m < bases[shell].cols(); ++m, ++gauge.rows)
      for (Eigen::Index i = 0; i < block; ++i) {
        gauge.row.push_back(gauge.rows);
        gauge.column.push_back(static_cast<Index>(block * static_cast<Eigen::Index>(shell) + i));
        gauge.value.push_back(bases[shell](i, m));
      }
  return gauge;
}

// Ipopt's exception reports span lines and name its source file: keep the message, on one line.
std::string one_line(std::string text) {
  const std::string marker = "Exception message: ";
  if (const auto at = text.find(marker); at != std::string::npos) text.erase(0, at + marker.size());
  std::string out;
  for (char c : text) {
    if (c == '\n' || c == '\t') c = ' ';
    if (c != ' ' || (!out.empty() && out.back() != ' ')) out += c;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

// ---------------------------------------------------------------------------
// A journal that keeps Ipopt's last error line and counts MUMPS's numeric
// factorisations (Ipopt logs each at J_MOREDETAILED in J_LINEAR_ALGEBRA; its
// 3.11 interface offers no other count: docs/backends.md, "ipopt", Counts).

class LogJournal : public Ipopt::Journal {
 public:
  explicit LogJournal(SolveMonitor& monitor) : Journal("shellnewton", Ipopt::J_NONE), monitor_(monitor) {
    SetAllPrintLevels(Ipopt::J_ERROR);
    SetPrintLevel(Ipopt::J_LINEAR_ALGEBRA, Ipopt::J_MOREDETAILED);
  }
  const std::string& last_error() const { return last_error_; }

 protected:
  void PrintImpl(Ipopt::EJournalCategory, Ipopt::EJournalLevel level, const char* text) override {
    const std::string line(text);
    if (line.rfind("Calling MUMPS-2", 0) == 0) monitor_.count_factorization();
    if (level == Ipopt::J_ERROR && line.find_first_not_of(" \n") != std::string::npos) last_error_ = one_line(line);
  }
  void PrintfImpl(Ipopt::EJournalCategory category, Ipopt::EJournalLevel level, const char* format,
                  va_list arguments) override {
    char buffer[1024];
    std::vsnprintf(buffer, sizeof buffer, format, arguments);
    PrintImpl(category, level, buffer);
  }
  void FlushBufferImpl() override {}

 private:
  SolveMonitor& monitor_;
  std::string last_error_;
};

// ---------------------------------------------------------------------------
// The problem as Ipopt sees it.

enum class Stop { kNone, kConverged, kInterrupted, kRestoration };

class PathProblem : public Ipopt::TNLP {
 public:
  // `projected_first`: start on the projected Hessian (else the exact one throughout).
  PathProblem(SolveMonitor& monitor, const Eigen::VectorXd& start, Gauge gauge, bool projected_first)
      : monitor_(monitor), start_(start), gauge_(std::move(gauge)), iterate_(start),
        projected_first_(projected_first), exact_(!projected_first) {
    const PathEnergy& path = monitor.path();
    if (projected_first && path.steps() > 1) probe_.emplace(path, path.threads());
  }

  // The last iterate recorded (the start until the first record) and why the callback stopped Ipopt.
  const Eigen::VectorXd& iterate() const { return iterate_; }
  bool started() const { return started_; }  // Ipopt reached its first iteration
  Stop stop() const { return stop_; }
  double energy() const { return recorded_energy_; }
  double gradient_norm() const { return recorded_gradient_norm_; }
  double linear_algebra_seconds() const { return linear_algebra_seconds_; }
  // E at the start (∇E too, kept for Ipopt's first gradient).
  double start_energy() { return evaluate(start_).energy; }
  void rethrow_if_failed() const { trap_.rethrow(); }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = static_cast<Index>(start_.size());
    m = gauge_.rows;
    nnz_jac_g = static_cast<Index>(gauge_.value.size());
    nnz_h_lag = static_cast<Index>(monitor_.path().hessian_pattern().nonZeros());
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    std::fill(x_l, x_l + n, -kNoBound);
    std::fill(x_u, x_u + n, kNoBound);
    std::fill(g_l, g_l + m, 0.0);
    std::fill(g_u, g_u + m, 0.0);
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index m, bool init_lambda,
                          Number* lambda) override {
    if (init_x) std::copy(start_.data(), start_.data() + n, x);
    if (init_lambda) std::fill(lambda, lambda + m, 0.0);  // the multipliers vanish at the solution
    return !init_z;                                       // there are no bounds
  }

  bool eval_f(Index n, const Number* x, bool, Number& value) override {
    return guarded([&] {
      value = monitor_.step_energy(iterate_, Eigen::Map<const Eigen::VectorXd>(x, n));  // (iterate_: Ipopt's current)
      return std::isfinite(value);
    });
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad) override {
    return guarded([&] {
      const Evaluation& at = evaluate(Eigen::Map<const Eigen::VectorXd>(x, n));
      std::copy(at.gradient.data(), at.gradient.data() + n, grad);
      return std::isfinite(at.energy);
    });
  }

  bool eval_g(Index n, const Number* x, bool, Index m, Number* g) override {
    std::fill(g, g + m, 0.0);
    for (std::size_t e = 0; e < gauge_.value.size(); ++e)
      g[gauge_.row[e]] += gauge_.value[e] * (x[gauge_.column[e]] - start_[gauge_.column[e]]);
    return n == start_.size();
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index nele_jac, Index* row, Index* column,
                  Number* values) override {
    if (values) {
      std::copy(gauge_.value.begin(), gauge_.value.end(), values);
    } else {
      std::copy(gauge_.row.begin(), gauge_.row.end(), row);
      std::copy(gauge_.column.begin(), gauge_.column.end(), column);
    }
    return nele_jac == static_cast<Index>(gauge_.value.size());
  }

  // The lower triangle is the transpose of PathEnergy's upper CSC triangle:
  // entry p of its value array sits at (column, row), so values map 1:1.
  bool eval_h(Index n, const Number* x, bool, Number obj_factor, Index, const Number*, bool, Index nele_hess,
              Index* row, Index* column, Number* values) override {
    return guarded([&] {
      const Eigen::SparseMatrix<double>& pattern = monitor_.path().hessian_pattern();
      SHELLNEWTON_CHECK(nele_hess == pattern.nonZeros());
      if (!values) {
        for (Eigen::Index j = 0; j < pattern.outerSize(); ++j)
          for (Eigen::Index p = pattern.outerIndexPtr()[j]; p < pattern.outerIndexPtr()[j + 1]; ++p) {
            row[p] = static_cast<Index>(j);
            column[p] = pattern.innerIndexPtr()[p];
          }
        return true;
      }
      const Eigen::Map<const Eigen::VectorXd> at(x, n);
      if (!start_hessian_ || at != start_) assemble_hessian(at);
      start_hessian_ = false;
      if (!std::isfinite(cache_.energy)) return false;
      SHELLNEWTON_CHECK(hessian_.nonZeros() == nele_hess);
      Eigen::Map<Eigen::VectorXd>(values, nele_hess) = obj_factor * Eigen::Map<const Eigen::VectorXd>(hessian_.valuePtr(), nele_hess);
      return true;
    });
  }

  bool intermediate_callback(Ipopt::AlgorithmMode mode, Index iteration, Number, Number, Number, Number, Number,
                             Number regularization, Number, Number alpha_primal, Index,
                             const Ipopt::IpoptData* data, Ipopt::IpoptCalculatedQuantities* quantities) override {
    return guarded([&] {
      if (mode == Ipopt::RestorationPhaseMode) {
        stop_ = Stop::kRestoration;
        return false;
      }
      note_linear_algebra_time(data);
      if (iteration == 0) return started_ = true;  // the start, recorded before Ipopt ran
      adapter(quantities).ResortX(*data->curr()->x(), iterate_.data());
      if (regularization > 0) ++monitor_.summary().inertia_corrections;
      if (!record(iteration, alpha_primal, regularization + step_shift_)) return false;
      choose_hessian(alpha_primal, regularization);
      return true;
    });
  }

  // The largest |diagonal entry| of the phase's Hessian at the start, which
  // is kept for Ipopt's first eval_h: the scale of the Hessian.
  double start_hessian_scale() {
    assemble_hessian(start_);
    start_hessian_ = true;
    return hessian_scale_;
  }

  // The phase for the next Hessian (docs/backends.md): exact after a full
  // projected step once ‖∇E‖ is below retry_below_ or the projection has
  // stopped paying (the step did not halve ‖∇E‖); projected again after an
  // exact step that needed an inertia correction. A projected phase that has
  // not cut ‖∇E‖ by kRetryRatio within HessianPhase::kStallIterations
  // iterations of a failed exact try has stalled (stiff bending): the exact
  // Hessian then takes over for good, unprobed, its indefiniteness left to
  // Ipopt's inertia correction.
  void choose_hessian(double step, double regularization) {
    if (!projected_first_ || exact_for_good_) return;
    // In Newton's basin (an uncorrected exact step cut ‖∇E‖ by kRetryRatio
    // or more) the next exact Hessian is not probed.
    probe_next_ = !(step_hessian_exact_ && regularization == 0 &&
                    recorded_gradient_norm_ <= kRetryRatio * step_gradient_norm_);
    if (step_hessian_exact_ && regularization > 0) {
      exact_failed(step_gradient_norm_);
    } else if (!step_hessian_exact_) {
      if (projected_since_failure_ >= 0 && ++projected_since_failure_ >= HessianPhase::kStallIterations) {
        exact_ = exact_for_good_ = true;
      } else if (step == 1.0) {
        const bool slow = recorded_gradient_norm_ > kSlowRatio * step_gradient_norm_;
        exact_ = slow || recorded_gradient_norm_ <= retry_below_;
      }
    }
  }

  // The exact Hessian at an iterate with gradient norm g was indefinite: the
  // projected one until ‖∇E‖ is below kRetryRatio · g. The stall count runs
  // from the first failure and restarts only once ‖∇E‖ has been cut so.
  void exact_failed(double gradient_norm) {
    exact_ = false;
    retry_below_ = kRetryRatio * gradient_norm;
    if (projected_since_failure_ < 0 || gradient_norm <= kRetryRatio * failed_at_gradient_norm_) {
      projected_since_failure_ = 0;
      failed_at_gradient_norm_ = gradient_norm;
    }
  }

  // Records the iterate (E and ∇E at it) and decides whether to go on.
  bool record(int iteration, double step, double regularization) {
    const Evaluation& at = evaluate(iterate_);
    SHELLNEWTON_CHECK(std::isfinite(at.energy));  // Ipopt accepts only points where eval_f succeeded
    recorded_energy_ = at.energy;
    recorded_gradient_norm_ = at.gradient.norm();
    if (!monitor_.record(iteration, iterate_, recorded_energy_, recorded_gradient_norm_, step, regularization)) {
      stop_ = Stop::kInterrupted;
      return false;
    }
    if (recorded_gradient_norm_ <= monitor_.tolerance()) {
      stop_ = Stop::kConverged;
      return false;
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Index, const Number*, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData* data,
                         Ipopt::IpoptCalculatedQuantities*) override {
    note_linear_algebra_time(data);
  }

 private:
  static constexpr double kNoBound = 1e20;  // beyond Ipopt's default nlp_{lower,upper}_bound_inf = ∓1e19
  // After an exact Hessian that needed a correction, ‖∇E‖ must fall by
  // kRetryRatio (newton's) before the next, unless a projected step kept it
  // above kSlowRatio times its value (linear convergence).
  static constexpr double kRetryRatio = HessianPhase::kRetryRatio, kSlowRatio = 0.5;

  // The phase's Hessian at x into hessian_ (E and ∇E into the cache). A
  // projected one gets the shift β = 1e-8 · max |diag H| that its null space
  // needs, as in newton.
  void assemble_hessian(const Eigen::VectorXd& x) {
    cache_.x = x;
    if (exact_) {
      cache_.energy = monitor_.hessian(cache_.x, hessian_, cache_.gradient);
      const bool probed = probe_ && probe_next_ && !exact_for_good_ && std::isfinite(cache_.energy);
      if (probed && probe_->indefinite(monitor_, hessian_, x, cache_.gradient))
        exact_failed(cache_.gradient.norm());  // as after an exact step that needed a correction
    }
    if (!exact_) cache_.energy = monitor_.projected_hessian(cache_.x, hessian_, cache_.gradient);
    cache_.valid = true;
    step_hessian_exact_ = exact_;
    step_gradient_norm_ = cache_.gradient.norm();
    hessian_scale_ = std::max(hessian_.diagonal().cwiseAbs().maxCoeff(), 1e-300);
    step_shift_ = exact_ ? 0.0 : negligible_shift(hessian_);
    for (Eigen::Index j = 0; j < hessian_.outerSize() && step_shift_ > 0; ++j) diagonal(hessian_, j) += step_shift_;
  }
  // The diagonal entry of column j: the last one of an upper CSC column.
  static double& diagonal(Eigen::SparseMatrix<double>& upper, Eigen::Index j) {
    const Eigen::Index last = upper.outerIndexPtr()[j + 1] - 1;
    SHELLNEWTON_CHECK(last >= upper.outerIndexPtr()[j] && upper.innerIndexPtr()[last] == j);
    return upper.valuePtr()[last];
  }

  struct Evaluation {
    Eigen::VectorXd x, gradient;
    double energy = 0.0;
    bool valid = false;
  };

  // E and ∇E at x, from the last gradient or Hessian evaluation when it was at x.
  const Evaluation& evaluate(const Eigen::VectorXd& x) {
    if (!cache_.valid || cache_.x.size() != x.size() || cache_.x != x) {
      cache_.x = x;
      cache_.energy = monitor_.gradient(cache_.x, cache_.gradient);
      cache_.valid = true;
    }
    return cache_;
  }
  template <class F>
  const Evaluation& evaluate(const Eigen::Map<F>& x) {
    return evaluate(Eigen::VectorXd(x));
  }

  // The adapter that maps Ipopt's internal x back to ours (found once, in regular mode).
  Ipopt::TNLPAdapter& adapter(Ipopt::IpoptCalculatedQuantities* quantities) {
    if (!adapter_) {
      auto* original = dynamic_cast<Ipopt::OrigIpoptNLP*>(Ipopt::GetRawPtr(quantities->GetIpoptNLP()));
      SHELLNEWTON_CHECK(original != nullptr);
      adapter_ = dynamic_cast<Ipopt::TNLPAdapter*>(Ipopt::GetRawPtr(original->nlp()));
      SHELLNEWTON_CHECK(adapter_ != nullptr);
    }
    return *adapter_;
  }

  void note_linear_algebra_time(const Ipopt::IpoptData* data) {
    if (!data) return;
    auto& timing = const_cast<Ipopt::IpoptData*>(data)->TimingStats();
    // The KKT solves: MUMPS's analysis, factorisations (with the inertia
    // corrections) and solves; Ipopt 3.11 times MUMPS's factorisation only here.
    linear_algebra_seconds_ = timing.PDSystemSolverTotal().TotalWallclockTime();
  }

  // Ipopt swallows exceptions thrown through it: the trap keeps the first one for the caller.
  template <class F>
  bool guarded(F&& work) {
    return trap_.run(std::forward<F>(work), false);
  }

  SolveMonitor& monitor_;
  const Eigen::VectorXd start_;
  const Gauge gauge_;
  Eigen::VectorXd iterate_;
  Evaluation cache_;
  Eigen::SparseMatrix<double> hessian_;
  Ipopt::TNLPAdapter* adapter_ = nullptr;
  std::optional<IndefinitenessProbe> probe_;  // for the exact Hessians of projected-then-exact
  bool probe_next_ = true;                     // whether the next exact Hessian is probed
  const bool projected_first_;
  bool exact_;                      // the phase: which Hessian eval_h gives next
  bool exact_for_good_ = false;     // the projected phase stalled
  int projected_since_failure_ = -1;    // the stall count (-1: no exact try failed yet)
  double failed_at_gradient_norm_ = 0.0;  // ‖∇E‖ where the count started
  bool step_hessian_exact_ = true;  // the Hessian of the step in progress: exact or projected,
  double step_shift_ = 0.0;         // with this shift β,
  double step_gradient_norm_ = 0.0;  // at a point with this ‖∇E‖
  double hessian_scale_ = 0.0;       // and this max |diag H|
  bool start_hessian_ = false;       // hessian_ holds the start's, for Ipopt's first eval_h
  double retry_below_ = std::numeric_limits<double>::infinity();
  bool started_ = false;
  double recorded_energy_ = 0.0, recorded_gradient_norm_ = 0.0;
  Stop stop_ = Stop::kNone;
  double linear_algebra_seconds_ = 0.0;
  ExceptionTrap trap_;
};

// ---------------------------------------------------------------------------
// Options

constexpr const char* kHessianOption = "shellnewton_hessian";
constexpr double kFirstPerturbation = 1e-3;  // relative to max |diag H| at the start

// Parses all of `text` as T, or fails.
template <class T>
bool parse(const std::string& text, T& value) {
  std::size_t used = 0;
  try {
    if constexpr (std::is_same_v<T, int>) {
      value = std::stoi(text, &used);
    } else {
      value = std::stod(text, &used);
    }
  } catch (const std::exception&) {
    return false;
  }
  return used == text.size();
}

// Sets one option by the type Ipopt registers for it; throws InputError.
void set_option(Ipopt::IpoptApplication& app, const std::string& name, const std::string& value) {
  const Ipopt::SmartPtr<const Ipopt::RegisteredOption> option = app.RegOptions()->GetOption(name);
  if (Ipopt::IsNull(option)) throw InputError("unknown Ipopt option '" + name + "'");
  bool valid = false;
  std::string expected;
  switch (option->Type()) {
    case Ipopt::OT_Integer: {
      int integer = 0;
      valid = parse(value, integer) && app.Options()->SetIntegerValue(name, integer);
      expected = "an integer";
      if (option->HasLower()) expected += " >= " + std::to_string(option->LowerInteger());
      if (option->HasUpper()) expected += " <= " + std::to_string(option->UpperInteger());
      break;
    }
    case Ipopt::OT_Number: {
      double number = 0.0;
      valid = parse(value, number) && app.Options()->SetNumericValue(name, number);
      expected = "a number";
      if (option->HasLower()) expected += (option->LowerStrict() ? " > " : " >= ") + format(option->LowerNumber());
      if (option->HasUpper()) expected += (option->UpperStrict() ? " < " : " <= ") + format(option->UpperNumber());
      break;
    }
    case Ipopt::OT_String:
      valid = app.Options()->SetStringValue(name, value);
      expected = "one of";
      for (const auto& entry : option->GetValidStrings()) expected += " " + entry.value_;
      break;
    case Ipopt::OT_Unknown: break;
  }
  if (!valid) throw InputError("invalid value '" + value + "' for Ipopt option '" + name + "' (expected " + expected + ")");
}

// Unknowns below which MUMPS orders by AMD: PORD ends the process on some
// small dense patterns ("no valid number of stages in multisector", a
// 21-unknown path), as in SparseLdlt.
constexpr Eigen::Index kSmallForPord = 1000;

// `unknowns`: of the problem (0: not known, when only the options are validated).
void set_options(Ipopt::IpoptApplication& app, const SolverOptions& options, Eigen::Index unknowns = 0) {
  if (!app.Options()->SetStringValue("linear_solver", "mumps"))
    throw InputError("this Ipopt build has no MUMPS (linear_solver mumps rejected)");
  const std::pair<const char*, std::string> ours[] = {
      {"hessian_approximation", "exact"},
      {"jac_c_constant", "yes"},       // the gauge is linear
      {"constr_mult_init_max", "0"},  // λ = 0 at the start, as at the solution: no least-squares solve
      // PORD: the fewest flops (docs/backends.md); AMD on tiny systems, where PORD aborts
      {"mumps_pivot_order", unknowns > 0 && unknowns < kSmallForPord ? "0" : "4"},
      {"min_refinement_steps", "0"},  // refine only when the residual asks for it (docs/backends.md)
      // Stopping is ours (the callback): Ipopt's own tests are out of reach.
      {"tol", "1e-30"},
      {"acceptable_iter", "0"},
      {"max_iter", std::to_string(options.max_iterations)},
      {"print_level", "0"},
      {"sb", "yes"},
  };
  for (const auto& [name, value] : ours) set_option(app, name, value);
  for (const auto& [name, value] : options.ipopt_options) set_option(app, name, value);
}

// ---------------------------------------------------------------------------
// Outcome

const char* status_name(Ipopt::ApplicationReturnStatus status) {
  switch (status) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory: return "Insufficient_Memory";
    case Ipopt::Internal_Error: return "Internal_Error";
  }
  return "an unknown status";
}



// An application whose console is silent while the options are set
// (Initialize() then gives the console the print_level), with
// shellnewton's own option (shellnewton_hessian) registered beside Ipopt's.
Ipopt::SmartPtr<Ipopt::IpoptApplication> silent_application() {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Jnlst()->GetJournal("console")->SetAllPrintLevels(Ipopt::J_NONE);
  app->RegOptions()->SetRegisteringCategory("shellnewton");
  app->RegOptions()->AddStringOption2(kHessianOption, "The Hessian given to Ipopt", "projected-then-exact",
                                      "projected-then-exact", "PSD-projected far from the minimiser, exact near it",
                                      "exact", "the exact Hessian throughout");
  return app;
}

// Ipopt's first inertia correction tries δ = first_hessian_perturbation,
// then 100 times more until the inertia is right; its default, 1e-4, assumes
// a Hessian of order 1. Ours is relative to the Hessian's scale (unless the
// caller set it). The start's Hessian is then already assembled for Ipopt; a
// solve that makes no iteration assembles none.
void set_first_perturbation(Ipopt::IpoptApplication& app, PathProblem& problem) {
  double given = 0.0;
  int max_iterations = 0;
  app.Options()->GetIntegerValue("max_iter", max_iterations, "");
  if (max_iterations == 0 || app.Options()->GetNumericValue("first_hessian_perturbation", given, "")) return;
  set_option(app, "first_hessian_perturbation", format(kFirstPerturbation * problem.start_hessian_scale()));
}

}  // namespace

std::string ipopt_options_error(const SolverOptions& options) {
  try {
    set_options(*silent_application(), options);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

void minimize_ipopt(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x) {
  set_blas_threads(options.threads);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = silent_application();
  Ipopt::SmartPtr<LogJournal> log = new LogJournal(monitor);
  app->Jnlst()->AddJournal(Ipopt::GetRawPtr(log));
  set_options(*app, options, x.size());
  if (app->Initialize("") != Ipopt::Solve_Succeeded)  // "": no ipopt.opt from the working directory
    throw InputError("Ipopt rejected its options: " + log->last_error());

  std::string hessian;
  app->Options()->GetStringValue(kHessianOption, hessian, "");
  Ipopt::SmartPtr<PathProblem> problem =
      new PathProblem(monitor, x, rigid_gauge(monitor.path(), x), hessian == "projected-then-exact");
  if (!std::isfinite(problem->start_energy())) throw InputError("the start path has a collapsed triangle (E = +inf)");
  // The start is recorded before Ipopt runs: a start within the tolerance
  // (K = 1 among them: no unknowns, which Ipopt does not iterate on) or
  // interrupted there needs no Ipopt, nor the start's Hessian.
  const bool go_on = problem->record(0, 0.0, 0.0);
  if (go_on) set_first_perturbation(*app, *problem);
  const Ipopt::ApplicationReturnStatus status =
      go_on ? app->OptimizeTNLP(GetRawPtr(problem)) : Ipopt::User_Requested_Stop;
  problem->rethrow_if_failed();
  monitor.summary().timings.factorization += problem->linear_algebra_seconds();
  const std::string ipopt = std::string("Ipopt: ") + status_name(status);
  const std::string why = log->last_error().empty() ? "" : ": " + log->last_error();
  if (go_on && !problem->started()) throw InputError("Ipopt stopped before its first iteration (" + ipopt + why + ")");

  x = problem->iterate();
  const double energy = problem->energy(), gradient_norm = problem->gradient_norm();
  const int iterations = monitor.summary().iterations;
  const std::string after = " after iteration " + std::to_string(iterations) + " with gradient norm " +
                            format(gradient_norm) + " (tolerance " + format(monitor.tolerance()) + "; ";
  const auto finish = [&](Status ours, const std::string& message) {
    monitor.finish(ours, message, energy, gradient_norm);
  };
  switch (problem->stop()) {
    case Stop::kConverged:
      return finish(Status::kConverged,
                    "gradient norm " + format(gradient_norm) + " <= tolerance " + format(monitor.tolerance()));
    case Stop::kInterrupted:
      return finish(Status::kInterrupted, iterations == 0 ? "interrupted at the start"
                                                          : "interrupted after iteration " + std::to_string(iterations));
    case Stop::kRestoration:
      return finish(Status::kLineSearchFailed,
                    "Ipopt's filter line search failed" + after + "it entered its restoration phase)");
    case Stop::kNone: break;
  }
  switch (status) {
    case Ipopt::Maximum_Iterations_Exceeded: return finish(Status::kMaxIterations, "stopped" + after + ipopt + ")");
    case Ipopt::Search_Direction_Becomes_Too_Small:
    case Ipopt::Restoration_Failed: return finish(Status::kLineSearchFailed, "no acceptable step" + after + ipopt + ")");
    default: return finish(Status::kError, "Ipopt stopped" + after + ipopt + why + ")");
  }
}

}  // namespace shellnewton::detail
