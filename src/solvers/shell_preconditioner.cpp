#include "solvers/shell_preconditioner.h"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <shellnewton/errors.h>

#include "solvers/rigid_modes.h"

namespace shellnewton::detail {
namespace {

// Shifts start from (and grow by at least) this fraction of a block's largest
// |diagonal entry|: a shift below it would not change the factor measurably.
constexpr double kMinRelativeShift = 1e-8;
constexpr int kMaxShiftIncreases = 40;

// Orthonormal columns spanning the columns of `basis` (of full column rank).
Eigen::MatrixXd orthonormal_columns(const Eigen::MatrixXd& basis) {
  if (basis.cols() == 0) return Eigen::MatrixXd(basis.rows(), 0);
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(basis);
  return qr.householderQ() * Eigen::MatrixXd::Identity(basis.rows(), basis.cols());
}

// Orthonormal columns spanning the infinitesimal rigid motions of the points
// p_j = v.segment<3>(3j): the translations e_c and the rotations e_c × (p_j − centroid).
Eigen::MatrixXd rigid_modes(const Eigen::Ref<const Eigen::VectorXd>& v) {
  const Eigen::Index points = v.size() / 3;
  const auto positions = Eigen::Map<const Eigen::Matrix<double, 3, Eigen::Dynamic>>(v.data(), 3, points);
  const Eigen::Vector3d centroid = positions.rowwise().mean();
  Eigen::MatrixXd modes = Eigen::MatrixXd::Zero(v.size(), 6);
  for (Eigen::Index j = 0; j < points; ++j) {
    const Eigen::Vector3d p = positions.col(j) - centroid;
    for (int c = 0; c < 3; ++c) {
      modes(3 * j + c, c) = 1.0;
      modes.block<3, 1>(3 * j, 3 + c) = Eigen::Vector3d::Unit(c).cross(p);
    }
  }
  return orthonormal_columns(modes);
}

}  // namespace

SymmetricProduct::SymmetricProduct(const Eigen::SparseMatrix<double>& upper_pattern)
    : upper_nonzeros_(upper_pattern.nonZeros()) {
  SHELLNEWTON_CHECK(upper_pattern.isCompressed());
  // Number the upper entries 1, 2, … (exact in double): the full matrix then
  // carries, in each entry, the number of the upper entry it copies.
  Eigen::SparseMatrix<double> numbered = upper_pattern;
  for (Eigen::Index k = 0; k < numbered.nonZeros(); ++k) numbered.valuePtr()[k] = static_cast<double>(k + 1);
  full_ = numbered.selfadjointView<Eigen::Upper>();
  full_.makeCompressed();
  source_.resize(static_cast<std::size_t>(full_.nonZeros()));
  for (Eigen::Index k = 0; k < full_.nonZeros(); ++k) source_[k] = static_cast<int>(full_.valuePtr()[k]) - 1;
}

void SymmetricProduct::set_values(const Eigen::SparseMatrix<double>& upper) {
  SHELLNEWTON_CHECK(upper.isCompressed() && upper.nonZeros() == upper_nonzeros_);
  const double* values = upper.valuePtr();
  for (std::size_t k = 0; k < source_.size(); ++k) full_.valuePtr()[k] = values[source_[k]];
}

void SymmetricProduct::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y, int threads) const {
  const Eigen::Index n = full_.cols();
  y.resize(n);
  const int* outer = full_.outerIndexPtr();
  const int* inner = full_.innerIndexPtr();
  const double* values = full_.valuePtr();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (Eigen::Index j = 0; j < n; ++j) {
    double sum = 0.0;
    for (int k = outer[j]; k < outer[j + 1]; ++k) sum += values[k] * x[inner[k]];
    y[j] = sum;
  }
}

ShellPreconditioner::ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern,
                                         int shells, bool rigid_modes)
    : kind_(kind), project_rigid_modes_(rigid_modes) {
  SHELLNEWTON_CHECK(shells >= 1 && upper_pattern.cols() % shells == 0 && upper_pattern.isCompressed());
  block_size_ = upper_pattern.cols() / shells;
  blocks_.resize(static_cast<std::size_t>(shells));
  const int* outer = upper_pattern.outerIndexPtr();
  const int* inner = upper_pattern.innerIndexPtr();
  for (int s = 0; s < shells; ++s) {
    Block& block = blocks_[s];
    const Eigen::Index offset = s * block_size_;
    // The entries of the block's columns in its rows (the rest is the coupling to shell s − 1).
    Eigen::VectorXi counts = Eigen::VectorXi::Zero(block_size_);
    for (Eigen::Index j = 0; j < block_size_; ++j)
      for (int k = outer[offset + j]; k < outer[offset + j + 1]; ++k) counts[j] += inner[k] >= offset;
    block.upper.resize(block_size_, block_size_);
    block.upper.reserve(counts);
    for (Eigen::Index j = 0; j < block_size_; ++j)
      for (int k = outer[offset + j]; k < outer[offset + j + 1]; ++k)
        if (inner[k] >= offset) {
          block.upper.insert(inner[k] - offset, j) = 0.0;
          block.source.push_back(k);
        }
    block.upper.makeCompressed();
    if (kind_ != PreconditionerKind::kDiagonal) {
      // One ordering for all shells (the blocks share their pattern): the
      // time coupling compares the factors of neighbouring shells.
      block.factor = std::make_unique<SparseCholesky>();
      if (s == 0)
        block.factor->analyze(block.upper, SparseCholesky::Ordering::kNestedDissection);
      else
        block.factor->analyze_like(*blocks_[0].factor);
    }
  }
  // (T/2)⁻¹ = 2 T⁻¹, with (T⁻¹)_ij = min(i, j) (S + 1 − max(i, j)) / (S + 1) for i, j = 1..S.
  time_coupling_.resize(shells, shells);
  for (int i = 1; i <= shells; ++i)
    for (int j = 1; j <= shells; ++j)
      time_coupling_(i - 1, j - 1) = 2.0 * std::min(i, j) * (shells + 1 - std::max(i, j)) / (shells + 1);
}

