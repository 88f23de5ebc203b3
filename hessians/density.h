#pragma once
/// @file
/// An energy density of one element as a function of six scalar invariants
/// (Gram entries, II differences), with its gradient and Hessian in them. The
/// kernels lift it to positions with the invariants' explicit Jacobians.

#include "stencil.h"

namespace shellnewton::kernels {

struct Density {
  double value = 0.0;
  Vec<6> gradient = Vec<6>::Zero();
  Mat<6, 6> hessian = Mat<6, 6>::Zero();  ///< filled only when asked for
};

/// ∂ det/∂(a, b, c) of a 2 by 2 Gram determinant det = a c − b², and its
/// (constant) second derivative.
inline Vec3 gram_det_gradient(const Vec3& g) { return Vec3(g[2], -2.0 * g[1], g[0]); }
inline Mat3 gram_det_hessian() {
  Mat3 K;
  K << 0, 0, 1, 0, -2, 0, 1, 0, 0;
  return K;
}

}  // namespace shellnewton::kernels
