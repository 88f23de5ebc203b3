// The Cholesky factors behind the memory and cost figures of docs/memory.md
// and docs/scaling.md: for icosphere paths (bench/icosphere.h, radius 2 to 1,
// η = 1e-4, at the linear interpolation) the factor of one interior shell's
// block (what newton-cg keeps per shell or per group of shells) and, for the
// levels listed in --path, of the whole path Hessian (what newton factorises). Per factor:
// size, entries of L, bytes of the supernodal factor, flops, and the wall and
// processor seconds of the analysis and of one numeric factorisation.
//
//   bench_factor_size [--levels 4,5,6] [--steps 8] [--path 4] [--out bench/results]

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/path_energy.h>
#include <string>

#include "icosphere.h"
#include "linalg/sparse_cholesky.h"
#include "options.h"

namespace {

using namespace shellnewton;

double processor_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Times `work` in wall and processor seconds.
template <class Work>
std::pair<double, double> timed(const Work& work) {
  const auto start = std::chrono::steady_clock::now();
  const double cpu = processor_seconds();
  work();
  return {std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
          processor_seconds() - cpu};
}

nlohmann::json measure(const Eigen::SparseMatrix<double>& upper, const char* what, int level, int steps) {
  detail::SparseCholesky cholesky;
  const auto analysis = timed([&] { cholesky.analyze(upper, detail::SparseCholesky::Ordering::kNestedDissection); });
  const double shift = 1e-8 * upper.diagonal().cwiseAbs().maxCoeff();
  bool factorized = false;
  const auto factorization = timed([&] { factorized = cholesky.factorize(upper, shift); });
  nlohmann::json r = {{"factor", what},
                      {"level", level},
                      {"steps", steps},
                      {"rows", upper.rows()},
                      {"matrix_nonzeros", upper.nonZeros()},
                      {"factor_nonzeros", cholesky.factor_nonzeros()},
                      {"factor_bytes", cholesky.factor_bytes()},
                      {"flops", cholesky.flop_count()},
                      {"factorized", factorized},
                      {"analysis_wall_seconds", analysis.first},
                      {"analysis_cpu_seconds", analysis.second},
                      {"factorization_wall_seconds", factorization.first},
                      {"factorization_cpu_seconds", factorization.second}};
  std::printf("%-6s L%d K%d rows %9ld nnz(A) %10ld nnz(L) %.3g (%.0f per row) %.0f MB, %.3g flops, "
              "factorisation %.2f s wall %.2f s processor\n",
              what, level, steps, static_cast<long>(upper.rows()), static_cast<long>(upper.nonZeros()),
              cholesky.factor_nonzeros(), cholesky.factor_nonzeros() / upper.rows(), cholesky.factor_bytes() / 1e6,
              cholesky.flop_count(), factorization.first, factorization.second);
  std::fflush(stdout);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  auto o = bench::parse_options(argc, argv, {{"levels", "4,5,6"}, {"steps", "8"}, {"path", "4"}, {"out", "bench/results"}});
  const int steps = std::stoi(o["steps"]);
  nlohmann::json results = nlohmann::json::array();
  const std::vector<std::string> path_levels = bench::split(o["path"]);
  for (const std::string& level : bench::split(o["levels"])) {
    const Mesh unit = bench::icosphere(std::stoi(level));
    const Topology topology = build_topology(unit.faces, static_cast<int>(unit.vertices.rows()), "icosphere");
    Material material;
    material.eta = 1e-4;
    PathEnergy path(topology, 2.0 * unit.vertices, unit.vertices, steps, material);
    Eigen::SparseMatrix<double> upper;
    path.hessian(path.linear_interpolation(), upper);
    const Eigen::Index n = upper.rows() / (steps - 1);
    const Eigen::SparseMatrix<double> block = upper.block(n, n, n, n);  // shell 2's block
    results.push_back(measure(block, "shell", std::stoi(level), steps));
    if (std::find(path_levels.begin(), path_levels.end(), level) != path_levels.end()) results.push_back(measure(upper, "path", std::stoi(level), steps));
  }
  std::ofstream(o["out"] + "/bench_factor_size.json") << results.dump(1) << "\n";
  return 0;
}
