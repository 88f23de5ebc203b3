#include "solvers/monitor.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <shellnewton/errors.h>

namespace shellnewton::detail {

double negligible_shift(const Eigen::SparseMatrix<double>& hessian) {
  return 1e-8 * std::max(hessian.diagonal().cwiseAbs().maxCoeff(), 1e-300);
}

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

bool SolveMonitor::record(int iteration, double path_energy, double gradient_norm, double step_length,
                          double regularization) {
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
  return !options_.progress || options_.progress(record);
}

void SolveMonitor::count_fold(const Eigen::VectorXd& x, double value) {
  if (std::isinf(value) && energy_.fold_barrier() > 0 && energy_.min_edge_normal_sum(x) < energy_.fold_barrier())
    ++fold_rejections_;
}

void SolveMonitor::finish(Status status, std::string message, double path_energy, double gradient_norm) {
  summary_.status = status;
  summary_.message = std::move(message);
  if (status != Status::kConverged && fold_rejections_ > 0)
    summary_.message += "; " + std::to_string(fold_rejections_) + " trial points were folds (|n + n'| < " +
                        format(energy_.fold_barrier()) + ", E = +inf there: docs/folds.md)";
  summary_.path_energy = path_energy;
  summary_.gradient_norm = gradient_norm;
  const double paper = paper_gradient_tolerance(energy_);
  summary_.paper_criterion_met = std::isfinite(gradient_norm) && gradient_norm < paper;
  summary_.timings.total = seconds_since(start_);
}

}  // namespace shellnewton::detail
