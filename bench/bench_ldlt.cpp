// The factorisations of the kinsol backend's direct variant on the finger
// Hessian (fixed base, K = 8, η = 1e-4) at the linear interpolation: CHOLMOD's
// supernodal LLᵀ (which tells whether H is positive definite) and MUMPS'
// LDLᵀ with pivoting for each of its orderings (ICNTL(7)), each of H and of
// the first positive definite H + τI of a shift ladder. Per method the
// analysis time, the median factorisation time (CPU seconds) over the repeats, and for
// MUMPS the inertia, the relative residual and backward error of one solve,
// nnz(L) and flops; for CHOLMOD's positive definite factor also the cost of
// one CG iteration on it (a solve and a product with H) against the
// factorisation, which newton's reuse of factorisations weighs; writes JSON
// and CSV.
//
//   bench_ldlt [--data DIR] [--out DIR] [--threads N] [--repeats R]
//              [--orderings amd,amf,scotch,pord,qamd,auto]

#include <algorithm>
#include <ctime>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "linalg/sparse_ldlt.h"
#include "options.h"
#include "solvers/monitor.h"

namespace {

using namespace shellnewton;
using detail::LdltOrdering;

// The CPU time of `work` (all threads): on a loaded machine a steadier
// figure than wall time; with --threads 1 the two agree when idle.
double seconds(const std::function<void()>& work) {
  const std::clock_t start = std::clock();
  work();
  return static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
}

double relative_residual(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, const Eigen::VectorXd& b) {
  return (upper.selfadjointView<Eigen::Upper>() * x - b).norm() / b.norm();
}

// ‖Ax − b‖ / (‖A‖ ‖x‖ + ‖b‖) in the ∞-norms: round-off for a backward-stable solve.
double backward_error(const Eigen::SparseMatrix<double>& upper, const Eigen::VectorXd& x, const Eigen::VectorXd& b) {
  const Eigen::SparseMatrix<double> full = upper.selfadjointView<Eigen::Upper>();
  double norm = 0.0;  // ‖A‖∞: the largest absolute row sum
  for (Eigen::Index j = 0; j < full.outerSize(); ++j) norm = std::max(norm, full.col(j).cwiseAbs().sum());
  return (full * x - b).lpNorm<Eigen::Infinity>() / (norm * x.lpNorm<Eigen::Infinity>() + b.lpNorm<Eigen::Infinity>());
}

Eigen::SparseMatrix<double> identity(Eigen::Index n) {
  Eigen::SparseMatrix<double> i(n, n);
  i.setIdentity();
  return i;
}

const std::map<std::string, LdltOrdering> kOrderings = {
    {"amd", LdltOrdering::kAmd},   {"amf", LdltOrdering::kAmf},   {"scotch", LdltOrdering::kScotch},
    {"pord", LdltOrdering::kPord}, {"qamd", LdltOrdering::kQamd}, {"auto", LdltOrdering::kAutomatic}};

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();  // as the command-line tool does
  auto given = bench::parse_options(argc, argv, {{"data", SHELLNEWTON_DATA_DIR}, {"out", "."}, {"threads", "2"},
                                                 {"repeats", "3"}, {"orderings", "amd,amf,scotch,pord,qamd,auto"}});
  const int threads = std::stoi(given["threads"]), repeats = std::stoi(given["repeats"]);
  detail::set_blas_threads(threads);
  PathEnergy path = bench::fixed_base_finger(given["data"]);
  path.set_threads(threads);
  const Eigen::VectorXd x = path.linear_interpolation();
  Eigen::SparseMatrix<double> upper;
  path.hessian(x, upper);
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(x.size());
  std::printf("finger Hessian at the linear interpolation: %td unknowns, %td stored entries, %d threads\n",
              x.size(), upper.nonZeros(), threads);
  nlohmann::json runs = nlohmann::json::array();

