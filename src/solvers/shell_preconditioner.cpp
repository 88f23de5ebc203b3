#include "solvers/shell_preconditioner.h"

#include <omp.h>

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <memory>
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
  SHELLNEWTON_CHECK(upper_pattern.isCompressed() && upper_pattern.rows() == upper_pattern.cols());
}

void SymmetricProduct::set_values(const Eigen::SparseMatrix<double>& upper) {
  SHELLNEWTON_CHECK(upper.isCompressed() && upper.nonZeros() == upper_nonzeros_);
  if (upper_ && upper.cols() != upper_->cols()) splits_.clear();
  upper_ = &upper;
}

const SymmetricProduct::Split& SymmetricProduct::split(int threads) const {
  const int count = std::max(threads, 1);
  if (splits_.size() < static_cast<std::size_t>(count)) splits_.resize(static_cast<std::size_t>(count));
  Split& s = splits_[static_cast<std::size_t>(count - 1)];
  if (!s.first_column.empty()) return s;
  const Eigen::Index n = upper_->cols();
  const auto* outer = upper_->outerIndexPtr();
  const auto* inner = upper_->innerIndexPtr();
  s.first_column.assign(static_cast<std::size_t>(count) + 1, n);
  s.first_row.assign(static_cast<std::size_t>(count), 0);
  Eigen::Index j = 0;
  for (int t = 0; t < count; ++t) {
    const double share = static_cast<double>(upper_nonzeros_) * t / count;
    while (j < n && outer[j] < share) ++j;
    s.first_column[static_cast<std::size_t>(t)] = j;
  }
  for (int t = 0; t < count; ++t) {
    Eigen::Index lowest = s.first_column[static_cast<std::size_t>(t)];
    for (Eigen::Index c = lowest; c < s.first_column[static_cast<std::size_t>(t) + 1]; ++c)
      if (outer[c] < outer[c + 1]) lowest = std::min<Eigen::Index>(lowest, inner[outer[c]]);
    s.first_row[static_cast<std::size_t>(t)] = lowest;
  }
  return s;
}

void SymmetricProduct::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y, int threads) const {
  SHELLNEWTON_CHECK(upper_ != nullptr && x.size() == upper_->cols());
  y.setZero(x.size());
  const Split& s = split(threads);
  const int count = static_cast<int>(s.first_row.size());
  buffers_.resize(static_cast<std::size_t>(count));
  const auto* outer = upper_->outerIndexPtr();
  const auto* inner = upper_->innerIndexPtr();
  const double* values = upper_->valuePtr();
#pragma omp parallel num_threads(count)
  {
    for (int t = omp_get_thread_num(); t < count; t += omp_get_num_threads()) {
      const Eigen::Index first = s.first_column[static_cast<std::size_t>(t)];
      const Eigen::Index low = s.first_row[static_cast<std::size_t>(t)];
      Eigen::VectorXd& earlier = buffers_[static_cast<std::size_t>(t)];  // rows low .. first − 1
      earlier.setZero(first - low);
      for (Eigen::Index j = first; j < s.first_column[static_cast<std::size_t>(t) + 1]; ++j) {
        const double xj = x[j];
        Eigen::Index k = outer[j], last = outer[j + 1];
        double sum = 0.0;
        if (last > k && inner[last - 1] == j) sum = values[--last] * xj;  // the diagonal
        for (; k < last && inner[k] < first; ++k) {
          sum += values[k] * x[inner[k]];
          earlier[inner[k] - low] += values[k] * xj;
        }
        for (; k < last; ++k) {
          sum += values[k] * x[inner[k]];
          y[inner[k]] += values[k] * xj;
        }
        y[j] += sum;
      }
    }
#pragma omp barrier
    for (int t = 1; t < count; ++t) {
      const Eigen::Index low = s.first_row[static_cast<std::size_t>(t)];
      const Eigen::VectorXd& earlier = buffers_[static_cast<std::size_t>(t)];
#pragma omp for schedule(static)
      for (Eigen::Index i = 0; i < earlier.size(); ++i) y[low + i] += earlier[i];
    }
  }
}

