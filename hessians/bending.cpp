#include "bending.h"

#include <limits>

#include "gram.h"
#include "second_fundamental_form.h"

namespace shellnewton::kernels {

namespace {

// W = Σ_il c_i c_l (ē_i·ē_l)² / (8 det(Ḡ)^{3/2}) (64 |T̄|³ = 8 det(Ḡ)^{3/2}),
// with ē_0 = v − u, ē_1 = −v, ē_2 = u in terms of the Gram edges u, v.
template <class T>
T bending_form(const T& a, const T& b, const T& c, const T& d0, const T& d1, const T& d2) {
  using std::pow;
  const T e00 = a - 2.0 * b + c, e11 = c, e22 = a, e01 = b - c, e02 = b - a, e12 = -1.0 * b;
  const T sum = d0 + d1 + d2;
  const T c0 = sum - 2.0 * d0, c1 = sum - 2.0 * d1, c2 = sum - 2.0 * d2;
  const T form = c0 * c0 * (e00 * e00) + c1 * c1 * (e11 * e11) + c2 * c2 * (e22 * e22) +
                 2.0 * (c0 * c1 * (e01 * e01) + c0 * c2 * (e02 * e02) + c1 * c2 * (e12 * e12));
  return form * (0.125 * pow(a * c - b * b, -1.5));
}

}  // namespace

template <bool Second>
Jet<6, Second> bending_density(const Vec3& undeformed_gram, const Vec3& ii_difference) {
  using J = Jet<6, Second>;
  return bending_form(J::variable(0, undeformed_gram[0]), J::variable(1, undeformed_gram[1]),
                      J::variable(2, undeformed_gram[2]), J::variable(3, ii_difference[0]),
                      J::variable(4, ii_difference[1]), J::variable(5, ii_difference[2]));
}
template Jet<6, true> bending_density<true>(const Vec3&, const Vec3&);
template Jet<6, false> bending_density<false>(const Vec3&, const Vec3&);

double bending_density_value(const Vec3& undeformed_gram, const Vec3& ii_difference) {
  return bending_form(undeformed_gram[0], undeformed_gram[1], undeformed_gram[2], ii_difference[0], ii_difference[1],
                      ii_difference[2]);
}

double bending_energy(const Vec<18>& undeformed, const Vec<18>& deformed, const NeighborMask& mask,
                      Vec<36>* gradient, Mat<36, 36>* hessian) {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  const Gram gram(undeformed.head<9>());
  if (!(gram.entries[0] * gram.entries[2] - gram.entries[1] * gram.entries[1] > 0.0)) return kInfinity;
  const bool derivatives = gradient || hessian;
  Mat<3, 18> jac_u, jac_d;
  const Vec3 ii_u = second_fundamental_form(undeformed, mask, derivatives ? &jac_u : nullptr);
  const Vec3 ii_d = second_fundamental_form(deformed, mask, derivatives ? &jac_d : nullptr);
  if (!derivatives) {
    const double W = bending_density_value(gram.entries, ii_d - ii_u);
    return std::isfinite(W) ? W : kInfinity;
  }
  const Jet<6> W = bending_density<true>(gram.entries, ii_d - ii_u);
  if (!std::isfinite(W.v)) return kInfinity;

  // Jacobian of the invariants: ḡ on the undeformed face, Δ = II(x) − II(x̄).
  Mat<6, 36> J = Mat<6, 36>::Zero();
  J.block<3, 9>(0, 0) = gram.jacobian;
  J.block<3, 18>(3, 0) = -jac_u;
  J.block<3, 18>(3, 18) = jac_d;
  if (gradient) *gradient = J.transpose() * W.g;
  if (hessian) {
    const Vec3 alpha = W.g.tail<3>();
    *hessian = J.transpose() * W.h * J;
    hessian->block<9, 9>(0, 0) += Gram::weighted_hessian(W.g.head<3>());
    hessian->block<18, 18>(0, 0) -= second_fundamental_form_hessian(undeformed, mask, alpha);
    hessian->block<18, 18>(18, 18) += second_fundamental_form_hessian(deformed, mask, alpha);
  }
  return W.v;
}

}  // namespace shellnewton::kernels
