#pragma once
/// @file
/// The nearest positive semidefinite matrix (in the Frobenius norm) to a
/// small symmetric one: its eigen-decomposition with the negative
/// eigenvalues set to zero. PathEnergy::projected_hessian applies it to the
/// per-element second derivatives so that their sum is semidefinite.

#include <Eigen/Eigenvalues>

#include "stencil.h"

namespace shellnewton::kernels {

/// `m` itself when it is already semidefinite (bit for bit), else its projection.
template <int N>
Mat<N, N> psd_projection(const Mat<N, N>& m) {
  const Eigen::SelfAdjointEigenSolver<Mat<N, N>> eigen(m);
  if (eigen.eigenvalues()[0] >= 0.0) return m;
  return eigen.eigenvectors() * eigen.eigenvalues().cwiseMax(0.0).asDiagonal() * eigen.eigenvectors().transpose();
}

}  // namespace shellnewton::kernels
