#pragma once
/// @file
/// The membrane term of one triangle (paper eqs. 8, 12, 13; docs/model.md):
///   W = |T̄| · ( μ/2 tr A + λ/4 det A − (2μ+λ)/4 log det A − μ − λ/4 ),
/// with tr A = tr(Ḡ⁻¹G), det A = det G / det Ḡ, Ḡ and G the Gram matrices of
/// the edges q1 − q0, q2 − q0 of the undeformed and the deformed triangle.

#include "density.h"
#include "gram.h"
#include "stencil.h"

namespace shellnewton::kernels {

/// W with its derivatives in the six invariants (ā, b̄, c̄, a, b, c): the Gram
/// entries of the undeformed and the deformed triangle (see gram.h); the
/// Hessian is filled only `with_hessian`. Both determinants must be > 0.
Density membrane_density(const Gram& undeformed, const Gram& deformed, double lambda, double mu, bool with_hessian);
/// The value of membrane_density alone.
double membrane_density_value(const Gram& undeformed, const Gram& deformed, double lambda, double mu);

/// Strain measures of the deformed triangle against the undeformed one.
struct MembraneStrain {
  double trace;        ///< tr A
  double determinant;  ///< det A = |T|² / |T̄|²
  double area;         ///< |T̄|
};

/// @param[in] x  18 coordinates: undeformed p̄0, p̄1, p̄2, then deformed p0, p1, p2
MembraneStrain membrane_strain(const Vec<18>& x);

/// W for one triangle. Fills the gradient and the full 18 by 18 Hessian
/// (undeformed–undeformed, deformed–deformed and mixed blocks) when not null.
/// Returns +∞ (outputs untouched) when det A <= 0 or |T̄| = 0.
/// @param[in] x  18 coordinates: undeformed p̄0, p̄1, p̄2, then deformed p0, p1, p2
double membrane_energy(const Vec<18>& x, double lambda, double mu, Vec<18>* gradient,
                       Mat<18, 18>* hessian);

}  // namespace shellnewton::kernels
