#pragma once
/// @file
/// The path energy E[M_1, …, M_{K−1}] = K Σ_k W[M_{k−1}, M_k] (paper eq. 11) over
/// the free unknowns, with its gradient and exact sparse Hessian.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <vector>

namespace shellnewton {

/// The path energy of a discrete path M_0 = start, …, M_K = end with the
/// interior shells free. Fixed vertices keep, in every shell, their linear
/// interpolation between start and end, and are not unknowns.
///
/// Unknowns x: shell-major, then free vertex (ascending original index), then
/// xyz: x[3 (f (k−1) + j) + c] is coordinate c of the j-th free vertex in
/// shell k (f free vertices). Evaluation is thread-safe for distinct
/// PathEnergy objects; one object evaluates with `threads()` OpenMP threads.
class PathEnergy {
 public:
  /// Validates everything (material, steps >= 1, fixed indices in range) and
  /// throws InputError on bad input. `topology` must belong to start and end.
  PathEnergy(Topology topology, Vertices start, Vertices end, int steps, Material material,
             std::vector<int> fixed_vertices = {});
  ~PathEnergy();
  PathEnergy(PathEnergy&&) noexcept;
  PathEnergy& operator=(PathEnergy&&) noexcept;

  int steps() const;
  int num_vertices() const;
  int num_free_vertices() const;
  Eigen::Index num_unknowns() const;  ///< 3 · free vertices · (K−1)
  const Topology& topology() const;
  const Material& material() const;
  const std::vector<int>& fixed_vertices() const;

  void set_threads(int threads);  ///< >= 1; default: OpenMP's default
  int threads() const;

  /// The fold barrier δ (docs/folds.md). Where two adjacent faces fold onto
  /// each other (n + n' → 0) the paper's edge normal N_e = (n + n')/|n + n'|
  /// is undefined and the bending gradient grows like 1/|n + n'|. With δ > 0
  /// (and η > 0), E, its gradient and Hessian are +∞ at any path with an
  /// interior edge of a free shell where |n + n'| < δ, as at a collapsed
  /// triangle, so that line searches and trust regions treat a fold as the
  /// boundary of the domain; elsewhere E is unchanged. 0 (the default) is the
  /// paper's energy; solve() sets SolverOptions::fold_barrier for its run.
  void set_fold_barrier(double threshold);  ///< 0 <= threshold < 2
  double fold_barrier() const;
  /// min |n + n'| over the interior edges of the free shells at x (2 if there are none).
  double min_edge_normal_sum(const Eigen::VectorXd& x) const;

  /// The linear interpolation of start and end (the paper's initialisation).
  Eigen::VectorXd linear_interpolation() const;
  /// All K+1 shells of the path with interior unknowns x.
  std::vector<Vertices> shells(const Eigen::VectorXd& x) const;
  /// The unknowns of a path given as K+1 shells (their free vertices).
  Eigen::VectorXd unknowns(const std::vector<Vertices>& shells) const;

  /// E(x); +∞ when a deformed triangle of some step collapses (det A <= 0).
  /// @param[out] step_terms  optional: the terms of W[M_{k−1}, M_k] for k = 1..K
  double energy(const Eigen::VectorXd& x, std::vector<EnergyTerms>* step_terms = nullptr) const;
  /// E(x) and ∇E(x). Returns +∞ (gradient unspecified) outside the domain.
  double gradient(const Eigen::VectorXd& x, Eigen::VectorXd& grad) const;
  /// E(x), optionally ∇E(x), and the exact Hessian as its upper triangle
  /// (column-major, diagonal included) in the fixed pattern hessian_pattern().
  /// Returns +∞ (outputs unspecified) outside the domain.
  double hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper,
                 Eigen::VectorXd* grad = nullptr) const;
  /// hessian() with a positive semidefinite approximation of the Hessian, in
  /// the same pattern, for Newton steps far from a minimiser. Each element's
  /// Hessian is Jᵀ (∂²W/∂z²) J plus the invariants' curvature weighted by
  /// ∂W/∂z (z: the Gram entries and the II differences). Here the density
  /// Hessians ∂²W/∂z² (membrane and bending, 6 by 6 each) and the Gram
  /// curvature weights (3 by 3 per triangle) are replaced by their nearest
  /// semidefinite matrices (negative eigenvalues set to 0), and the curvature
  /// of II, weighted by ∂W_bend/∂Δ of either sign, is left out. Where every
  /// piece is already semidefinite and ∂W_bend/∂Δ = 0 (e.g. on a path that
  /// does not deform) it equals hessian() up to round-off. The Newton
  /// backend (src/solvers/newton.cpp) steps with it far from a minimiser.
  double projected_hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper,
                           Eigen::VectorXd* grad = nullptr) const;
  /// The sparsity pattern of the Hessian's upper triangle (values zero). It
  /// is the same for every x, so factorisations can reuse their ordering.
  /// Built on the first call and kept (12 bytes per entry).
  const Eigen::SparseMatrix<double>& hessian_pattern() const;
  /// The number of entries of that pattern (without building it).
  Eigen::Index hessian_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shellnewton
