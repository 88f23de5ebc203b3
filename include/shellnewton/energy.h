#pragma once
/// @file
/// The discrete deformation energy W[M̄, M] = W_mem + η W_bend (docs/model.md;
/// Heeren, Rumpf, Wardetzky, Wirth 2012, eqs. 8, 12–15) for one pair of
/// shells with the same connectivity.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <shellnewton/mesh.h>

namespace shellnewton {

/// Material parameters: Lamé constants λ, μ of the membrane term and the
/// bending weight η (≈ squared thickness).
struct Material {
  double lambda = 1.0;  ///< resistance to area change, > 0
  double mu = 1.0;      ///< resistance to length change, > 0
  double eta = 1e-3;    ///< bending weight, >= 0

  /// Throws InputError naming the first invalid parameter (non-finite, λ <= 0, μ <= 0, η < 0).
  void validate() const;
};

/// The two terms of W, bending not multiplied by η.
struct EnergyTerms {
  double membrane = 0.0;  ///< W_mem[M̄, M] = Σ W_mem(A) |T̄|
  double bending = 0.0;   ///< W_bend[M̄, M] = Σ ‖B − B̄‖_F² |T̄|
  /// W_mem + η W_bend; with η = 0 the bending term is not part of the model
  /// (so an infinite bending value of a collapsed face cannot make it NaN).
  double total(double eta) const { return eta == 0.0 ? membrane : membrane + eta * bending; }
};

/// Per-face quantities of one pair (the face properties of a solve's shells, README "Output").
struct FaceQuantities {
  Eigen::VectorXd w_mem;   ///< W_mem(A_T) |T̄|
  Eigen::VectorXd w_bend;  ///< ‖Q_T‖_F² |T̄| (not multiplied by η)
  Eigen::VectorXd det_a;   ///< det A_T = |T|² / |T̄|²
  Eigen::VectorXd tr_a;    ///< tr A_T
};

/// W[M̄, M] by terms. A collapsed deformed triangle (det A <= 0) makes the
/// membrane term +∞; the result is never NaN for finite input.
/// @param[in] undeformed  #V by 3 positions of M̄
/// @param[in] deformed    #V by 3 positions of M
/// @param[out] per_face   optional per-face quantities
EnergyTerms deformation_energy(const Topology& topology, const Material& material,
                               const Vertices& undeformed, const Vertices& deformed,
                               FaceQuantities* per_face = nullptr);

/// Derivatives of W = W_mem + η W_bend with respect to both arguments.
/// Unknowns are ordered (x0, y0, z0, x1, ...) in each shell.
struct PairDerivatives {
  Eigen::VectorXd grad_undeformed;                 ///< ∂W/∂M̄ (3#V)
  Eigen::VectorXd grad_deformed;                   ///< ∂W/∂M  (3#V)
  Eigen::SparseMatrix<double> hess_undeformed;     ///< ∂²W/∂M̄² (3#V by 3#V, full)
  Eigen::SparseMatrix<double> hess_deformed;       ///< ∂²W/∂M²  (3#V by 3#V, full)
  Eigen::SparseMatrix<double> hess_mixed;          ///< ∂²W/∂M̄∂M: rows M̄, columns M
};

/// W with its gradients and (when `with_hessian`) its Hessian blocks.
/// Returns W; returns +∞ (and leaves `out` unspecified) outside the domain.
double deformation_energy_derivatives(const Topology& topology, const Material& material,
                                      const Vertices& undeformed, const Vertices& deformed,
                                      PairDerivatives& out, bool with_hessian = true);

}  // namespace shellnewton
