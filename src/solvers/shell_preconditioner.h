#pragma once
// The linear algebra of the newton-cg backend on the path Hessian, whose
// unknowns are shell-major (x[3(f(k−1)+j)+c]: f free vertices per shell):
// the product with the Hessian from its upper triangle, and the
// preconditioner: one sparse Cholesky factor (CHOLMOD, one shared ordering)
// per interior shell's diagonal block, coupled in time (the default) or as
// block Jacobi, or the plain diagonal, the baseline they are measured
// against; each combined with the projection that removes each shell's
// rigid motions when there are no fixed vertices.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "solvers/monitor.h"

namespace shellnewton::detail {

/// y = H x for the symmetric H given by its upper triangle (CSC) in a fixed
/// pattern: the full matrix is kept, so that rows are independent and the
/// product runs in parallel without write conflicts.
class SymmetricProduct {
 public:
  explicit SymmetricProduct(const Eigen::SparseMatrix<double>& upper_pattern);
  /// Takes the values of `upper` (same pattern as at construction).
  void set_values(const Eigen::SparseMatrix<double>& upper);
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& y, int threads) const;

 private:
  Eigen::SparseMatrix<double> full_;  // column j read as row j (symmetric)
  std::vector<int> source_;           // the upper triangle's value index of each entry of full_
  Eigen::Index upper_nonzeros_;
};

enum class PreconditionerKind {
  /// The shell blocks' factors L_k L_kᵀ = H_kk + τ_k I coupled in time:
  /// M = L (T/2 ⊗ I) Lᵀ, L = diag(L_k), T = tridiag(−1, 2, −1) over the shells.
  kTimeCoupled,
  kShellBlocks,  ///< block Jacobi: M = diag(H_kk + τ_k I), the shifted shell blocks
  kDiagonal,     ///< |diagonal| floored to β = 1e-8 · max |diagonal| per shell (the baseline)
};

/// z = P M⁻¹ P r, with M block diagonal over the shells and P the orthogonal
/// projection onto the complement of the shells' rigid motions (P = I with
/// fixed vertices). The block pattern is analysed once.
class ShellPreconditioner {
 public:
  /// `rigid_modes`: project out the 6 rigid motions of every shell.
  ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern, int shells,
                      bool rigid_modes);
  /// For the path energy `path` (its Hessian pattern and interior shells):
  /// projects out the rigid modes its fixed vertices leave each shell
  /// (rigid_modes.h: 6, 3, 1 or none). `path` must outlive this.
  ShellPreconditioner(PreconditionerKind kind, const PathEnergy& path);
  ~ShellPreconditioner();

  /// Builds M from the Hessian `upper` at the iterate x (also the rigid
  /// modes of its shells). Returns false when a block could not be made
  /// positive definite. `factorizations` counts the attempts, failed included.
  bool update(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, int threads, long& factorizations);
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const;
  /// τ_k of shell k's block in the last update (0 for kDiagonal).
  double shift(int shell) const { return blocks_[static_cast<std::size_t>(shell)].shift; }

 private:
  struct Block {
    Eigen::SparseMatrix<double> upper;  // the diagonal block's upper triangle
    std::vector<int> source;            // the path Hessian's value index of each entry
    std::unique_ptr<SparseCholesky> factor;
    Eigen::VectorXd inverse_diagonal;   // kDiagonal
    double shift = 0.0;                 // the last shift (factor kinds)
    Eigen::MatrixXd rigid_modes;        // orthonormal columns (empty without projection)
  };
  bool update_block(Block& block, long& factorizations);
  void project(Eigen::Ref<Eigen::VectorXd> v, const Block& block) const;
  void apply_time_coupled(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const;

  PreconditionerKind kind_;
  bool project_rigid_modes_;
  const PathEnergy* path_ = nullptr;  // set: the modes by rigid_modes.h
  Eigen::Index block_size_ = 0;
  std::vector<Block> blocks_;
  Eigen::MatrixXd time_coupling_;  // kTimeCoupled: (T/2)⁻¹
};

/// The newton-cg backend with a chosen preconditioner (the baseline
/// comparison of tests and benchmarks); minimize_newton_cg uses kTimeCoupled.
void minimize_newton_cg(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x,
                        PreconditionerKind preconditioner);

}  // namespace shellnewton::detail
