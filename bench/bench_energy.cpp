// Benchmark of the path energy, its gradient and its Hessian assembly on the
// finger (paper eq. 11; docs/model.md): K = 8, η = 1e-4,
// linear interpolation finger0 → finger1, with 1 and 2 threads, with and
// without the fixed base. Prints a table and writes JSON and CSV.
//
//   bench_energy [--data DIR] [--out DIR] [--repeats N]

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <shellnewton/path_energy.h>
#include <string>
#include <vector>

#include "options.h"

namespace {

double median_seconds(int repeats, const std::function<void()>& work) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    work();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  auto options = shellnewton::bench::parse_options(argc, argv, {{"data", SHELLNEWTON_DATA_DIR}, {"out", "."}, {"repeats", "11"}});
  const std::string data = options["data"], out = options["out"];
  const int repeats = std::max(1, std::stoi(options["repeats"]));
  using namespace shellnewton;
  const Mesh a = read_mesh(data + "/finger/finger0.ply"), b = read_mesh(data + "/finger/finger1.ply");
  const Topology topology = build_topology(a.faces, static_cast<int>(a.vertices.rows()), "finger0.ply");
  const std::vector<int> base = read_vertex_indices(data + "/finger/finger_fixed.txt", topology.num_vertices);
  Material material;
  material.eta = 1e-4;
  const int steps = 8;

  nlohmann::json results = nlohmann::json::array();
  std::ofstream csv(out + "/bench_energy.csv");
  csv << "scene,threads,unknowns,hessian_nnz_upper,energy_s,gradient_s,hessian_s\n";
  std::printf("%-12s %7s %9s %12s %11s %11s %11s\n", "finger K=8", "threads", "unknowns", "nnz(upper)", "E [ms]",
              "grad [ms]", "Hess [ms]");
  for (const bool fixed_base : {false, true}) {
    PathEnergy path(topology, a.vertices, b.vertices, steps, material, fixed_base ? base : std::vector<int>{});
    const Eigen::VectorXd x = path.linear_interpolation();
    Eigen::VectorXd grad;
    Eigen::SparseMatrix<double> hessian;
    path.hessian(x, hessian);  // allocate the pattern once, as a solver does
    for (const int threads : {1, 2}) {
      path.set_threads(threads);
      const double t_energy = median_seconds(repeats, [&] { path.energy(x); });
      const double t_gradient = median_seconds(repeats, [&] { path.gradient(x, grad); });
      const double t_hessian = median_seconds(repeats, [&] { path.hessian(x, hessian); });
      const std::string scene = fixed_base ? "fixed base" : "all free";
      std::printf("%-12s %7d %9ld %12ld %11.2f %11.2f %11.2f\n", scene.c_str(), threads, long(x.size()),
                  long(hessian.nonZeros()), 1e3 * t_energy, 1e3 * t_gradient, 1e3 * t_hessian);
      csv << scene << ',' << threads << ',' << x.size() << ',' << hessian.nonZeros() << ',' << t_energy << ','
          << t_gradient << ',' << t_hessian << '\n';
      results.push_back({{"scene", scene},
                         {"threads", threads},
                         {"unknowns", x.size()},
                         {"hessian_nnz_upper", hessian.nonZeros()},
                         {"hessian_nnz_full", 2 * hessian.nonZeros() - x.size()},
                         {"energy_seconds", t_energy},
                         {"gradient_seconds", t_gradient},
                         {"hessian_seconds", t_hessian},
                         {"repeats", repeats}});
    }
  }
  std::ofstream(out + "/bench_energy.json") << results.dump(2) << '\n';
  std::printf("wrote %s/bench_energy.json and %s/bench_energy.csv\n", out.c_str(), out.c_str());
  return 0;
}