ShellPreconditioner::ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern,
                                         int shells, bool rigid_modes, double factor_budget)
    : kind_(kind), project_rigid_modes_(rigid_modes), shells_(shells) {
  SHELLNEWTON_CHECK(shells >= 1 && upper_pattern.cols() % shells == 0 && upper_pattern.isCompressed());
  block_size_ = upper_pattern.cols() / shells;
  const Eigen::Index n = block_size_;
  block_pattern_ = upper_pattern.topLeftCorner(n, n);
  block_pattern_.makeCompressed();
  block_pattern_.coeffs().setZero();
  // Every shell's block has that pattern, in the last entries of its columns.
  const int *outer = upper_pattern.outerIndexPtr(), *inner = upper_pattern.innerIndexPtr();
  const int *block_outer = block_pattern_.outerIndexPtr(), *block_inner = block_pattern_.innerIndexPtr();
  for (int s = 1; s < shells; ++s)
    for (Eigen::Index j = 0; j < n; ++j) {
      const Eigen::Index column = s * n + j, count = block_outer[j + 1] - block_outer[j];
      const Eigen::Index tail = outer[column + 1] - count;
      SHELLNEWTON_CHECK(tail >= outer[column] && (tail == outer[column] || inner[tail - 1] < s * n));
      for (Eigen::Index k = 0; k < count; ++k) SHELLNEWTON_CHECK(inner[tail + k] - s * n == block_inner[block_outer[j] + k]);
    }
  rigid_modes_.resize(static_cast<std::size_t>(shells));
  if (kind_ == PreconditionerKind::kDiagonal) {
    inverse_diagonal_.resize(static_cast<std::size_t>(shells));
  } else {
    // One ordering for all factors (the blocks share their pattern): the
    // time coupling compares the factors of neighbouring shells.
    auto analysed = std::make_unique<SparseCholesky>();
    analysed->analyze(block_pattern_, SparseCholesky::Ordering::kNestedDissection);
    const int groups = static_cast<int>(std::clamp(factor_budget / std::max(analysed->factor_bytes(), 1.0), 1.0,
                                                   static_cast<double>(shells)));
    factors_.resize(static_cast<std::size_t>(groups));
    factor_of_.resize(static_cast<std::size_t>(shells));
    for (int g = 0; g < groups; ++g) {
      Factor& factor = factors_[static_cast<std::size_t>(g)];
      factor.first = g * shells / groups;
      factor.last = (g + 1) * shells / groups;
      factor.shell = (factor.first + factor.last - 1) / 2;
      factor.cholesky = std::make_unique<SparseCholesky>();
      factor.cholesky->analyze_like(*analysed);
      for (int shell = factor.first; shell < factor.last; ++shell) factor_of_[static_cast<std::size_t>(shell)] = g;
    }
  }
  // (T/2)⁻¹ = 2 T⁻¹, with (T⁻¹)_ij = min(i, j) (S + 1 − max(i, j)) / (S + 1) for i, j = 1..S.
  time_coupling_.resize(shells, shells);
  for (int i = 1; i <= shells; ++i)
    for (int j = 1; j <= shells; ++j)
      time_coupling_(i - 1, j - 1) = 2.0 * std::min(i, j) * (shells + 1 - std::max(i, j)) / (shells + 1);
}

ShellPreconditioner::ShellPreconditioner(PreconditionerKind kind, const Eigen::SparseMatrix<double>& upper_pattern,
                                         const PathEnergy& path, double factor_budget)
    : ShellPreconditioner(kind, upper_pattern, path.steps() - 1, true, factor_budget) {
  path_ = &path;
}

ShellPreconditioner::~ShellPreconditioner() = default;

bool ShellPreconditioner::shifted() const {
  return std::any_of(factors_.begin(), factors_.end(), [](const Factor& f) { return f.shift > 0; });
}

void ShellPreconditioner::forget_shifts() {
  for (Factor& f : factors_) f.shift = 0.0;
}

