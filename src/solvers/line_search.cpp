#include "solvers/line_search.h"

#include "solvers/monitor.h"  // format

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace shellnewton::detail {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Point {
  double t = 0.0, value = 0.0, slope = kNaN;  // slope NaN: not evaluated
};

// Minimiser of the cubic through a and b with their values and slopes
// (N&W eq. 3.59); NaN when the cubic has none.
double cubic_minimizer(const Point& a, const Point& b) {
  const double d1 = a.slope + b.slope - 3 * (a.value - b.value) / (a.t - b.t);
  const double discriminant = d1 * d1 - a.slope * b.slope;
  if (!(discriminant >= 0)) return kNaN;
  const double d2 = std::copysign(std::sqrt(discriminant), b.t - a.t);
  return b.t - (b.t - a.t) * (b.slope + d2 - d1) / (b.slope - a.slope + 2 * d2);
}

// Minimiser of the quadratic through a (value and slope) and b's value; NaN when not convex.
double quadratic_minimizer(const Point& a, const Point& b) {
  const double h = b.t - a.t, curvature = b.value - a.value - a.slope * h;
  return curvature > 0 ? a.t - a.slope * h * h / (2 * curvature) : kNaN;
}

// The next trial point inside the bracket [lo, hi]: the interpolant's
// minimiser, kept 10% away from the ends so the bracket shrinks by at least
// that much; bisection when hi has no finite value (E = +∞ there).
double zoom_trial(const Point& lo, const Point& hi) {
  double t = kNaN;
  if (std::isfinite(hi.value)) t = std::isnan(hi.slope) ? quadratic_minimizer(lo, hi) : cubic_minimizer(lo, hi);
  if (!std::isfinite(t)) t = 0.5 * (lo.t + hi.t);
  const double a = std::min(lo.t, hi.t), b = std::max(lo.t, hi.t), width = b - a;
  return std::clamp(t, a + 0.1 * width, b - 0.1 * width);
}

class Search {
 public:
  Search(const LineFunction& phi, double value0, double slope0, const LineSearchOptions& options)
      : phi_(phi), value0_(value0), slope0_(slope0), options_(options) {}

  LineSearchResult run(double initial_step) {
    if (!(slope0_ < 0)) return fail(LineSearchStatus::kNotDescent, "not a descent direction: slope " + format(slope0_));
    // Bracketing (N&W Alg. 3.5): increase t until the interval [previous, t]
    // must contain a strong Wolfe point.
    Point previous{0.0, value0_, slope0_};
    double t = initial_step;
    for (bool first = true;; first = false) {
      if (result_.value_evaluations >= options_.max_evaluations) return budget_exhausted(previous.t, t);
      Point p = value_at(t);
      // Within the slack E cannot tell, and the slope decides (approximate Wolfe).
      if (!within_slack(p) && (!decreases_enough(p) || (!first && p.value >= previous.value)))
        return zoom(previous, p);
      evaluate_slope(p);
      if (curvature_holds(p)) return accept(p);
      if (p.slope >= 0) return zoom(p, previous);
      // Extrapolate: the cubic's minimiser, within t + [1.1, 4] (t − previous).
      const double grow = t - previous.t, next = cubic_minimizer(previous, p);
      t = std::isfinite(next) ? std::clamp(next, t + 1.1 * grow, t + 4 * grow) : t + 4 * grow;
      previous = p;
    }
  }

 private:
  // Zoom (N&W Alg. 3.6): lo satisfies the sufficient decrease with the lowest
  // value so far, and φ'(lo)·(hi − lo) < 0.
  LineSearchResult zoom(Point lo, Point hi) {
    for (;;) {
      if (std::isinf(hi.value) && lo.t > 0 && std::abs(hi.t - lo.t) <= kBarrierGap * lo.t)
        return accept(lo, LineSearchStatus::kAtBarrier);
      if (result_.value_evaluations >= options_.max_evaluations) return budget_exhausted(lo.t, hi.t);
      const double a = std::min(lo.t, hi.t), b = std::max(lo.t, hi.t);
      if (b - a <= 4 * std::numeric_limits<double>::epsilon() * b || b <= options_.min_step)
        return fail(LineSearchStatus::kRoundOff, "the bracket [" + format(a) + ", " + format(b) +
                                                     "] shrank to the round-off of the step");
      Point p = value_at(zoom_trial(lo, hi));
      if (!within_slack(p) && (!decreases_enough(p) || p.value >= lo.value)) {
        hi = p;
        continue;
      }
      evaluate_slope(p);
      if (curvature_holds(p)) return accept(p);
      if (p.slope * (hi.t - lo.t) >= 0) hi = lo;
      lo = p;
    }
  }

  Point value_at(double t) {
    Point p{t, phi_(t, nullptr)};
    ++result_.value_evaluations;
    if (std::isinf(p.value)) ++result_.infinite_values;
    return p;
  }
  void evaluate_slope(Point& p) {
    p.value = phi_(p.t, &p.slope);
    ++result_.slope_evaluations;
  }
  bool decreases_enough(const Point& p) const { return p.value <= value0_ + options_.c1 * p.t * slope0_; }
  // Hager & Zhang's energy slack: φ(t) within round-off of φ(0), where the
  // sufficient decrease test compares noise and only the slope is reliable.
  bool within_slack(const Point& p) const {
    return options_.energy_slack > 0 && p.value <= value0_ + options_.energy_slack * std::abs(value0_);
  }
  bool curvature_holds(const Point& p) const { return std::abs(p.slope) <= options_.c2 * std::abs(slope0_); }

  LineSearchResult accept(const Point& p, LineSearchStatus status = LineSearchStatus::kAccepted) {
    result_.status = status;
    result_.step = p.t;
    result_.value = p.value;
    result_.slope = p.slope;
    return result_;
  }
  LineSearchResult budget_exhausted(double a, double b) {
    return fail(LineSearchStatus::kBudget, "no strong Wolfe step within " + std::to_string(options_.max_evaluations) +
                                               " evaluations (last bracket [" + format(std::min(a, b)) + ", " +
                                               format(std::max(a, b)) + "])");
  }
  LineSearchResult fail(LineSearchStatus status, std::string reason) {
    result_.status = status;
    result_.reason = std::move(reason);
    return result_;
  }

  const LineFunction& phi_;
  const double value0_, slope0_;
  const LineSearchOptions& options_;
  LineSearchResult result_;
};

}  // namespace

LineSearchResult strong_wolfe_line_search(const LineFunction& phi, double value0, double slope0,
                                          double initial_step, const LineSearchOptions& options) {
  return Search(phi, value0, slope0, options).run(initial_step);
}

}  // namespace shellnewton::detail
