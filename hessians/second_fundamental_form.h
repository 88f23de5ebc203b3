#pragma once
/// @file
/// The discrete second fundamental form of one face (paper §6, docs/model.md):
///   II_k = 2 (N_{k+1} − N_{k+2}) · e_k,   e_k = q_{k+2} − q_{k+1}  (indices mod 3),
/// with edge normals N_i = (n + n'_i) / |n + n'_i| (n the face's unit normal,
/// n'_i the neighbour's across edge i) and N_i = n on a boundary edge.
/// With counter-clockwise faces and outward normals a sphere has II > 0.

#include "stencil.h"

namespace shellnewton::kernels {

/// II of the face of stencil `q` (18 coordinates, see stencil.h) and, if
/// `jacobian` is not null, its 3 by 18 Jacobian (row k = ∂II_k/∂q).
Vec3 second_fundamental_form(const Vec<18>& q, const NeighborMask& mask, Mat<3, 18>* jacobian);

/// min_i |n + n'_i| over the face's interior edges (2 where it has none):
/// 2 cos(θ/2) for the largest dihedral angle θ between the face's normal and
/// a neighbour's. It falls to 0 where two faces fold onto each other, and
/// there N_i is undefined and ∂N_i/∂q grows like 1 / |n + n'_i| (see
/// docs/folds.md).
double min_edge_normal_sum(const Vec<18>& q, const NeighborMask& mask);

/// The 18 by 18 Hessian of Σ_k α_k II_k with respect to the stencil.
/// The weighted form is what assembly needs and costs one Hessian, not three.
Mat<18, 18> second_fundamental_form_hessian(const Vec<18>& q, const NeighborMask& mask, const Vec3& alpha);
/// The same with only the vertex blocks (a, b), a <= b, filled (the rest is
/// zero): half the work, for assembly into an upper triangle.
Mat<18, 18> second_fundamental_form_hessian_upper(const Vec<18>& q, const NeighborMask& mask, const Vec3& alpha);

}  // namespace shellnewton::kernels