double ShellPreconditioner::shift(int shell) const {
  return factors_.empty() ? 0.0 : factors_[static_cast<std::size_t>(factor_of_[static_cast<std::size_t>(shell)])].shift;
}

namespace {
// Calls body(i) for i = 0 .. count − 1: in parallel with one OpenBLAS thread
// each when there are at least as many factors as threads (small supernodes,
// see SerialBlas), else one after another, CHOLMOD on OpenBLAS's threads.
template <class Body>
void for_each_factor(int count, int threads, const Body& body) {
  if (threads > 1 && count >= threads) {
    const SerialBlas serial_blas;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int i = 0; i < count; ++i) body(i);
  } else {
    for (int i = 0; i < count; ++i) body(i);
  }
}
}  // namespace

void ShellPreconditioner::update_modes(const Eigen::VectorXd& x, int threads) {
  const Eigen::Index n = block_size_;
  std::vector<Eigen::MatrixXd> bases;
  if (path_) bases = rigid_mode_bases(*path_, x);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int s = 0; s < shells_; ++s) {
    if (path_)
      rigid_modes_[static_cast<std::size_t>(s)] = orthonormal_columns(bases[static_cast<std::size_t>(s)]);
    else if (project_rigid_modes_)
      rigid_modes_[static_cast<std::size_t>(s)] = rigid_modes(x.segment(s * n, n));
  }
}

void ShellPreconditioner::keep_factors(const Eigen::VectorXd& x, int threads) {
  SHELLNEWTON_CHECK(kind_ != PreconditionerKind::kDiagonal);
  update_modes(x, threads);
  ++kept_;
}

bool ShellPreconditioner::update(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, int threads,
                                 long& factorizations) {
  const Eigen::Index n = block_size_;
  kept_ = 0;
  update_modes(x, threads);
  if (kind_ == PreconditionerKind::kDiagonal) {
    const Eigen::VectorXd diagonal = upper.diagonal();
    for (int s = 0; s < shells_; ++s) {
      const Eigen::VectorXd d = diagonal.segment(s * n, n);
      const double beta = kMinRelativeShift * std::max(d.cwiseAbs().maxCoeff(), 1e-300);
      inverse_diagonal_[static_cast<std::size_t>(s)] = d.cwiseAbs().cwiseMax(beta).cwiseInverse();
    }
  }
  const int count = factor_count();
  std::vector<long> attempts(static_cast<std::size_t>(count), 0);
  std::vector<char> factorized(static_cast<std::size_t>(count), 0);
  const int *outer = upper.outerIndexPtr(), *block_outer = block_pattern_.outerIndexPtr();
  for_each_factor(count, threads, [&](int g) {
    Factor& factor = factors_[static_cast<std::size_t>(g)];
    Eigen::SparseMatrix<double> block = block_pattern_;
    double* values = block.valuePtr();
    for (Eigen::Index j = 0; j < n; ++j) {
      const int entries = block_outer[j + 1] - block_outer[j];
      const double* from = upper.valuePtr() + outer[factor.shell * n + j + 1] - entries;
      std::copy(from, from + entries, values + block_outer[j]);
    }
    factorized[static_cast<std::size_t>(g)] = update_factor(factor, block, attempts[static_cast<std::size_t>(g)]);
  });
  for (long a : attempts) factorizations += a;
  return std::all_of(factorized.begin(), factorized.end(), [](char ok) { return ok != 0; });
}

