// CHOLMOD's orderings and its OpenMP regions on the finger, behind
// docs/backends.md ("CHOLMOD: the ordering and its OpenMP regions"): for one
// shell's block (the Hessian of the two-step path) and for the whole K = 8
// path (what newton factorises), both projected Hessians at the linear
// interpolation, per ordering the analysis's wall time, nnz(L) and flops;
// then, with METIS on the vertices, the median wall time of repeated numeric
// factorisations with CHOLMOD's OpenMP regions as compiled (4 threads each)
// and serial (SparseCholesky's default), on --threads BLAS threads.
//
//   bench_cholmod [--repeats 9] [--threads 2] [--out bench/results]

#include <chrono>
#include <functional>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/path_energy.h>
#include <string>
#include <vector>

#include "linalg/sparse_cholesky.h"
#include "options.h"
#include "solvers/monitor.h"

namespace {

using namespace shellnewton;
using detail::SparseCholesky;

double seconds_of(const std::function<void()>& work) {
  const auto start = std::chrono::steady_clock::now();
  work();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

const char* name_of(SparseCholesky::Ordering ordering) {
  switch (ordering) {
    case SparseCholesky::Ordering::kAutomatic:
      return "automatic (AMD, METIS if its fill is large)";
    case SparseCholesky::Ordering::kNestedDissection:
      return "METIS on the unknowns";
    case SparseCholesky::Ordering::kVertexNestedDissection:
      return "METIS on the vertices";
  }
  return "";
}

nlohmann::json measure(const std::string& what, const Eigen::SparseMatrix<double>& upper, int repeats) {
  nlohmann::json rows = nlohmann::json::array();
  const double shift = 1e-8 * upper.diagonal().cwiseAbs().maxCoeff();
  for (const auto ordering : {SparseCholesky::Ordering::kAutomatic, SparseCholesky::Ordering::kNestedDissection,
                              SparseCholesky::Ordering::kVertexNestedDissection}) {
    SparseCholesky cholesky;
    const double analysis = seconds_of([&] { cholesky.analyze(upper, ordering); });
    if (!cholesky.factorize(upper, shift)) throw std::runtime_error(what + ": not positive definite");
    rows.push_back({{"matrix", what},
                    {"rows", upper.rows()},
                    {"ordering", name_of(ordering)},
                    {"analysis_seconds", analysis},
                    {"factor_nonzeros", cholesky.factor_nonzeros()},
                    {"flops", cholesky.flop_count()}});
    std::printf("%-6s %-45s analysis %.4f s  nnz(L) %.4g  flops %.4g\n", what.c_str(), name_of(ordering), analysis,
                cholesky.factor_nonzeros(), cholesky.flop_count());
    if (ordering != SparseCholesky::Ordering::kVertexNestedDissection) continue;
    // The first factorisation touches the factor's memory first: timed apart.
    for (const bool serial : {false, true}) {
      SparseCholesky::set_serial_openmp_regions(serial);
      SparseCholesky fresh;
      fresh.analyze_like(cholesky);
      const double first = seconds_of([&] { fresh.factorize(upper, shift); });
      std::vector<double> times;
      for (int r = 0; r < repeats; ++r) times.push_back(seconds_of([&] { fresh.factorize(upper, shift); }));
      const char* regions = serial ? "serial" : "as compiled (4 threads)";
      rows.back()[serial ? "factorization_serial_regions" : "factorization_compiled_regions"] = {
          {"first_seconds", first}, {"median_seconds", bench::median(times)}, {"seconds", times}};
      std::printf("%-6s factorisation, CHOLMOD's OpenMP regions %-24s first %.4f s, median of %d %.4f s\n",
                  what.c_str(), regions, first, repeats, bench::median(times));
    }
    SparseCholesky::set_serial_openmp_regions(true);
  }
  std::fflush(stdout);
  return rows;
}

}  // namespace

int main(int argc, char** argv) {
  auto o = bench::parse_options(argc, argv,
                                {{"data", SHELLNEWTON_DATA_DIR}, {"repeats", "9"}, {"threads", "2"}, {"out", "bench/results"}});
  const int repeats = std::stoi(o["repeats"]), threads = std::stoi(o["threads"]);
  detail::set_blas_threads(threads);
  nlohmann::json rows = nlohmann::json::array();
  for (const int steps : {2, 8}) {
    PathEnergy path = bench::fixed_base_finger(o["data"], steps);
    path.set_threads(threads);
    Eigen::SparseMatrix<double> upper;
    path.projected_hessian(path.linear_interpolation(), upper);
    for (nlohmann::json& row : measure(steps == 2 ? "shell" : "path", upper, repeats)) rows.push_back(row);
  }
  const nlohmann::json result = {{"scene", "finger, eta = 1e-4, projected Hessian at the linear interpolation"},
                                 {"threads", threads},
                                 {"repeats", repeats},
                                 {"rows", rows}};
  std::ofstream(o["out"] + "/bench_cholmod.json") << result.dump(1) << "\n";
  return 0;
}
