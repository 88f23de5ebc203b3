#include "membrane.h"

#include <limits>

#include "gram.h"
#include "density.h"

namespace shellnewton::kernels {
namespace {

// W in the invariants ḡ = (ā, b̄, c̄) of Ḡ and g = (a, b, c) of G, with
// D̄ = det Ḡ, D = det G, T = tr(adj(Ḡ) G) = c̄a − 2b̄b + āc, |T̄| = sqrt(D̄)/2:
//   W = |T̄| f,  f = μ/2 T/D̄ + λ/4 D/D̄ − (2μ+λ)/4 log(D/D̄) − μ − λ/4.
// The value is computed from the strains τ = tr A − 2 and ε = det A − 1, so
// that it vanishes exactly at the identity and keeps its relative accuracy
// for small strains (log1p), or from the determinants for a nearly collapsed
// triangle; the derivatives from the form above.
double area_of(double det_u) { return 0.5 * std::sqrt(det_u); }

Density membrane_density_impl(const Gram& undeformed, const Gram& deformed, double lambda, double mu,
                              bool with_hessian, bool want_gradient) {
  const Vec3 &gu = undeformed.entries, &gd = deformed.entries;
  const double det_u = undeformed.det, det_d = deformed.det;
  const Vec3 delta = gd - gu;
  const double trace_part = gu[2] * delta[0] - 2.0 * gu[1] * delta[1] + gu[0] * delta[2];  // T − 2D̄
  const double det_part = trace_part + delta[0] * delta[2] - delta[1] * delta[1];           // D − D̄
  const double tau = trace_part / det_u;
  // det A − 1 from the difference is accurate for small strains; det A itself
  // from the determinants is accurate for a nearly collapsed triangle.
  const bool small = std::abs(det_part) < 0.5 * det_u;
  const double det_a = small ? 1.0 + det_part / det_u : det_d / det_u;
  const double epsilon = small ? det_part / det_u : det_a - 1.0;
  const double log_det_a = small ? std::log1p(epsilon) : std::log(det_a);
  const double kappa = 0.25 * (2.0 * mu + lambda);
  const double f = 0.5 * mu * tau + 0.25 * lambda * epsilon - kappa * log_det_a;
  if (!with_hessian && !want_gradient) return {area_of(det_u) * f, {}, {}};
  const double area = area_of(det_u);
  const double trace = trace_part + 2.0 * det_u;  // T

  const Vec3 nu = gram_det_gradient(gu), nd = gram_det_gradient(gd);  // ∂D̄/∂ḡ, ∂D/∂g (= ∂T/∂g, ∂T/∂ḡ)
  // Written with 1 + ε = D/D̄ so that the gradient vanishes exactly at the identity.
  const double w_d = 0.25 * lambda - kappa / det_a;
  const double c_u = (kappa - 0.5 * mu * trace / det_u - 0.25 * lambda * det_a) / det_u;
  Vec3 f_d, f_u, area_u;
  Density W;
  W.value = area * f;
  for (int r = 0; r < 3; ++r) {  // component-wise: GCC 12 misreads Eigen's AVX code for 3-vectors here
    f_d[r] = (0.5 * mu * nu[r] + w_d * nd[r]) / det_u;
    f_u[r] = (0.5 * mu / det_u) * nd[r] + c_u * nu[r];
    area_u[r] = area / (2.0 * det_u) * nu[r];
    W.gradient[r] = area_u[r] * f + area * f_u[r];
    W.gradient[3 + r] = area * f_d[r];
  }
  if (!with_hessian) return W;

  const Mat3 K = gram_det_hessian();
  const Mat3 nu_nu = nu * nu.transpose();
  const Mat3 f_dd = (0.25 * lambda / det_u - kappa / det_d) * K + (kappa / (det_d * det_d)) * nd * nd.transpose();
  const Mat3 f_ud = (0.5 * mu / det_u) * K - (0.5 * mu / (det_u * det_u)) * nu_nu -
                    (0.25 * lambda / (det_u * det_u)) * nu * nd.transpose();
  const double u2 = det_u * det_u, u3 = u2 * det_u;
  const Mat3 f_uu = (0.5 * mu) * (-(nd * nu.transpose() + nu * nd.transpose()) / u2 - (trace / u2) * K +
                                  (2.0 * trace / u3) * nu_nu) +
                    (0.25 * lambda * det_d) * (-K / u2 + (2.0 / u3) * nu_nu) + kappa * (K / det_u - nu_nu / u2);
  const Mat3 area_uu = area * (K / (2.0 * det_u) - nu_nu / (4.0 * u2));
  W.hessian.topLeftCorner<3, 3>() =
      area_uu * f + area_u * f_u.transpose() + f_u * area_u.transpose() + area * f_uu;
  W.hessian.topRightCorner<3, 3>() = area_u * f_d.transpose() + area * f_ud;
  W.hessian.bottomLeftCorner<3, 3>() = W.hessian.topRightCorner<3, 3>().transpose();
  W.hessian.bottomRightCorner<3, 3>() = area * f_dd;
  return W;
}

}  // namespace

Density membrane_density(const Gram& undeformed, const Gram& deformed, double lambda, double mu, bool with_hessian) {
  return membrane_density_impl(undeformed, deformed, lambda, mu, with_hessian, true);
}

double membrane_density_value(const Gram& undeformed, const Gram& deformed, double lambda, double mu) {
  return membrane_density_impl(undeformed, deformed, lambda, mu, false, false).value;
}

MembraneStrain membrane_strain(const Vec<18>& x) {
  const Gram undeformed(x.head<9>()), deformed(x.tail<9>());
  const Vec3 &gu = undeformed.entries, &gd = deformed.entries;
  const double det_u = undeformed.det;
  return {(gu[2] * gd[0] - 2.0 * gu[1] * gd[1] + gu[0] * gd[2]) / det_u, deformed.det / det_u, 0.5 * std::sqrt(det_u)};
}

double membrane_energy(const Vec<18>& x, double lambda, double mu, Vec<18>* gradient, Mat<18, 18>* hessian) {
  const Gram undeformed(x.head<9>()), deformed(x.tail<9>());
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  // det A <= 0: the deformed triangle has collapsed (or the undeformed one is degenerate).
  if (!(undeformed.det > 0.0) || !(deformed.det > 0.0)) return kInfinity;
  if (!gradient && !hessian) {
    const double W = membrane_density_value(undeformed, deformed, lambda, mu);
    return std::isfinite(W) ? W : kInfinity;
  }
  const Density W = membrane_density(undeformed, deformed, lambda, mu, hessian != nullptr);
  if (!std::isfinite(W.value)) return kInfinity;
  // The invariants' Jacobian is block diagonal: Ḡ on the undeformed, G on the deformed triangle.
  const Mat<3, 9>& Ju = undeformed.jacobian;
  const Mat<3, 9>& Jd = deformed.jacobian;
  if (gradient) {
    gradient->head<9>().noalias() = Ju.transpose() * W.gradient.head<3>();
    gradient->tail<9>().noalias() = Jd.transpose() * W.gradient.tail<3>();
  }
  if (hessian) {
    const Mat<3, 9> Hu_Ju = W.hessian.topLeftCorner<3, 3>() * Ju, Hd_Jd = W.hessian.bottomRightCorner<3, 3>() * Jd;
    const Mat<3, 9> Hud_Jd = W.hessian.topRightCorner<3, 3>() * Jd;
    hessian->topLeftCorner<9, 9>().noalias() = Ju.transpose().lazyProduct(Hu_Ju);
    hessian->topLeftCorner<9, 9>() += Gram::weighted_hessian(W.gradient.head<3>());
    hessian->bottomRightCorner<9, 9>().noalias() = Jd.transpose().lazyProduct(Hd_Jd);
    hessian->bottomRightCorner<9, 9>() += Gram::weighted_hessian(W.gradient.tail<3>());
    hessian->topRightCorner<9, 9>().noalias() = Ju.transpose().lazyProduct(Hud_Jd);
    hessian->bottomLeftCorner<9, 9>() = hessian->topRightCorner<9, 9>().transpose();
  }
  return W.value;
}

}  // namespace shellnewton::kernels