ShellPreconditioner::ShellPreconditioner(PreconditionerKind kind, const PathEnergy& path)
    : ShellPreconditioner(kind, path.hessian_pattern(), path.steps() - 1, true) {
  path_ = &path;
}

ShellPreconditioner::~ShellPreconditioner() = default;

bool ShellPreconditioner::update(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, int threads,
                                 long& factorizations) {
  int failures = 0;
  long attempts = 0;
  const int shells = static_cast<int>(blocks_.size());
  const SerialBlas serial_blas;  // the blocks are factorised in parallel, and their supernodes are small
  std::vector<Eigen::MatrixXd> bases;
  if (path_) bases = rigid_mode_bases(*path_, x);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : failures, attempts)
  for (int s = 0; s < shells; ++s) {
    Block& block = blocks_[s];
    for (std::size_t k = 0; k < block.source.size(); ++k) block.upper.valuePtr()[k] = upper.valuePtr()[block.source[k]];
    if (path_)
      block.rigid_modes = orthonormal_columns(bases[static_cast<std::size_t>(s)]);
    else if (project_rigid_modes_)
      block.rigid_modes = rigid_modes(x.segment(s * block_size_, block_size_));
    failures += !update_block(block, attempts);
  }
  factorizations += attempts;
  return failures == 0;
}

// Shift rule: the first τ of τ₀, 4τ₀, 16τ₀, … (each at least β = 1e-8 ·
// max |diag|) for which block + τI has a Cholesky factor, where τ₀ is a
// quarter of the block's previous shift, floored to 0 (fixed vertices: the
// blocks are usually definite) or to β (no fixed vertices: the translations
// are exact null vectors of every block, so τ = 0 would factor a singular
// matrix on round-off pivots).
bool ShellPreconditioner::update_block(Block& block, long& factorizations) {
  const Eigen::VectorXd diagonal = block.upper.diagonal();
  const double beta = kMinRelativeShift * std::max(diagonal.cwiseAbs().maxCoeff(), 1e-300);
  if (kind_ == PreconditionerKind::kDiagonal) {
    block.inverse_diagonal = diagonal.cwiseAbs().cwiseMax(beta).cwiseInverse();
    block.shift = 0.0;
    return true;
  }
  double shift = block.shift / 4;
  if (shift < beta) shift = block.rigid_modes.cols() > 0 ? beta : 0.0;
  for (int attempt = 0; attempt < kMaxShiftIncreases; ++attempt) {
    ++factorizations;
    if (block.factor->factorize(block.upper, shift)) {
      block.shift = shift;
      return true;
    }
    shift = std::max(4 * shift, beta);
  }
  return false;
}

void ShellPreconditioner::project(Eigen::Ref<Eigen::VectorXd> v, const Block& block) const {
  if (block.rigid_modes.cols() > 0) v -= block.rigid_modes * (block.rigid_modes.transpose() * v);
}

void ShellPreconditioner::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const {
  z.resize(r.size());
  const SerialBlas serial_blas;  // the block solves run in parallel
  if (kind_ == PreconditionerKind::kTimeCoupled) return apply_time_coupled(r, z, threads);
  const int shells = static_cast<int>(blocks_.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int s = 0; s < shells; ++s) {
    const Block& block = blocks_[s];
    Eigen::VectorXd residual = r.segment(s * block_size_, block_size_);
    project(residual, block);
    auto out = z.segment(s * block_size_, block_size_);
    if (kind_ != PreconditionerKind::kDiagonal)
      out = block.factor->solve(residual);
    else
      out = block.inverse_diagonal.cwiseProduct(residual);
    project(out, block);
  }
}

// z = L⁻ᵀ ((T/2)⁻¹ ⊗ I) L⁻¹ r with L = diag(L̃_k), L̃_k = P_kᵀ L_k the permuted factor
// of shell k (P_k (H_kk + τ_k I) P_kᵀ = L_k L_kᵀ): the shells' mixing acts on
// the factor coordinates, in which the near-identity steps M_{k−1} ≈ M_k
// give H_{k,k±1} ≈ −½ L̃_k L̃_{k±1}ᵀ (∂₁∂₂W ≈ −∂₂²W ≈ −∂₁²W for W near its minimum).
void ShellPreconditioner::apply_time_coupled(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const {
  const int shells = static_cast<int>(blocks_.size());
  Eigen::MatrixXd coordinates(block_size_, shells), mixed(block_size_, shells);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int s = 0; s < shells; ++s) {
    const Block& block = blocks_[s];
    Eigen::VectorXd residual = r.segment(s * block_size_, block_size_);
    project(residual, block);
    coordinates.col(s) = block.factor->lower_solve(residual);
  }
  mixed.noalias() = coordinates * time_coupling_;  // symmetric: column s = Σ_t C_st coordinates_t
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int s = 0; s < shells; ++s) {
    const Block& block = blocks_[s];
    auto out = z.segment(s * block_size_, block_size_);
    out = block.factor->upper_solve(mixed.col(s));
    project(out, block);
  }
}

}  // namespace shellnewton::detail
