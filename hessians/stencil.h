#pragma once
/// @file
/// Fixed-size types shared by the per-element kernels.
///
/// A *face stencil* is the 6 vertices one face's bending term depends on:
/// slots 0, 1, 2 are the face's vertices (counter-clockwise), slot 3 + i the
/// vertex opposite edge i across the neighbouring face (edge i joins vertices
/// i+1 and i+2, mod 3). On a boundary edge slot 3 + i is absent: its
/// coordinates are ignored and its derivatives are zero.
/// Coordinates of a stencil are stored vertex by vertex: entry 3 s + c is
/// coordinate c of slot s.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace shellnewton::kernels {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
template <int N>
using Vec = Eigen::Matrix<double, N, 1>;
template <int R, int C>
using Mat = Eigen::Matrix<double, R, C>;

/// Which of the three neighbour slots of a face stencil are present.
struct NeighborMask {
  bool present[3] = {true, true, true};
};

/// The cross-product matrix: cross(v) * w == v.cross(w).
inline Mat3 cross_matrix(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

}  // namespace shellnewton::kernels
