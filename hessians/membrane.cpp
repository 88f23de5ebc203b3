#include "membrane.h"

#include <limits>

#include "gram.h"
#include "jet.h"

namespace shellnewton::kernels {
namespace {

// W in the invariants (ā, b̄, c̄) of Ḡ and (a, b, c) of G, written with the
// strains τ = tr A − 2 and ε = det A − 1 so that it vanishes exactly at the
// identity and keeps its relative accuracy for small strains (log1p):
//   W = |T̄| (μ/2 τ + λ/4 ε − (2μ+λ)/4 log(1 + ε)),   |T̄| = sqrt(det Ḡ)/2,
//   τ = (c̄ δa − 2 b̄ δb + ā δc)/det Ḡ,  ε = (c̄ δa + ā δc − 2 b̄ δb + δa δc − δb²)/det Ḡ,
// with δ = G − Ḡ.
template <class T>
T membrane_density(const T& ua, const T& ub, const T& uc, const T& da, const T& db, const T& dc, double lambda,
                   double mu) {
  using std::log1p;
  using std::pow;
  const T delta_a = da - ua, delta_b = db - ub, delta_c = dc - uc;
  const T trace_part = uc * delta_a - 2.0 * (ub * delta_b) + ua * delta_c;
  const T det_part = trace_part + delta_a * delta_c - delta_b * delta_b;
  const T inv_det = pow(ua * uc - ub * ub, -1.0);
  const T tau = trace_part * inv_det, epsilon = det_part * inv_det;
  const T area = 0.5 * pow(ua * uc - ub * ub, 0.5);
  return area * ((0.5 * mu) * tau + (0.25 * lambda) * epsilon - (0.25 * (2.0 * mu + lambda)) * log1p(epsilon));
}

}  // namespace

MembraneStrain membrane_strain(const Vec<18>& x) {
  const Vec3 gu = Gram(x.head<9>()).entries, gd = Gram(x.tail<9>()).entries;
  const double det_u = gu[0] * gu[2] - gu[1] * gu[1];
  const double det_d = gd[0] * gd[2] - gd[1] * gd[1];
  return {(gu[2] * gd[0] - 2.0 * gu[1] * gd[1] + gu[0] * gd[2]) / det_u, det_d / det_u, 0.5 * std::sqrt(det_u)};
}

double membrane_energy(const Vec<18>& x, double lambda, double mu, Vec<18>* gradient, Mat<18, 18>* hessian) {
  const Gram undeformed(x.head<9>()), deformed(x.tail<9>());
  const Vec3 &gu = undeformed.entries, &gd = deformed.entries;
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  // det A <= 0: the deformed triangle has collapsed (or the undeformed one is degenerate).
  if (!(gu[0] * gu[2] - gu[1] * gu[1] > 0.0) || !(gd[0] * gd[2] - gd[1] * gd[1] > 0.0)) return kInfinity;
  if (!gradient && !hessian) {
    const double W = membrane_density(gu[0], gu[1], gu[2], gd[0], gd[1], gd[2], lambda, mu);
    return std::isfinite(W) ? W : kInfinity;
  }

  const auto lift = [&](auto seed) {
    using J = decltype(seed);
    return membrane_density(J::variable(0, gu[0]), J::variable(1, gu[1]), J::variable(2, gu[2]),
                            J::variable(3, gd[0]), J::variable(4, gd[1]), J::variable(5, gd[2]), lambda, mu);
  };
  Jet<6> W;
  if (hessian) {
    W = lift(Jet<6>{});
  } else {  // first order only: skip the jets' Hessians
    const Jet<6, false> first = lift(Jet<6, false>{});
    W.v = first.v;
    W.g = first.g;
  }
  if (!std::isfinite(W.v)) return kInfinity;
  // The invariants' Jacobian is block diagonal: Ḡ on the undeformed, G on the deformed triangle.
  const Mat<3, 9>& Ju = undeformed.jacobian;
  const Mat<3, 9>& Jd = deformed.jacobian;
  if (gradient) {
    gradient->head<9>().noalias() = Ju.transpose() * W.g.head<3>();
    gradient->tail<9>().noalias() = Jd.transpose() * W.g.tail<3>();
  }
  if (hessian) {
    const Mat<3, 9> Hu_Ju = W.h.topLeftCorner<3, 3>() * Ju, Hd_Jd = W.h.bottomRightCorner<3, 3>() * Jd;
    const Mat<3, 9> Hud_Jd = W.h.topRightCorner<3, 3>() * Jd;
    hessian->topLeftCorner<9, 9>().noalias() = Ju.transpose().lazyProduct(Hu_Ju);
    hessian->topLeftCorner<9, 9>() += Gram::weighted_hessian(W.g.head<3>());
    hessian->bottomRightCorner<9, 9>().noalias() = Jd.transpose().lazyProduct(Hd_Jd);
    hessian->bottomRightCorner<9, 9>() += Gram::weighted_hessian(W.g.tail<3>());
    hessian->topRightCorner<9, 9>().noalias() = Ju.transpose().lazyProduct(Hud_Jd);
    hessian->bottomLeftCorner<9, 9>() = hessian->topRightCorner<9, 9>().transpose();
  }
  return W.v;
}

}  // namespace shellnewton::kernels