  // CHOLMOD at H (it stops at the first negative pivot) and at the first
  // positive definite H + τI of the ladder τ = 1e-8 max|diag H| · 4^k.
  detail::SparseCholesky cholesky;
  const double cholmod_analysis = seconds([&] { cholesky.analyze(upper); });
  double definite_shift = 1e-8 * upper.diagonal().cwiseAbs().maxCoeff();
  while (!cholesky.factorize(upper, definite_shift)) definite_shift *= 4;
  for (double shift : {0.0, definite_shift}) {
    std::vector<double> times;
    bool positive_definite = false;
    for (int r = 0; r < repeats; ++r)
      times.push_back(seconds([&] { positive_definite = cholesky.factorize(upper, shift); }));
    std::printf("cholmod LLT, shift %.3g: analysis %.2f s, factorisation %.2f s (median of %d), %s, nnz(L) %.3g, "
                "%.3g Gflop\n",
                shift, cholmod_analysis, bench::median(times), repeats,
                positive_definite ? "positive definite" : "not positive definite", cholesky.factor_nonzeros(),
                1e-9 * cholesky.flop_count());
    nlohmann::json run = {{"method", "cholmod"}, {"shift", shift}, {"analysis_seconds", cholmod_analysis},
                          {"factorization_seconds", times}, {"positive_definite", positive_definite},
                          {"flops", cholesky.flop_count()}, {"factor_nonzeros", cholesky.factor_nonzeros()}};
    if (positive_definite) {
      // What newton's CG on a reused factorisation costs per iteration: a
      // solve with the factor and a product with H, and the ratio of the
      // flop rates of a factorisation and of an iteration.
      std::vector<double> solves, products;
      Eigen::VectorXd out;
      for (int r = 0; r < 10 * repeats; ++r) {
        solves.push_back(seconds([&] { out = cholesky.solve(b); }));
        products.push_back(seconds([&] { out = upper.selfadjointView<Eigen::Upper>() * b; }));
      }
      const double iteration = bench::median(solves) + bench::median(products);
      const double iteration_flops = 4.0 * (cholesky.factor_nonzeros() + static_cast<double>(upper.nonZeros()));
      const double slowdown = (cholesky.flop_count() / bench::median(times)) / (iteration_flops / iteration);
      std::printf("  CG iteration on this factor: solve %.4f s + product with H %.4f s; a factorisation costs %.1f "
                  "iterations; flop rate of the factorisation / of an iteration %.2f\n",
                  bench::median(solves), bench::median(products), bench::median(times) / iteration, slowdown);
      run["solve_seconds"] = bench::median(solves);
      run["product_seconds"] = bench::median(products);
      run["flop_rate_ratio"] = slowdown;
    }
    runs.push_back(run);
  }
  for (const std::string& name : bench::split(given["orderings"])) {
    if (!kOrderings.count(name)) {
      std::fprintf(stderr, "unknown ordering %s\n", name.c_str());
      return 1;
    }
    detail::SparseLdlt ldlt(kOrderings.at(name));
    const double analysis = seconds([&] { ldlt.analyze(upper); });
    for (double shift : {0.0, definite_shift}) {
      std::vector<double> times;
      bool nonsingular = false;
      for (int r = 0; r < repeats; ++r) times.push_back(seconds([&] { nonsingular = ldlt.factorize(upper, shift); }));
      if (!nonsingular) {
        std::printf("mumps %-6s, shift %.3g: singular\n", name.c_str(), shift);
        continue;
      }
      Eigen::VectorXd solution;
      const double solve = seconds([&] { solution = ldlt.solve(b); });
      const Eigen::SparseMatrix<double> shifted = upper + shift * identity(upper.rows());
      std::printf("mumps %-6s, shift %.3g: analysis %.2f s, factorisation %.2f s (median of %d), solve %.3f s, "
                  "%d negative pivots, %d delayed, residual %.1e, backward error %.1e, nnz(L) %.3g, %.3g Gflop\n",
                  name.c_str(), shift, analysis, bench::median(times), repeats, solve, ldlt.negative_pivots(),
                  ldlt.delayed_pivots(), relative_residual(shifted, solution, b), backward_error(shifted, solution, b),
                  ldlt.factor_nonzeros(), 1e-9 * ldlt.flop_count());
      runs.push_back({{"method", "mumps " + name}, {"shift", shift}, {"analysis_seconds", analysis},
                      {"factorization_seconds", times}, {"solve_seconds", solve},
                      {"negative_pivots", ldlt.negative_pivots()}, {"delayed_pivots", ldlt.delayed_pivots()},
                      {"relative_residual", relative_residual(shifted, solution, b)},
                      {"backward_error", backward_error(shifted, solution, b)},
                      {"factor_nonzeros", ldlt.factor_nonzeros()}, {"flops", ldlt.flop_count()}});
    }
  }
  std::ofstream(given["out"] + "/bench_ldlt.json") << nlohmann::json({{"threads", threads}, {"runs", runs}}).dump(2);
  std::ofstream csv(given["out"] + "/bench_ldlt.csv");
  csv << "method,shift,analysis_seconds,median_factorization_seconds,negative_pivots,flops\n";
  for (const nlohmann::json& r : runs)
    csv << r["method"].get<std::string>() << ',' << r["shift"] << ',' << r["analysis_seconds"] << ','
        << bench::median(r["factorization_seconds"].get<std::vector<double>>()) << ',' << r.value("negative_pivots", -1) << ','
        << r.value("flops", 0.0) << '\n';
  std::printf("wrote %s/bench_ldlt.json and bench_ldlt.csv\n", given["out"].c_str());
}
