#include "solvers/monitor.h"

#include <dlfcn.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>
#include <shellnewton/errors.h>

#include "linalg/sparse_cholesky.h"
#include "solvers/shell_preconditioner.h"

namespace shellnewton::detail {

namespace {
double largest_diagonal(const Eigen::SparseMatrix<double>& hessian) {
  return std::max(hessian.diagonal().cwiseAbs().maxCoeff(), 1e-300);
}
}  // namespace

double negligible_shift(const Eigen::SparseMatrix<double>& hessian) { return 1e-8 * largest_diagonal(hessian); }

double resolved_eigenvalue(const Eigen::SparseMatrix<double>& hessian) { return 1e-12 * largest_diagonal(hessian); }

double rms_radius(const Vertices& shell) {
  return std::sqrt((shell.rowwise() - shell.colwise().mean()).rowwise().squaredNorm().mean());
}

std::string format(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", value);
  return text;
}

namespace {
using SetThreads = void (*)(int);
using GetThreads = int (*)();
// OpenBLAS's thread control, if OpenBLAS is the BLAS loaded (looked up once).
SetThreads openblas_set_threads() {
  static const auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  return set;
}
GetThreads openblas_get_threads() {
  static const auto get = reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return get;
}
}  // namespace

void set_blas_threads(int threads) {
  if (threads <= 0) return;
  if (const SetThreads set = openblas_set_threads()) set(threads);
}

SerialBlas::SerialBlas() {
  const SetThreads set = openblas_set_threads();
  const GetThreads get = openblas_get_threads();
  if (!set || !get || get() <= 1) return;
  previous_ = get();
  set(1);
}

SerialBlas::~SerialBlas() {
  if (previous_ > 1) openblas_set_threads()(previous_);
}

SolveMonitor::SolveMonitor(PathEnergy& energy, const SolverOptions& options, SolverSummary& summary)
    : energy_(energy), options_(options), summary_(summary) {
  summary_.gradient_tolerance =
      options.gradient_tolerance >= 0 ? options.gradient_tolerance : paper_gradient_tolerance(energy);
}

SolveMonitor::~SolveMonitor() = default;

SparseCholesky& SolveMonitor::path_cholesky() {
  if (!path_cholesky_) path_cholesky_ = std::make_unique<SparseCholesky>();
  return *path_cholesky_;
}

void SolveMonitor::release_path_cholesky() { path_cholesky_.reset(); }

void SolveMonitor::leave_for_the_check(Eigen::SparseMatrix<double>& hessian,
                                       std::unique_ptr<ShellPreconditioner> preconditioner,
                                       const Eigen::VectorXd* exact_at) {
  hessian_for_the_check_.swap(hessian);
  preconditioner_for_the_check_ = std::move(preconditioner);
  hessian_for_the_check_exact_at_ = exact_at ? *exact_at : Eigen::VectorXd();
}

bool SolveMonitor::take_left_for_the_check(Eigen::SparseMatrix<double>& hessian,
                                           std::unique_ptr<ShellPreconditioner>& preconditioner,
                                           const Eigen::VectorXd& x) {
  hessian.swap(hessian_for_the_check_);
  preconditioner = std::move(preconditioner_for_the_check_);
  const bool exact_at_x = hessian.nonZeros() > 0 && hessian_for_the_check_exact_at_.size() == x.size() &&
                          hessian_for_the_check_exact_at_ == x;
  hessian_for_the_check_exact_at_.resize(0);
  return exact_at_x;
}

double SolveMonitor::energy(const Eigen::VectorXd& x) {
  const auto start = Clock::now();
  const double value = energy_.energy(x);
  count_fold(x, value);
  ++summary_.energy_evaluations;
  summary_.timings.line_search += seconds_since(start);
  return value;
}

double SolveMonitor::gradient(const Eigen::VectorXd& x, Eigen::VectorXd& grad) {
  const auto start = Clock::now();
  const double value = energy_.gradient(x, grad);
  count_fold(x, value);
  ++summary_.energy_evaluations;
  ++summary_.gradient_evaluations;
  summary_.timings.assembly += seconds_since(start);
  return value;
}

double SolveMonitor::hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper, Eigen::VectorXd& grad) {
  const auto start = Clock::now();
  const double value = energy_.hessian(x, upper, &grad);
  ++summary_.energy_evaluations;
  ++summary_.gradient_evaluations;
  ++summary_.hessian_evaluations;
  summary_.timings.assembly += seconds_since(start);
  return value;
}

double SolveMonitor::projected_hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper,
                                       Eigen::VectorXd& grad) {
  const auto start = Clock::now();
  const double value = energy_.projected_hessian(x, upper, &grad);
  for (long* count : {&summary_.energy_evaluations, &summary_.gradient_evaluations, &summary_.hessian_evaluations})
    ++*count;
  summary_.timings.assembly += seconds_since(start);
  return value;
}

bool SolveMonitor::record(int iteration, const Eigen::VectorXd& x, double path_energy, double gradient_norm,
                          double step_length, double regularization) {
  if (restarted_ && iteration == 0) return stop_message_.empty();  // the escape's record is this start
  iteration += iteration_offset_;
  summary_.iterations = iteration;
  if (iteration == 0) summary_.initial_gradient_norm = gradient_norm;
  summary_.path_energy = path_energy;
  summary_.gradient_norm = gradient_norm;
  const IterationRecord record{iteration,
                               path_energy,
                               gradient_norm,
                               step_length,
                               seconds_since(start_),
                               regularization,
                               summary_.energy_evaluations,
                               summary_.gradient_evaluations};
  summary_.history.push_back(record);
  if (options_.iterate_observer) options_.iterate_observer(record, x);
  if (options_.progress && !options_.progress(record)) return false;
  return !should_stop(record);
}

