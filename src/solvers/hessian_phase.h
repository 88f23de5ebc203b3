#pragma once
// Which Hessian a second-order backend models E with: the semidefinite
// projection far from the minimiser, the exact Hessian near it (newton and
// newton-cg share this rule; docs/backends.md, "newton", and
// docs/stability.md, "Snap-through"). The projected Hessian has no negative
// curvature to follow, so its steps do not crumple a compressed shell into
// folds as exact steps along negative curvature do; the exact Hessian gives
// the quadratic tail and the exact minimiser.
//
// The rule: projected first; exact after a full step of the projected model
// (newton: t = 1; newton-cg: CG ended inside the trust region). An exact
// Hessian that is indefinite beyond what the backend can blame on rigid
// modes sends the phase back to projected until ‖∇E‖ has fallen below
// kRetryRatio times its value then; a projected phase that has not got there
// within kStallIterations iterations has stalled (stiff bending: the
// projection drops a curvature term ∝ η), and the exact Hessian takes over
// for good, its indefiniteness left to the backend's own means (newton's
// shift ladder, newton-cg's Steihaug CG).

#include <limits>

namespace shellnewton::detail {

class HessianPhase {
 public:
  static constexpr double kRetryRatio = 0.25;
  static constexpr int kStallIterations = 10;

  bool exact() const { return exact_; }
  bool falls_back() const { return falls_back_; }

  /// The exact Hessian at an iterate with gradient norm g was indefinite.
  void indefinite(double gradient_norm) {
    exact_ = false;
    retry_below_ = kRetryRatio * gradient_norm;
    projected_since_failure_ = 0;
  }

  /// The projected model cannot go on (a backend's line search failed on
  /// it): exact from here, for good.
  void stop_projecting() {
    exact_ = true;
    falls_back_ = false;
  }

  /// After an accepted step to an iterate with gradient norm g; `full_step`:
  /// the step was the model's own minimiser. Returns true when the phase
  /// turned exact.
  bool after_step(bool full_step, double gradient_norm) {
    if (exact_) return false;
    if (full_step && gradient_norm <= retry_below_) return exact_ = true;
    if (projected_since_failure_ >= 0 && ++projected_since_failure_ >= kStallIterations) {
      falls_back_ = false;
      return exact_ = true;
    }
    return false;
  }

 private:
  bool exact_ = false;
  bool falls_back_ = true;
  double retry_below_ = std::numeric_limits<double>::infinity();
  int projected_since_failure_ = -1;  // projected iterations since the last failed exact try (-1: none failed)
};

}  // namespace shellnewton::detail
