#include "membrane.h"

#include <limits>

#include "gram.h"
#include "jet.h"

namespace shellnewton::kernels {

MembraneStrain membrane_strain(const Vec<18>& x) {
  const Vec3 gu = Gram(x.head<9>()).entries, gd = Gram(x.tail<9>()).entries;
  const double det_u = gu[0] * gu[2] - gu[1] * gu[1];
  const double det_d = gd[0] * gd[2] - gd[1] * gd[1];
  return {(gu[2] * gd[0] - 2.0 * gu[1] * gd[1] + gu[0] * gd[2]) / det_u, det_d / det_u, 0.5 * std::sqrt(det_u)};
}

double membrane_energy(const Vec<18>& x, double lambda, double mu, Vec<18>* gradient, Mat<18, 18>* hessian) {
  const Gram undeformed(x.head<9>()), deformed(x.tail<9>());
  const Vec3 &gu = undeformed.entries, &gd = deformed.entries;
  const double det_u = gu[0] * gu[2] - gu[1] * gu[1];
  const double det_d = gd[0] * gd[2] - gd[1] * gd[1];
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  if (!(det_u > 0.0) || !(det_d > 0.0)) return kInfinity;

  // Invariants z = (ā, b̄, c̄, a, b, c). With s = sqrt(det Ḡ) = 2|T̄|:
  //   W = μ/4 tr(adj(Ḡ) G)/s + λ/8 det G/s − (2μ+λ)/8 s log(det G/det Ḡ) − (μ/2 + λ/8) s.
  using J6 = Jet<6>;
  const J6 ua = J6::variable(0, gu[0]), ub = J6::variable(1, gu[1]), uc = J6::variable(2, gu[2]);
  const J6 da = J6::variable(3, gd[0]), db = J6::variable(4, gd[1]), dc = J6::variable(5, gd[2]);
  const J6 det_undeformed = ua * uc - ub * ub;
  const J6 det_deformed = da * dc - db * db;
  const J6 s = pow(det_undeformed, 0.5), inv_s = pow(det_undeformed, -0.5);
  const J6 trace_numerator = uc * da - 2.0 * (ub * db) + ua * dc;
  const J6 W = (0.25 * mu) * (trace_numerator * inv_s) + (0.125 * lambda) * (det_deformed * inv_s) -
               (0.125 * (2.0 * mu + lambda)) * (s * (log(det_deformed) - log(det_undeformed))) -
               (0.5 * mu + 0.125 * lambda) * s;
  if (!std::isfinite(W.v)) return kInfinity;

  Mat<6, 18> J = Mat<6, 18>::Zero();
  J.block<3, 9>(0, 0) = undeformed.jacobian;
  J.block<3, 9>(3, 9) = deformed.jacobian;
  if (gradient) *gradient = J.transpose() * W.g;
  if (hessian) {
    *hessian = J.transpose() * W.h * J;
    hessian->block<9, 9>(0, 0) += Gram::weighted_hessian(W.g.head<3>());
    hessian->block<9, 9>(9, 9) += Gram::weighted_hessian(W.g.tail<3>());
  }
  return W.v;
}

}  // namespace shellnewton::kernels
