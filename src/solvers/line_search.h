#pragma once
// A line search for the strong Wolfe conditions on φ(t) = E(x + t d), d a
// descent direction (φ'(0) < 0):
//   sufficient decrease  φ(t) <= φ(0) + c1 t φ'(0),
//   curvature            |φ'(t)| <= c2 |φ'(0)|.
// Bracketing and zoom after Nocedal & Wright, Algorithms 3.5 and 3.6, with
// safeguarded cubic (or quadratic) interpolation. φ may be +∞ (E outside its
// domain: a collapsed triangle); such a trial point ends the bracket on the
// right and the search backtracks into it by bisection instead of failing.
//
// Near round-off (LineSearchOptions::energy_slack) the approximate Wolfe
// conditions of Hager & Zhang replace the sufficient decrease.
//
// Against a barrier (φ = +∞ just beyond the best point so far) a strong
// Wolfe point need not exist before it: near a fold φ' falls without bound.
// The search then takes that point, which satisfies the sufficient decrease
// (kAtBarrier).
//
// Evaluations: φ(t) first and φ'(t) only where the sufficient decrease holds
// (only there does the curvature condition decide anything). A trial point
// therefore costs an energy, and a gradient when it decreases E enough; the
// accepted point always has its gradient.

#include <functional>
#include <string>

namespace shellnewton::detail {

struct LineSearchOptions {
  double c1 = 1e-4;
  double c2 = 0.9;
  int max_evaluations = 50;  ///< of φ (a φ'-evaluation comes with one of φ)
  /// Steps below this change nothing (x + t d = x in floating point): a
  /// bracket within [0, min_step] ends the search as round-off.
  double min_step = 0.0;
  /// Hager & Zhang's approximate Wolfe conditions (SIAM J. Optim. 16, 2005):
  /// a trial point whose φ(t) exceeds φ(0) + c1 t φ'(0) but not
  /// φ(0) + energy_slack |φ(0)| — where the change of φ is at its round-off
  /// and the decrease test compares noise — is judged by its slope alone:
  /// accepted when |φ'(t)| <= c2 |φ'(0)| (which implies their approximate
  /// decrease (2 c1 − 1) φ'(0) >= φ'(t) for c2 < 1 − 2 c1), else it bounds
  /// the bracket by the sign of φ'(t). 0: the plain strong Wolfe conditions.
  double energy_slack = 0.0;
};

/// φ(t) (+∞ outside the domain), and φ'(t) written to *slope when slope is not null.
using LineFunction = std::function<double(double t, double* slope)>;

enum class LineSearchStatus {
  kAccepted,        ///< t satisfies the strong Wolfe conditions
  kAtBarrier,       ///< t satisfies the sufficient decrease; φ = +∞ within kBarrierGap · t beyond it
  kNotDescent,      ///< φ'(0) >= 0
  kBudget,          ///< no such t within max_evaluations
  kRoundOff,        ///< the bracket shrank to the round-off of t, or below min_step
};

/// How close (relative to t) a barrier must be for kAtBarrier.
inline constexpr double kBarrierGap = 1e-3;

/// Whether a step was taken: the strong Wolfe conditions, or the sufficient decrease at a barrier.
inline bool step_taken(LineSearchStatus status) {
  return status == LineSearchStatus::kAccepted || status == LineSearchStatus::kAtBarrier;
}

struct LineSearchResult {
  LineSearchStatus status = LineSearchStatus::kBudget;
  double step = 0.0;   ///< the accepted t (kAccepted, kAtBarrier)
  double value = 0.0;  ///< φ(step)
  double slope = 0.0;  ///< φ'(step)
  int value_evaluations = 0;
  int slope_evaluations = 0;
  int infinite_values = 0;  ///< trial points with φ = +∞
  std::string reason;       ///< one line, empty when accepted
};

/// Searches from the trial step `initial_step` > 0, given φ(0) and φ'(0).
LineSearchResult strong_wolfe_line_search(const LineFunction& phi, double value0, double slope0,
                                          double initial_step, const LineSearchOptions& options);

}  // namespace shellnewton::detail
