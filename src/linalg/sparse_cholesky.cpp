#include "linalg/sparse_cholesky.h"

#include <cholmod.h>
#include <unistd.h>

#include <cstdio>

#include <shellnewton/errors.h>
#include <string>

namespace shellnewton::detail {

struct SparseCholesky::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;

  Impl() {
    cholmod_start(&common);
    configure(Ordering::kAutomatic);
  }
  // CHOLMOD's defaults, then ours.
  void configure(Ordering ordering) {
    cholmod_defaults(&common);
    common.supernodal = CHOLMOD_SUPERNODAL;
    common.print = 0;
    common.error_handler = nullptr;  // failures are reported through common.status
    common.quick_return_if_not_posdef = 1;
    if (ordering == Ordering::kNestedDissection) {
      common.nmethods = 1;
      common.method[0].ordering = CHOLMOD_METIS;
    }
  }
  ~Impl() {
    if (factor) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }

  // A view of Eigen's compressed column storage: no copy.
  static cholmod_sparse view(const Eigen::SparseMatrix<double>& upper) {
    SHELLNEWTON_CHECK(upper.isCompressed() && upper.rows() == upper.cols());
    cholmod_sparse A{};
    A.nrow = A.ncol = static_cast<size_t>(upper.rows());
    A.nzmax = static_cast<size_t>(upper.nonZeros());
    A.p = const_cast<int*>(upper.outerIndexPtr());
    A.i = const_cast<int*>(upper.innerIndexPtr());
    A.x = const_cast<double*>(upper.valuePtr());
    A.stype = 1;  // symmetric, upper triangle stored
    A.itype = CHOLMOD_INT;
    A.xtype = CHOLMOD_REAL;
    A.dtype = CHOLMOD_DOUBLE;
    A.sorted = 1;
    A.packed = 1;
    return A;
  }

  // x = op⁻¹ b for op = A (sys CHOLMOD_A), L or Lᵀ (CHOLMOD_L, CHOLMOD_Lt), column by column.
  template <class Dense>
  Dense solve(int sys, const Dense& b) {
    SHELLNEWTON_CHECK(factor != nullptr && b.rows() == static_cast<Eigen::Index>(factor->n));
    cholmod_dense B{};
    B.nrow = static_cast<size_t>(b.rows());
    B.ncol = static_cast<size_t>(b.cols());
    B.nzmax = B.nrow * B.ncol;
    B.d = B.nrow;
    B.x = const_cast<double*>(b.data());
    B.xtype = CHOLMOD_REAL;
    B.dtype = CHOLMOD_DOUBLE;
    cholmod_dense* X = cholmod_solve(sys, factor, &B, &common);
    if (!X) throw InternalError("CHOLMOD solve failed (status " + std::to_string(common.status) + ")");
    Dense x = Eigen::Map<const Dense>(static_cast<const double*>(X->x), b.rows(), b.cols());
    cholmod_free_dense(&X, &common);
    return x;
  }
  const int* permutation() const { return static_cast<const int*>(factor->Perm); }
  // The error for a failed analysis or factorisation of an n by n matrix:
  // sizes past CHOLMOD's 32-bit indices and exhausted memory say so.
  [[noreturn]] void fail(const char* what, Eigen::Index n) const {
    const std::string size = std::to_string(n) + " by " + std::to_string(n);
    if (common.status == CHOLMOD_TOO_LARGE)
      throw InputError("the Cholesky factor of the " + size + " matrix would pass the 2^31 - 1 entries that "
                       "CHOLMOD's 32-bit interface addresses (" + std::to_string(common.lnz) + " predicted)");
    if (common.status == CHOLMOD_OUT_OF_MEMORY)
      throw InputError("out of memory in the CHOLMOD " + std::string(what) + " of the " + size + " matrix (" +
                       std::to_string(common.lnz) + " factor entries)");
    throw InternalError("CHOLMOD " + std::string(what) + " failed (status " + std::to_string(common.status) + ")");
  }
  // y = L⁻¹ P b and x = Pᵀ L⁻ᵀ y.
  template <class Dense>
  Dense lower_solve(const Dense& b) {
    SHELLNEWTON_CHECK(factor != nullptr && b.rows() == static_cast<Eigen::Index>(factor->n));
    const int* perm = permutation();
    Dense permuted(b.rows(), b.cols());
    for (Eigen::Index i = 0; i < b.rows(); ++i) permuted.row(i) = b.row(perm[i]);
    return solve(CHOLMOD_L, permuted);
  }
  template <class Dense>
  Dense upper_solve(const Dense& y) {
    const Dense permuted = solve(CHOLMOD_Lt, y);
    const int* perm = permutation();
    Dense x(y.rows(), y.cols());
    for (Eigen::Index i = 0; i < y.rows(); ++i) x.row(perm[i]) = permuted.row(i);
    return x;
  }
};

