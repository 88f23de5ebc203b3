#include "bending.h"

#include <array>
#include <limits>

#include "gram.h"
#include "second_fundamental_form.h"

namespace shellnewton::kernels {

namespace {

// The edge dot products E_il = ē_i·ē_l of the undeformed triangle in its Gram
// entries (a, b, c) (ē_0 = v − u, ē_1 = −v, ē_2 = u), and their constant
// derivatives dE[r] = ∂E/∂(a, b, c)_r.
Mat3 edge_products(double a, double b, double c) {
  Mat3 E;
  E << a - 2.0 * b + c, b - c, b - a, b - c, c, -b, b - a, -b, a;
  return E;
}
const std::array<Mat3, 3>& edge_product_derivatives() {
  static const std::array<Mat3, 3> dE = [] {
    std::array<Mat3, 3> d;
    for (int r = 0; r < 3; ++r) {
      Vec3 unit = Vec3::Zero();
      unit[r] = 1.0;
      d[r] = edge_products(unit[0], unit[1], unit[2]);  // E is linear in (a, b, c)
    }
    return d;
  }();
  return dE;
}

}  // namespace

// W = φ cᵀ M c with φ = det(Ḡ)^{−3/2}/8 (64 |T̄|³ = 8 det(Ḡ)^{3/2}),
// M = E ∘ E (entrywise), c = L Δ with L = 𝟙𝟙ᵀ − 2I (c_i = Δ_j + Δ_k − Δ_i):
//   W_Δ = 2φ L M c,  W_ΔΔ = 2φ L M L,  W_ḡ = φ_ḡ q + φ q_ḡ,  q = cᵀMc,
//   q_r = 2 cᵀ(E ∘ E_r)c,  q_rs = 2 cᵀ(E_r ∘ E_s)c,  W_ḡΔ(r) = 2L(φ_r M + 2φ E ∘ E_r)c,
//   φ_ḡ = −3/2 φ n̄/D̄,  φ_ḡḡ = φ (15/4 n̄n̄ᵀ/D̄² − 3/2 K/D̄)  (n̄, K: derivatives of D̄ = det Ḡ).
Density bending_density(const Gram& undeformed, const Vec3& ii_difference, bool with_hessian) {
  const Vec3& gu = undeformed.entries;
  const double det = undeformed.det;
  const double phi = 0.125 / (det * std::sqrt(det));
  const Mat3 E = edge_products(gu[0], gu[1], gu[2]);
  const auto& dE = edge_product_derivatives();
  const Vec3 coef = Vec3::Constant(ii_difference.sum()) - 2.0 * ii_difference;  // c = L Δ
  const auto apply_L = [](const Vec3& v) { return Vec3(Vec3::Constant(v.sum()) - 2.0 * v); };
  const Mat3 M = E.cwiseProduct(E);
  const Vec3 Mc = M * coef;
  const double q = coef.dot(Mc);
  const Vec3 n = gram_det_gradient(gu);
  const Vec3 phi_u = (-1.5 * phi / det) * n;
  std::array<Vec3, 3> EdEc;  // (E ∘ E_r) c
  Vec3 q_u;
  for (int r = 0; r < 3; ++r) {
    EdEc[r] = E.cwiseProduct(dE[r]) * coef;
    q_u[r] = 2.0 * coef.dot(EdEc[r]);
  }
  Density W;
  W.value = phi * q;
  W.gradient << phi_u * q + phi * q_u, 2.0 * phi * apply_L(Mc);
  if (!with_hessian) return W;

  Mat3 q_uu;
  for (int r = 0; r < 3; ++r)
    for (int t = 0; t < 3; ++t) q_uu(r, t) = 2.0 * coef.dot(dE[r].cwiseProduct(dE[t]) * coef);
  const Mat3 phi_uu = phi * ((3.75 / (det * det)) * n * n.transpose() - (1.5 / det) * gram_det_hessian());
  W.hessian.topLeftCorner<3, 3>() =
      phi_uu * q + phi_u * q_u.transpose() + q_u * phi_u.transpose() + phi * q_uu;
  for (int r = 0; r < 3; ++r)
    W.hessian.block<1, 3>(r, 3) = (2.0 * apply_L(phi_u[r] * Mc + 2.0 * phi * EdEc[r])).transpose();
  W.hessian.bottomLeftCorner<3, 3>() = W.hessian.topRightCorner<3, 3>().transpose();
  Mat3 MLL;  // L M L, column by column
  for (int t = 0; t < 3; ++t) {
    Vec3 unit = Vec3::Zero();
    unit[t] = 1.0;
    MLL.col(t) = apply_L(M * apply_L(unit));
  }
  W.hessian.bottomRightCorner<3, 3>() = 2.0 * phi * MLL;
  return W;
}

double bending_density_value(const Gram& undeformed, const Vec3& ii_difference) {
  const Vec3& gu = undeformed.entries;
  const double det = undeformed.det;
  const Vec3 coef = Vec3::Constant(ii_difference.sum()) - 2.0 * ii_difference;
  const Mat3 E = edge_products(gu[0], gu[1], gu[2]);
  return coef.dot(E.cwiseProduct(E) * coef) * 0.125 / (det * std::sqrt(det));
}

double bending_energy(const Vec<18>& undeformed, const Vec<18>& deformed, const NeighborMask& mask,
                      Vec<36>* gradient, Mat<36, 36>* hessian) {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  const Gram gram(undeformed.head<9>());
  if (!(gram.det > 0.0)) return kInfinity;
  const bool derivatives = gradient || hessian;
  Mat<3, 18> jac_u, jac_d;
  const Vec3 ii_u = second_fundamental_form(undeformed, mask, derivatives ? &jac_u : nullptr);
  const Vec3 ii_d = second_fundamental_form(deformed, mask, derivatives ? &jac_d : nullptr);
  if (!derivatives) {
    const double W = bending_density_value(gram, ii_d - ii_u);
    return std::isfinite(W) ? W : kInfinity;
  }
  const Density W = bending_density(gram, ii_d - ii_u, hessian != nullptr);
  if (!std::isfinite(W.value)) return kInfinity;

  // Jacobian of the invariants: ḡ on the undeformed face, Δ = II(x) − II(x̄).
  Mat<6, 36> J = Mat<6, 36>::Zero();
  J.block<3, 9>(0, 0) = gram.jacobian;
  J.block<3, 18>(3, 0) = -jac_u;
  J.block<3, 18>(3, 18) = jac_d;
  if (gradient) *gradient = J.transpose() * W.gradient;
  if (hessian) {
    const Vec3 alpha = W.gradient.tail<3>();
    *hessian = J.transpose() * W.hessian * J;
    hessian->block<9, 9>(0, 0) += Gram::weighted_hessian(W.gradient.head<3>());
    hessian->block<18, 18>(0, 0) -= second_fundamental_form_hessian(undeformed, mask, alpha);
    hessian->block<18, 18>(18, 18) += second_fundamental_form_hessian(deformed, mask, alpha);
  }
  return W.value;
}

}  // namespace shellnewton::kernels
