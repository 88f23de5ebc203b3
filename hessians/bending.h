#pragma once
/// @file
/// The bending term of one face (paper eqs. 14, 15; docs/model.md):
///   W = ‖B − B̄‖_F² |T̄|,   B = 1/(8|T̄|²) Σ_i (II_j + II_k − II_i) t̄_i ⊗ t̄_i,
/// B̄ likewise with the undeformed ĪI. Since t̄_i · t̄_l = ē_i · ē_l, with
/// c_i = Δ_j + Δ_k − Δ_i (Δ = II − ĪI) this is
///   W = Σ_il c_i c_l (ē_i·ē_l)² / (64 |T̄|³),
/// a quadratic form in Δ whose matrix depends on the undeformed Gram entries.

#include "density.h"
#include "gram.h"
#include "stencil.h"

namespace shellnewton::kernels {

/// W with its derivatives in the six invariants (ā, b̄, c̄, Δ_0, Δ_1, Δ_2): the undeformed
/// Gram entries (see gram.h) and the differences Δ_k = II_k − ĪI_k.
/// The Hessian is filled only `with_hessian`.
Density bending_density(const Gram& undeformed, const Vec3& ii_difference, bool with_hessian);
/// The value of bending_density alone.
double bending_density_value(const Gram& undeformed, const Vec3& ii_difference);

/// W for the face of two stencils (see stencil.h) with the same mask. Fills
/// the gradient and the full 36 by 36 Hessian when not null; unknowns are the
/// undeformed stencil (0..17) then the deformed stencil (18..35).
/// Returns +∞ (outputs untouched) when a triangle of the stencil degenerates.
double bending_energy(const Vec<18>& undeformed, const Vec<18>& deformed, const NeighborMask& mask,
                      Vec<36>* gradient, Mat<36, 36>* hessian);

}  // namespace shellnewton::kernels