bool SolveMonitor::record_saddle_escape(const Eigen::VectorXd& x, double path_energy, double gradient_norm,
                                        double step_length) {
  restarted_ = false;
  const bool go_on = record(summary_.iterations + 1 - iteration_offset_, x, path_energy, gradient_norm, step_length);
  summary_.history.back().saddle_escape = true;
  iteration_offset_ = summary_.iterations;
  restarted_ = true;
  return go_on;
}

// An energy decrease within this fraction of |E| is round-off (E sums many
// terms of either size; 1e-13 is a few hundred ulps).
constexpr double kEnergyRoundOff = 1e-13;

bool SolveMonitor::should_stop(const IterationRecord& record) {
  if (!stop_message_.empty()) return true;
  if (options_.max_time > 0 && record.seconds > options_.max_time) {
    stop_status_ = Status::kTimeLimit;
    stop_message_ = "stopped at the time limit of " + format(options_.max_time) + " s after iteration " +
                    std::to_string(record.iteration) + " with gradient norm " + format(record.gradient_norm);
    return true;
  }
  const bool first = record.iteration == 0 || summary_.history.size() == 1;
  if (first || record.path_energy < best_energy_ - kEnergyRoundOff * std::abs(best_energy_) ||
      record.gradient_norm < 0.5 * best_gradient_norm_) {
    progress_iteration_ = record.iteration;
    best_energy_ = first ? record.path_energy : std::min(best_energy_, record.path_energy);
    best_gradient_norm_ = first ? record.gradient_norm : std::min(best_gradient_norm_, record.gradient_norm);
    return false;
  }
  best_energy_ = std::min(best_energy_, record.path_energy);
  if (options_.stall_iterations == 0 || record.iteration - progress_iteration_ < options_.stall_iterations)
    return false;
  stop_status_ = Status::kStalled;
  stop_message_ = "stalled: in the " + std::to_string(options_.stall_iterations) + " iterations up to " +
                  std::to_string(record.iteration) + " E decreased by no more than its round-off (" +
                  format(kEnergyRoundOff) + " |E|) and the gradient norm " + format(record.gradient_norm) +
                  " stayed above half its smallest value " + format(best_gradient_norm_) + " (tolerance " +
                  format(tolerance()) + ")";
  return true;
}

std::vector<Eigen::Vector3d> SolveMonitor::interior_face_normals(const Eigen::VectorXd& x) const {
  const std::vector<Vertices> shells = energy_.shells(x);
  const Faces& faces = energy_.topology().faces;
  std::vector<Eigen::Vector3d> normals;
  normals.reserve((shells.size() - 2) * static_cast<std::size_t>(faces.rows()));
  for (std::size_t s = 1; s + 1 < shells.size(); ++s)
    for (int f = 0; f < faces.rows(); ++f) {
      const Eigen::Vector3d a = shells[s].row(faces(f, 0)), b = shells[s].row(faces(f, 1)),
                            c = shells[s].row(faces(f, 2));
      normals.push_back((b - a).cross(c - a));  // unnormalised: only the sign of n·n' counts
    }
  return normals;
}

bool SolveMonitor::flips_a_face(const Eigen::VectorXd& x, const Eigen::VectorXd& trial) {
  if (flip_origin_.size() != x.size() || flip_origin_ != x) {
    flip_origin_ = x;
    origin_normals_ = interior_face_normals(x);
  }
  const std::vector<Eigen::Vector3d> normals = interior_face_normals(trial);
  for (std::size_t i = 0; i < normals.size(); ++i)
    if (!(origin_normals_[i].dot(normals[i]) > 0.0)) {
      ++flip_rejections_;
      return true;
    }
  return false;
}

double SolveMonitor::step_energy(const Eigen::VectorXd& x, const Eigen::VectorXd& trial) {
  return flips_a_face(x, trial) ? std::numeric_limits<double>::infinity() : energy(trial);
}

void SolveMonitor::count_fold(const Eigen::VectorXd& x, double value) {
  if (std::isinf(value) && energy_.fold_barrier() > 0 && energy_.min_edge_normal_sum(x) < energy_.fold_barrier())
    ++fold_rejections_;
}

void SolveMonitor::finish(Status status, std::string message, double path_energy, double gradient_norm) {
  const bool own_stop = status == Status::kInterrupted && !stop_message_.empty();
  summary_.status = own_stop ? stop_status_ : status;
  summary_.message = own_stop ? stop_message_ : std::move(message);
  if (summary_.status != Status::kConverged && fold_rejections_ > 0)
    summary_.message += "; " + std::to_string(fold_rejections_) + " trial points were folds (|n + n'| < " +
                        format(energy_.fold_barrier()) + ", E = +inf there: docs/folds.md)";
  if (summary_.status != Status::kConverged && flip_rejections_ > 0)
    summary_.message += "; " + std::to_string(flip_rejections_) +
                        " trial steps turned a face by more than a right angle and were rejected (docs/folds.md)";
  summary_.path_energy = path_energy;
  summary_.gradient_norm = gradient_norm;
  const double paper = paper_gradient_tolerance(energy_);
  summary_.paper_criterion_met = std::isfinite(gradient_norm) && gradient_norm < paper;
  summary_.timings.total = seconds_since(start_);
}

}  // namespace shellnewton::detail
