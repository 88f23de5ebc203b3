// Benchmark of the path energy, its gradient and its Hessian assembly (exact,
// and projected per element onto semidefinite matrices, as newton-cg's
// preconditioner and newton far from the minimiser use it) on the finger
// (paper eq. 11; docs/model.md): K = 8, η = 1e-4,
// linear interpolation finger0 → finger1, with 1 and 2 threads, with and
// without the fixed base: medians of the wall and CPU time. Prints a table
// and writes JSON and CSV.
//
//   bench_energy [--data DIR] [--out DIR] [--repeats N]

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <shellnewton/path_energy.h>
#include <string>
#include <vector>

#include "options.h"

namespace {

// Medians over the repeats of the wall time and of the process's CPU time
// (all threads). On one thread the CPU time is the work's own, little
// disturbed by other processes on a shared machine.
struct Timing {
  double wall = 0.0, cpu = 0.0;
};

Timing median_seconds(int repeats, const std::function<void()>& work) {
  std::vector<double> wall, cpu;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    const std::clock_t cpu_start = std::clock();
    work();
    cpu.push_back(static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC);
    wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return {shellnewton::bench::median(wall), shellnewton::bench::median(cpu)};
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
  csv << "scene,threads,unknowns,hessian_nnz_upper,energy_s,gradient_s,hessian_s,projected_hessian_s,energy_cpu_s,"
         "gradient_cpu_s,hessian_cpu_s,projected_hessian_cpu_s\n";
  std::printf("%-12s %7s %9s %12s %11s %11s %11s %11s\n", "finger K=8", "threads", "unknowns", "nnz(upper)",
              "E [ms]", "grad [ms]", "Hess [ms]", "proj. [ms]");
  for (const bool fixed_base : {false, true}) {
    PathEnergy path(topology, a.vertices, b.vertices, steps, material, fixed_base ? base : std::vector<int>{});
    const Eigen::VectorXd x = path.linear_interpolation();
    Eigen::VectorXd grad;
    Eigen::SparseMatrix<double> hessian;
    path.hessian(x, hessian);  // allocate the pattern once, as a solver does
    for (const int threads : {1, 2}) {
      path.set_threads(threads);
      const Timing t_energy = median_seconds(repeats, [&] { path.energy(x); });
      const Timing t_gradient = median_seconds(repeats, [&] { path.gradient(x, grad); });
      const Timing t_hessian = median_seconds(repeats, [&] { path.hessian(x, hessian); });
      const Timing t_projected = median_seconds(repeats, [&] { path.projected_hessian(x, hessian); });
      const std::string scene = fixed_base ? "fixed base" : "all free";
      std::printf("%-12s %7d %9ld %12ld %11.2f %11.2f %11.2f %11.2f\n", scene.c_str(), threads, long(x.size()),
                  long(hessian.nonZeros()), 1e3 * t_energy.wall, 1e3 * t_gradient.wall, 1e3 * t_hessian.wall,
                  1e3 * t_projected.wall);
      csv << scene << ',' << threads << ',' << x.size() << ',' << hessian.nonZeros() << ',' << t_energy.wall << ','
          << t_gradient.wall << ',' << t_hessian.wall << ',' << t_projected.wall << ',' << t_energy.cpu << ','
          << t_gradient.cpu << ',' << t_hessian.cpu << ',' << t_projected.cpu << '\n';
      results.push_back({{"scene", scene},
                         {"threads", threads},
                         {"unknowns", x.size()},
                         {"hessian_nnz_upper", hessian.nonZeros()},
                         {"hessian_nnz_full", 2 * hessian.nonZeros() - x.size()},
                         {"energy_seconds", t_energy.wall},
                         {"gradient_seconds", t_gradient.wall},
                         {"hessian_seconds", t_hessian.wall},
                         {"projected_hessian_seconds", t_projected.wall},
                         {"energy_cpu_seconds", t_energy.cpu},
                         {"gradient_cpu_seconds", t_gradient.cpu},
                         {"hessian_cpu_seconds", t_hessian.cpu},
                         {"projected_hessian_cpu_seconds", t_projected.cpu},
                         {"repeats", repeats}});
    }
  }
  std::ofstream(out + "/bench_energy.json") << results.dump(2) << '\n';
  std::printf("wrote %s/bench_energy.json and %s/bench_energy.csv\n", out.c_str(), out.c_str());
  return 0;
}