// Shift rule: the first τ of τ₀, 4τ₀, 16τ₀, … (each at least β = 1e-8 ·
// max |diag|) for which block + τI has a Cholesky factor, where τ₀ is a
// quarter of the block's previous shift, floored to 0 (fixed vertices: the
// blocks are usually definite) or to β (no fixed vertices: the translations
// are exact null vectors of every block, so τ = 0 would factor a singular
// matrix on round-off pivots).
bool ShellPreconditioner::update_factor(Factor& factor, const Eigen::SparseMatrix<double>& block,
                                        long& factorizations) {
  const double beta = kMinRelativeShift * std::max(block.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  bool rigid = false;  // some shell of the factor keeps rigid modes: its block is singular
  for (int s = factor.first; s < factor.last; ++s) rigid = rigid || rigid_modes_[static_cast<std::size_t>(s)].cols() > 0;
  double shift = factor.shift / 4;
  if (shift < beta) shift = rigid ? beta : 0.0;
  for (int attempt = 0; attempt < kMaxShiftIncreases; ++attempt) {
    ++factorizations;
    if (factor.cholesky->factorize(block, shift)) {
      factor.shift = shift;
      return true;
    }
    shift = std::max(4 * shift, beta);
  }
  return false;
}

void ShellPreconditioner::project(Eigen::Ref<Eigen::VectorXd> v, int shell) const {
  const Eigen::MatrixXd& modes = rigid_modes_[static_cast<std::size_t>(shell)];
  if (modes.cols() > 0) v -= modes * (modes.transpose() * v);
}

Eigen::MatrixXd ShellPreconditioner::gather(const Eigen::VectorXd& r, const Factor& factor) const {
  Eigen::MatrixXd columns(block_size_, factor.last - factor.first);
  for (int s = factor.first; s < factor.last; ++s) {
    columns.col(s - factor.first) = r.segment(s * block_size_, block_size_);
    project(columns.col(s - factor.first), s);
  }
  return columns;
}

void ShellPreconditioner::scatter(const Eigen::MatrixXd& columns, const Factor& factor, Eigen::VectorXd& z) const {
  for (int s = factor.first; s < factor.last; ++s) {
    auto out = z.segment(s * block_size_, block_size_);
    out = columns.col(s - factor.first);
    project(out, s);
  }
}

void ShellPreconditioner::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const {
  z.resize(r.size());
  if (kind_ == PreconditionerKind::kTimeCoupled) return apply_time_coupled(r, z, threads);
  if (kind_ == PreconditionerKind::kDiagonal) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int s = 0; s < shells_; ++s) {
      Eigen::VectorXd residual = r.segment(s * block_size_, block_size_);
      project(residual, s);
      auto out = z.segment(s * block_size_, block_size_);
      out = inverse_diagonal_[static_cast<std::size_t>(s)].cwiseProduct(residual);
      project(out, s);
    }
    return;
  }
  for_each_factor(factor_count(), threads, [&](int g) {
    const Factor& factor = factors_[static_cast<std::size_t>(g)];
    scatter(factor.cholesky->upper_solve(factor.cholesky->lower_solve(gather(r, factor))), factor, z);
  });
}

// z = L⁻ᵀ ((T/2)⁻¹ ⊗ I) L⁻¹ r with L = diag(L̃_k), L̃_k = P_kᵀ L_k the permuted factor
// of shell k (P_k (H_kk + τ_k I) P_kᵀ = L_k L_kᵀ; shells of a group share theirs):
// the shells' mixing acts on the factor coordinates, in which the near-identity steps
// M_{k−1} ≈ M_k give H_{k,k±1} ≈ −½ L̃_k L̃_{k±1}ᵀ (∂₁∂₂W ≈ −∂₂²W ≈ −∂₁²W for W near its minimum).
void ShellPreconditioner::apply_time_coupled(const Eigen::VectorXd& r, Eigen::VectorXd& z, int threads) const {
  Eigen::MatrixXd coordinates(block_size_, shells_);
  for_each_factor(factor_count(), threads, [&](int g) {
    const Factor& factor = factors_[static_cast<std::size_t>(g)];
    coordinates.middleCols(factor.first, factor.last - factor.first) = factor.cholesky->lower_solve(gather(r, factor));
  });
  const Eigen::MatrixXd mixed = coordinates * time_coupling_;  // symmetric: column s = Σ_t C_st coordinates_t
  coordinates.resize(0, 0);
  for_each_factor(factor_count(), threads, [&](int g) {
    const Factor& factor = factors_[static_cast<std::size_t>(g)];
    const Eigen::MatrixXd columns = mixed.middleCols(factor.first, factor.last - factor.first);
    scatter(factor.cholesky->upper_solve(columns), factor, z);
  });
}

}  // namespace shellnewton::detail
