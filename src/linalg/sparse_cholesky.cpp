#include "linalg/sparse_cholesky.h"

#include <cholmod.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <vector>

#include <shellnewton/errors.h>
#include <string>

namespace shellnewton::detail {
namespace {

// CHOLMOD 3's supernodal factorisation opens an OpenMP region of 4 threads
// (CHOLMOD_OMP_NUM_THREADS, compiled in) around each supernode's small
// assembly loops. On two cores, beside OpenBLAS's own threads, waking them
// costs more than they save: a shell block of the finger factorises 2.6 times
// faster without them (docs/backends.md, "CHOLMOD: the ordering and its
// OpenMP regions"). So while CHOLMOD factorises outside our parallel regions,
// no OpenMP region may be active (inside ours, CHOLMOD's are nested and
// inactive anyway). OpenMP's max-active-levels belongs to the calling
// thread's data environment (OpenMP 5.0), so each call sets and restores its own.
std::atomic<bool> serial_regions_enabled{true};  // SparseCholesky::set_serial_openmp_regions

class SerialOpenMpRegions {
 public:
  SerialOpenMpRegions() : saved_(serial_regions_enabled && !omp_in_parallel() ? omp_get_max_active_levels() : -1) {
    if (saved_ >= 0) omp_set_max_active_levels(0);
  }
  ~SerialOpenMpRegions() {
    if (saved_ >= 0) omp_set_max_active_levels(saved_);
  }
  SerialOpenMpRegions(const SerialOpenMpRegions&) = delete;
  SerialOpenMpRegions& operator=(const SerialOpenMpRegions&) = delete;

 private:
  int saved_;  // the caller's setting, or -1: left alone
};

}  // namespace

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
    if (ordering == Ordering::kVertexNestedDissection) {
      common.nmethods = 1;
      common.method[0].ordering = CHOLMOD_GIVEN;  // then postordered by the elimination tree
    }
  }
  // METIS's ordering of the graph whose nodes are the triples of unknowns
  // (3v, 3v+1, 3v+2), expanded to the unknowns.
  std::vector<int> vertex_nested_dissection(const Eigen::SparseMatrix<double>& upper) {
    const int nodes = static_cast<int>(upper.rows() / 3);
    std::vector<int> start(nodes + 1, 0), rows, last_seen(nodes, -1);
    for (int node = 0; node < nodes; ++node) {
      const std::size_t first = rows.size();
      for (int column = 3 * node; column < 3 * node + 3; ++column)
        for (Eigen::SparseMatrix<double>::InnerIterator it(upper, column); it; ++it) {
          const int row = static_cast<int>(it.row()) / 3;
          if (last_seen[row] == node) continue;
          last_seen[row] = node;
          rows.push_back(row);
        }
      std::sort(rows.begin() + static_cast<std::ptrdiff_t>(first), rows.end());
      start[node + 1] = static_cast<int>(rows.size());
    }
    cholmod_sparse graph{};
    graph.nrow = graph.ncol = static_cast<size_t>(nodes);
    graph.nzmax = rows.size();
    graph.p = start.data();
    graph.i = rows.data();
    graph.stype = 1;
    graph.itype = CHOLMOD_INT;
    graph.xtype = CHOLMOD_PATTERN;
    graph.dtype = CHOLMOD_DOUBLE;
    graph.sorted = 1;
    graph.packed = 1;
    std::vector<int> node_order(nodes);
    if (!cholmod_metis(&graph, nullptr, 0, 0, node_order.data(), &common))
      throw InternalError("METIS could not order the vertex graph (CHOLMOD status " + std::to_string(common.status) +
                          ")");
    std::vector<int> order(3 * static_cast<std::size_t>(nodes));
    for (int k = 0; k < nodes; ++k)
      for (int c = 0; c < 3; ++c) order[3 * static_cast<std::size_t>(k) + c] = 3 * node_order[k] + c;
    return order;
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
  if (ordering == Ordering::kVertexNestedDissection && upper.rows() % 3 != 0) ordering = Ordering::kNestedDissection;
  if (impl_->factor) cholmod_free_factor(&impl_->factor, &impl_->common);
  impl_->configure(ordering);
  cholmod_sparse A = Impl::view(upper);
  if (ordering == Ordering::kVertexNestedDissection) {
    std::vector<int> permutation = impl_->vertex_nested_dissection(upper);
    impl_->factor = cholmod_analyze_p(&A, permutation.data(), nullptr, 0, &impl_->common);
  } else {
    impl_->factor = cholmod_analyze(&A, &impl_->common);
  }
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
  const SerialOpenMpRegions serial;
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

void SparseCholesky::set_serial_openmp_regions(bool serial) { serial_regions_enabled = serial; }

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
