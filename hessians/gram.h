#pragma once
/// @file
/// The Gram entries (a, b, c) = (u·u, u·v, v·v) of a triangle with edge
/// vectors u = p1 − p0 and v = p2 − p0, and their derivatives with respect to
/// the triangle's 9 coordinates. They are the invariants both kernels use for
/// the undeformed triangle (and the membrane also for the deformed one).

#include <cmath>

#include "stencil.h"

namespace shellnewton::kernels {

struct Gram {
  Vec3 entries;        ///< (a, b, c)
  double det;          ///< a c − b², computed as |u × v|²: accurate for thin triangles
  Mat<3, 9> jacobian;  ///< ∂(a, b, c)/∂(p0, p1, p2)

  /// @param[in] p  9 coordinates p0, p1, p2
  explicit Gram(const Vec<9>& p) {
    const Vec3 u = p.segment<3>(3) - p.head<3>(), v = p.tail<3>() - p.head<3>();
    entries << u.dot(u), u.dot(v), v.dot(v);
    det = u.cross(v).squaredNorm();  // a c − b² cancels catastrophically when u ∥ v
    jacobian.block<1, 3>(0, 3) = 2.0 * u.transpose();
    jacobian.block<1, 3>(0, 6).setZero();
    jacobian.block<1, 3>(1, 3) = v.transpose();
    jacobian.block<1, 3>(1, 6) = u.transpose();
    jacobian.block<1, 3>(2, 3).setZero();
    jacobian.block<1, 3>(2, 6) = 2.0 * v.transpose();
    // Translation invariance: the p0 columns are minus the sum of the others.
    jacobian.block<3, 3>(0, 0) = -jacobian.block<3, 3>(0, 3) - jacobian.block<3, 3>(0, 6);
  }

  /// Σ_g w_g ∂²g/∂p² for weights w = (w_a, w_b, w_c): the Gram entries are
  /// quadratic, so this is a 3 by 3 vertex matrix times the identity.
  static Mat<9, 9> weighted_hessian(const Vec3& w) {
    const Mat3 vertex = vertex_weights(w);
    Mat<9, 9> h = Mat<9, 9>::Zero();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) h.block<3, 3>(3 * i, 3 * j).diagonal().setConstant(vertex(i, j));
    return h;
  }

  /// The 3 by 3 vertex matrix V of weighted_hessian: block (i, j) is V(i, j) I.
  static Mat3 vertex_weights(const Vec3& w) {
    const Vec3 cu(-1, 1, 0), cv(-1, 0, 1);  // u and v as combinations of p0, p1, p2
    return 2.0 * w[0] * cu * cu.transpose() + w[1] * (cu * cv.transpose() + cv * cu.transpose()) +
           2.0 * w[2] * cv * cv.transpose();
  }

  /// vertex_weights(w) projected onto the semidefinite matrices (the nearest
  /// in the Frobenius norm; itself, bit for bit, when it is semidefinite). V
  /// vanishes on (1, 1, 1): in an orthonormal basis Q of the plane normal to
  /// it V = Q B Qᵀ with a 2 by 2 B, whose projection has a closed form, so no
  /// iterative eigensolver is needed.
  static Mat3 projected_vertex_weights(const Vec3& w) {
    // Q = [(−1, 1, 0)/√2, (−1, −1, 2)/√6]; u = √2 q₁, v = q₁/√2 + (3/√6) q₂, so with
    // R = [[√2, 1/√2], [0, 3/√6]] and the weights' 2 by 2 form F, B = R F Rᵀ.
    const double r00 = std::sqrt(2.0), r01 = std::sqrt(0.5), r11 = 3.0 / std::sqrt(6.0);
    const double f00 = 2.0 * w[0], f01 = w[1], f11 = 2.0 * w[2];
    const double b00 = r00 * r00 * f00 + 2.0 * r00 * r01 * f01 + r01 * r01 * f11;
    const double b01 = r11 * (r00 * f01 + r01 * f11), b11 = r11 * r11 * f11;
    const double half_trace = 0.5 * (b00 + b11), radius = std::hypot(0.5 * (b00 - b11), b01);
    const double low = half_trace - radius, high = half_trace + radius;
    if (low >= 0.0) return vertex_weights(w);
    if (high <= 0.0) return Mat3::Zero();
    // One positive eigenvalue: B₊ = high v vᵀ = high (B − low I) / (high − low).
    const double scale = high / (high - low);
    Eigen::Matrix2d positive;
    positive << scale * (b00 - low), scale * b01, scale * b01, scale * (b11 - low);
    Eigen::Matrix<double, 3, 2> q;
    q << -std::sqrt(0.5), -1.0 / std::sqrt(6.0), std::sqrt(0.5), -1.0 / std::sqrt(6.0), 0.0, 2.0 / std::sqrt(6.0);
    return q * positive * q.transpose();
  }
};

}  // namespace shellnewton::kernels
