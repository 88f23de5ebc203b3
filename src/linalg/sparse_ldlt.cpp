#include "linalg/sparse_ldlt.h"

#include <dmumps_c.h>

#include <shellnewton/errors.h>
#include <string>
#include <vector>

namespace shellnewton::detail {
namespace {

constexpr int kHostWorks = 1;                   // PAR = 1: the (only) process takes part
constexpr int kSymmetricIndefinite = 2;         // SYM = 2: LDLᵀ with pivoting
constexpr int kUseCommWorld = -987654;          // the sequential library's dummy communicator
constexpr int kSingular = -10;                  // INFOG(1): numerically singular (a zero pivot)
constexpr int kWorkspaceTooSmall[] = {-8, -9};  // INFOG(1): raise ICNTL(14) and retry
constexpr int kMaxWorkspaceRetries = 5;         // ICNTL(14) doubles each time
constexpr Eigen::Index kSmallForPord = 1000;     // below: AMD instead of PORD (see analyze)

// MUMPS' arrays are Fortran's, 1-based: ICNTL(i) is icntl[i − 1].
int& icntl(DMUMPS_STRUC_C& id, int i) { return id.icntl[i - 1]; }
int infog(const DMUMPS_STRUC_C& id, int i) { return id.infog[i - 1]; }
double rinfog(const DMUMPS_STRUC_C& id, int i) { return id.rinfog[i - 1]; }

}  // namespace

struct SparseLdlt::Impl {
  DMUMPS_STRUC_C id{};
  // The coordinate form of the upper triangle, then one entry per diagonal
  // position carrying the shift (MUMPS sums duplicates): no search for
  // stored diagonal entries, and none need be stored.
  std::vector<int> rows, columns;
  std::vector<double> values;
  Eigen::Index stored = 0;  // entries of the upper triangle
  bool factorized = false;

  LdltOrdering ordering;
  explicit Impl(LdltOrdering chosen) : ordering(chosen) {
    id.job = -1;  // initialise
    id.par = kHostWorks;
    id.sym = kSymmetricIndefinite;
    id.comm_fortran = kUseCommWorld;
    dmumps_c(&id);
    if (infog(id, 1) < 0) throw InternalError("MUMPS initialisation failed: " + status());
    icntl(id, 1) = icntl(id, 2) = icntl(id, 3) = -1;  // no output
    icntl(id, 4) = 0;
    icntl(id, 7) = static_cast<int>(chosen);
  }
  ~Impl() {
    id.job = -2;  // free
    dmumps_c(&id);
  }

  std::string status() const {
    return "INFOG(1) = " + std::to_string(infog(id, 1)) + ", INFOG(2) = " + std::to_string(infog(id, 2));
  }
  void run(int job) {
    id.job = job;
    dmumps_c(&id);
  }
};

SparseLdlt::SparseLdlt(LdltOrdering ordering) : impl_(std::make_unique<Impl>(ordering)) {}
SparseLdlt::~SparseLdlt() = default;

void SparseLdlt::analyze(const Eigen::SparseMatrix<double>& upper) {
  SHELLNEWTON_CHECK(upper.isCompressed() && upper.rows() == upper.cols());
  Impl& m = *impl_;
  const Eigen::Index n = upper.rows();
  m.stored = upper.nonZeros();
  m.rows.clear();
  m.columns.clear();
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(upper, j); it; ++it) {
      SHELLNEWTON_CHECK(it.row() <= j);
      m.rows.push_back(static_cast<int>(it.row()) + 1);
      m.columns.push_back(static_cast<int>(j) + 1);
    }
  for (Eigen::Index j = 1; j <= n; ++j) {
    m.rows.push_back(static_cast<int>(j));
    m.columns.push_back(static_cast<int>(j));
  }
  m.values.assign(m.rows.size(), 0.0);
  m.id.n = static_cast<int>(n);
  m.id.nnz = static_cast<MUMPS_INT8>(m.rows.size());
  m.id.irn = m.rows.data();
  m.id.jcn = m.columns.data();
  m.id.a = m.values.data();
  m.factorized = false;
  // PORD ends the process (exit, from inside MUMPS) on some small dense
  // patterns: "no valid number of stages in multisector" on a 21-unknown
  // path Hessian. Where the matrix is that small AMD orders it instead.
  if (m.ordering == LdltOrdering::kPord)
    icntl(m.id, 7) = static_cast<int>(n < kSmallForPord ? LdltOrdering::kAmd : LdltOrdering::kPord);
  m.run(1);
  if (infog(m.id, 1) < 0) throw InternalError("MUMPS analysis failed: " + m.status());
}

bool SparseLdlt::factorize(const Eigen::SparseMatrix<double>& upper, double shift) {
  Impl& m = *impl_;
  SHELLNEWTON_CHECK(upper.isCompressed() && upper.nonZeros() == m.stored && upper.rows() == m.id.n);
  std::copy(upper.valuePtr(), upper.valuePtr() + m.stored, m.values.begin());
  std::fill(m.values.begin() + m.stored, m.values.end(), shift);
  m.factorized = false;
  for (int attempt = 0;; ++attempt) {
    m.run(2);
    const int info = infog(m.id, 1);
    const bool too_small = info == kWorkspaceTooSmall[0] || info == kWorkspaceTooSmall[1];
    if (!too_small || attempt == kMaxWorkspaceRetries) break;
    icntl(m.id, 14) *= 2;  // percentage of extra workspace over the analysis' estimate
  }
  const int info = infog(m.id, 1);
  if (info == kSingular) return false;
  if (info < 0)
    throw InternalError("MUMPS LDL^T factorisation failed: " + m.status() +
                        " (ICNTL(14) = " + std::to_string(icntl(m.id, 14)) + ")");
  m.factorized = true;
  return true;
}

Eigen::VectorXd SparseLdlt::solve(const Eigen::VectorXd& b) {
  Impl& m = *impl_;
  SHELLNEWTON_CHECK(m.factorized && b.size() == m.id.n);
  Eigen::VectorXd x = b;  // MUMPS overwrites the right-hand side with the solution
  m.id.nrhs = 1;
  m.id.lrhs = m.id.n;
  m.id.rhs = x.data();
  m.run(3);
  if (infog(m.id, 1) < 0) throw InternalError("MUMPS solve failed: " + m.status());
  return x;
}

int SparseLdlt::negative_pivots() const {
  SHELLNEWTON_CHECK(impl_->factorized);
  return infog(impl_->id, 12);
}

double SparseLdlt::factor_nonzeros() const {
  const int entries = infog(impl_->id, 29);  // negative: −entries / 10⁶
  return entries >= 0 ? entries : -1e6 * entries;
}
double SparseLdlt::flop_count() const { return rinfog(impl_->id, 3); }
int SparseLdlt::delayed_pivots() const { return infog(impl_->id, 13); }

}  // namespace shellnewton::detail