SparseCholesky::SparseCholesky() : impl_(std::make_unique<Impl>()) {}
SparseCholesky::~SparseCholesky() = default;

bool SparseCholesky::analysed() const { return impl_->factor != nullptr; }

void SparseCholesky::analyze(const Eigen::SparseMatrix<double>& upper, Ordering ordering) {
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  impl_->configure(ordering);
  cholmod_sparse A = Impl::view(upper);
  impl_->factor = cholmod_analyze(&A, &impl_->common);
  if (!impl_->factor || impl_->common.status < CHOLMOD_OK) impl_->fail("analysis", upper.rows());
}

void SparseCholesky::analyze_like(const SparseCholesky& analysed) {
  SHELLNEWTON_CHECK(analysed.impl_->factor != nullptr);
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  impl_->factor = cholmod_copy_factor(analysed.impl_->factor, &impl_->common);
  if (!impl_->factor)
    throw InternalError("CHOLMOD could not copy an analysis (status " + std::to_string(impl_->common.status) + ")");
  impl_->common.lnz = analysed.impl_->common.lnz;
}

bool SparseCholesky::factorize(const Eigen::SparseMatrix<double>& upper, double shift) {
  SHELLNEWTON_CHECK(impl_->factor != nullptr);
  cholmod_sparse A = Impl::view(upper);
  double beta[2] = {shift, 0.0};
  cholmod_factorize_p(&A, beta, nullptr, 0, impl_->factor, &impl_->common);
  if (impl_->common.status == CHOLMOD_NOT_POSDEF) return false;
  if (impl_->common.status < CHOLMOD_OK) impl_->fail("factorisation", upper.rows());
  return impl_->factor->minor == impl_->factor->n;
}

Eigen::VectorXd SparseCholesky::solve(const Eigen::VectorXd& b) { return impl_->solve(CHOLMOD_A, b); }

Eigen::VectorXd SparseCholesky::lower_solve(const Eigen::VectorXd& b) { return impl_->lower_solve(b); }
Eigen::VectorXd SparseCholesky::upper_solve(const Eigen::VectorXd& y) { return impl_->upper_solve(y); }
Eigen::MatrixXd SparseCholesky::lower_solve(const Eigen::MatrixXd& b) { return impl_->lower_solve(b); }
Eigen::MatrixXd SparseCholesky::upper_solve(const Eigen::MatrixXd& y) { return impl_->upper_solve(y); }

double SparseCholesky::factor_nonzeros() const { return impl_->common.lnz; }
double SparseCholesky::flop_count() const { return impl_->common.fl; }
std::string SparseCholesky::factor_does_not_fit(double limit) const {
  const bool physical = limit <= 0;
  if (physical) limit = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  const double bytes = factor_bytes();
  if (limit <= 0 || bytes <= limit) return {};
  const auto gigabytes = [](double b) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", b / 1e9);
    return std::string(text);
  };
  const std::string n = std::to_string(impl_->factor->n);
  return "the Cholesky factor of the " + n + " by " + n + " matrix would take " + gigabytes(bytes) +
         " GB, more than the " + gigabytes(limit) + (physical ? " GB of this machine" : " GB allowed");
}

double SparseCholesky::factor_bytes() const {
  const cholmod_factor* L = impl_->factor;
  SHELLNEWTON_CHECK(L != nullptr);
  if (L->is_super) return 8.0 * static_cast<double>(L->xsize) + 4.0 * static_cast<double>(L->ssize);
  return 12.0 * impl_->common.lnz;  // simplicial: a value and a row index per entry
}

}  // namespace shellnewton::detail
