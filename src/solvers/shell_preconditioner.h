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
/// pattern, read in place: each column j gives y_j its dot product with x
/// and adds x_j times its strict upper part to the rows above. A thread owns
/// a range of columns and writes its own rows directly; its additions to the
/// rows of earlier columns (the shell before, in a block-tridiagonal path
/// Hessian) go to a private buffer, summed in afterwards. No copy of the
/// matrix: the full symmetric matrix cost 24 bytes per upper entry more.
class SymmetricProduct {
 public:
  explicit SymmetricProduct(const Eigen::SparseMatrix<double>& upper_pattern);
  /// Uses `upper` (same pattern as at construction, every diagonal entry
  /// stored) until the next call: it must stay alive and unchanged meanwhile.
  void set_values(const Eigen::SparseMatrix<double>& upper);
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& y, int threads) const;

 private:
  const Eigen::SparseMatrix<double>* upper_ = nullptr;
  Eigen::Index upper_nonzeros_;
  // Per thread count: the column ranges (balanced by entries) and, per
  // thread, the first row its columns reach; built on first use.
  struct Split {
    std::vector<Eigen::Index> first_column, first_row;
  };
  mutable std::vector<Split> splits_;
  mutable std::vector<Eigen::VectorXd> buffers_;
  const Split& split(int threads) const;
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
///
/// Memory. A shell block's factor takes about 4 KB per unknown of the shell
/// on the 40 962-vertex icosphere (2.5 KB on the 2 562-vertex one), the whole
/// path Hessian about 1 KB per path unknown: with a factor per shell the
/// factors are 4/5 of the memory. So the factors are limited to
/// `factor_budget` bytes: when K − 1 of them do not fit, consecutive shells
/// form G groups (as many as fit, at least one) and share the factor of the
/// group's middle shell, solved for all of the group's shells in one pass.
/// The shells of one group are alike when the path is smooth in time; the
/// finger and the meshes up to the 10 242-vertex sphere keep a factor each.
class ShellPreconditioner {
 public:
  /// The default factor budget, 1 GiB.
  static constexpr double kDefaultFactorBudget = 1024.0 * 1024.0 * 1024.0;

  /// `rigid_modes`: project out the 6 rigid motions of every shell.
  ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern, int shells,
                      bool rigid_modes, double factor_budget = kDefaultFactorBudget);
  /// For the path energy `path` (`upper_pattern`: its Hessian's pattern, or a
  /// Hessian in it): projects out the rigid modes its fixed vertices leave
  /// each shell (rigid_modes.h: 6, 3, 1 or none). `path` must outlive this.
  ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern, const PathEnergy& path,
                      double factor_budget = kDefaultFactorBudget);
  ~ShellPreconditioner();

  /// Builds M from the Hessian `upper` at the iterate x (also the rigid
  /// modes of its shells). Returns false when a block could not be made
  /// positive definite. `factorizations` counts the attempts, failed included.
  bool update(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, int threads, long& factorizations);
  /// Keeps the factors of the last update and projects with the rigid modes
  /// at x: M for a nearby iterate, whose Hessian is close to theirs.
  void keep_factors(const Eigen::VectorXd& x, int threads);
  /// The keep_factors() calls since the last update: 0 when the factors are
  /// of the Hessian at the last update's point.
  int kept() const { return kept_; }
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const;
  /// τ_k of shell k's block (of its group's) in the last update (0 for kDiagonal).
  double shift(int shell) const;
  /// Whether some block was factorised with a shift τ > 0 in the last
  /// update. With fixed vertices (τ₀ floored to 0) after an update whose
  /// blocks were all unshifted, this means that block of the Hessian, and so
  /// the Hessian, is not positive definite.
  bool shifted() const;
  /// The next update starts every block's shift sequence at τ₀ = 0 (or β),
  /// not at a quarter of its last shift: for a Hessian of another kind
  /// (projected after exact), whose blocks' shifts the last ones say nothing
  /// about.
  void forget_shifts();
  /// The number of shell factors (0 for kDiagonal, else 1 .. K − 1).
  int factor_count() const { return static_cast<int>(factors_.size()); }

 private:
  struct Factor {  // one factor, shared by the shells first .. last − 1
    int first = 0, last = 0, shell = 0;  // `shell`: the one whose block is factorised
    std::unique_ptr<SparseCholesky> cholesky;
    double shift = 0.0;  // the last shift
  };
  // Factorises `block` (the factor's shell block, a copy made for the update only) with a shift.
  bool update_factor(Factor& factor, const Eigen::SparseMatrix<double>& block, long& factorizations);
  void update_modes(const Eigen::VectorXd& x, int threads);
  void project(Eigen::Ref<Eigen::VectorXd> v, int shell) const;
  // The shells' residuals r_s (projected) as the columns of a matrix, and back.
  Eigen::MatrixXd gather(const Eigen::VectorXd& r, const Factor& factor) const;
  void scatter(const Eigen::MatrixXd& columns, const Factor& factor, Eigen::VectorXd& z) const;
  void apply_time_coupled(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const;

  PreconditionerKind kind_;
  bool project_rigid_modes_;
  int shells_ = 0;
  const PathEnergy* path_ = nullptr;  // set: the modes by rigid_modes.h
  Eigen::Index block_size_ = 0;
  // The shell blocks' common pattern; a block's entries are the last ones of
  // each of its columns in the path Hessian (the rest couple to shell s − 1).
  Eigen::SparseMatrix<double> block_pattern_;
  std::vector<Factor> factors_;
  std::vector<int> factor_of_;                    // per shell: its factor
  std::vector<Eigen::VectorXd> inverse_diagonal_;  // kDiagonal, per shell
  std::vector<Eigen::MatrixXd> rigid_modes_;       // per shell: orthonormal columns (empty without projection)
  Eigen::MatrixXd time_coupling_;                  // kTimeCoupled: (T/2)⁻¹
  int kept_ = 0;
};

/// The newton-cg backend with a chosen preconditioner (the baseline
/// comparison of tests and benchmarks); minimize_newton_cg uses kTimeCoupled.
void minimize_newton_cg(SolveMonitor& monitor, const SolverOptions& options, Eigen::VectorXd& x,
                        PreconditionerKind preconditioner);

}  // namespace shellnewton::detail
