// The multilevel hierarchy (include/shellnewton/multilevel.h), two parts.
//
// timing: Hierarchy::build on the finger (fixed base), the cactus (fixed
//   bottom) and the 10 242-vertex sphere of Table 2 (to an ellipsoid
//   stretched 1.5x along x), 2, 3 and 4 levels: median wall and CPU seconds
//   over --repeats builds, and the level sizes.
// quality: plain quadrics (deformation weight 0) against deformation-aware
//   decimation (the weights of --weights) on two levels: the coarse path is
//   solved (newton, ‖∇E‖ <= rtol·‖∇E₀‖), prolongated, and its energy on the
//   fine level compared with the fine optimum E* (newton from the linear
//   interpolation); then the fine level is solved from the prolongated path:
//   its iterations and seconds beside those from the linear interpolation.
//   The prolongation alone is measured too: E* restricted to the coarse
//   level and prolongated back, relative to E*.
//
//   bench_decimation [--data DIR] [--out DIR] [--repeats N] [--steps K]
//                    [--rtol R] [--weights 0,3,10,30] [--quality finger,cactus]
//                    [--timing finger,cactus,sphere]
//
// Writes bench_decimation.json and bench_decimation_timing.csv,
// bench_decimation_quality.csv into --out.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/multilevel.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "options.h"

namespace {

using namespace shellnewton;

struct Scene {
  std::string name;
  Topology topology;
  Vertices start, end;
  std::vector<int> fixed;
  Material material;
};

Scene load(const std::string& data, const std::string& name) {
  Scene scene;
  scene.name = name;
  std::string start, end, fixed;
  if (name == "finger") {
    start = "finger/finger0.ply", end = "finger/finger1.ply", fixed = "finger/finger_fixed.txt";
    scene.material.eta = 1e-4;
  } else if (name == "cactus") {
    start = "cactus/cactus0.ply", end = "cactus/cactus1.ply", fixed = "cactus/cactus_fixed.txt";
  } else if (name == "sphere") {
    start = end = "sphere/sphere_PLY_0.ply";
  } else {
    std::fprintf(stderr, "bench_decimation: unknown scene %s\n", name.c_str());
    std::exit(1);
  }
  const Mesh a = read_mesh(data + "/" + start), b = read_mesh(data + "/" + end);
  scene.topology = build_topology(a.faces, static_cast<int>(a.vertices.rows()), start);
  scene.start = a.vertices;
  scene.end = b.vertices;
  if (name == "sphere") scene.end.col(0) *= 1.5;
  if (!fixed.empty()) scene.fixed = read_vertex_indices(data + "/" + fixed, scene.topology.num_vertices);
  return scene;
}

nlohmann::json timing(const Scene& scene, int levels, int repeats) {
  DecimationOptions options;
  options.levels = levels;
  std::vector<double> wall, cpu;
  std::vector<int> sizes;
  for (int r = 0; r < repeats; ++r) {
    const auto began = std::chrono::steady_clock::now();
    const std::clock_t cpu_began = std::clock();
    const Hierarchy hierarchy = Hierarchy::build(scene.topology, scene.start, scene.end, scene.fixed, options);
    cpu.push_back(static_cast<double>(std::clock() - cpu_began) / CLOCKS_PER_SEC);
    wall.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count());
    sizes.clear();
    for (int l = 0; l < hierarchy.num_levels(); ++l) sizes.push_back(hierarchy.level(l).topology.num_vertices);
  }
  std::printf("timing %-7s levels %d: median %.3f s wall, %.3f s CPU; vertices", scene.name.c_str(), levels,
              bench::median(wall), bench::median(cpu));
  for (int n : sizes) std::printf(" %d", n);
  std::printf("\n");
  std::fflush(stdout);
  return {{"scene", scene.name}, {"levels_asked", levels}, {"levels", sizes.size()}, {"vertices", sizes},
          {"median_wall_seconds", bench::median(wall)}, {"median_cpu_seconds", bench::median(cpu)}, {"wall_seconds", wall},
          {"cpu_seconds", cpu}, {"fixed", scene.fixed.size()}};
}

struct Solved {
  Eigen::VectorXd x;
  SolverSummary summary;
};

Solved solve_from(PathEnergy& path, Eigen::VectorXd x, double rtol) {
  Eigen::VectorXd grad;
  path.gradient(x, grad);
  SolverOptions options;
  options.gradient_tolerance = rtol * grad.norm();
  options.max_iterations = 500;
  Solved solved;
  solved.summary = solve(path, options, x);
  solved.x = std::move(x);
  return solved;
}

nlohmann::json quality(const Scene& scene, const std::vector<double>& weights, int steps, double rtol) {
  PathEnergy fine_reference(scene.topology, scene.start, scene.end, steps, scene.material, scene.fixed);
  const double linear_energy = fine_reference.energy(fine_reference.linear_interpolation());
  const Solved reference = solve_from(fine_reference, fine_reference.linear_interpolation(), rtol);
  const double optimum = fine_reference.energy(reference.x);
  std::printf("quality %-7s fine from the linear interpolation: E = %.10g (linear %.10g), %d iterations, %.2f s, %s\n",
              scene.name.c_str(), optimum, linear_energy, reference.summary.iterations,
              reference.summary.timings.total, to_string(reference.summary.status).c_str());
  std::fflush(stdout);
  nlohmann::json out = {{"scene", scene.name},
                        {"steps", steps},
                        {"eta", scene.material.eta},
                        {"rtol", rtol},
                        {"fine_vertices", scene.topology.num_vertices},
                        {"fine_optimum", optimum},
                        {"linear_interpolation_energy", linear_energy},
                        {"fine_from_linear_iterations", reference.summary.iterations},
                        {"fine_from_linear_seconds", reference.summary.timings.total},
                        {"fine_from_linear_status", to_string(reference.summary.status)},
                        {"runs", nlohmann::json::array()}};
  for (double weight : weights) {
    DecimationOptions options;
    options.levels = 2;
    options.deformation_weight = weight;
    options.material = scene.material;
    const Hierarchy hierarchy = Hierarchy::build(scene.topology, scene.start, scene.end, scene.fixed, options);
    const Level& coarse = hierarchy.level(0);
    PathEnergy coarse_path(coarse.topology, coarse.start, coarse.end, steps, scene.material, coarse.fixed_vertices);
    const Solved coarse_solved = solve_from(coarse_path, coarse_path.linear_interpolation(), rtol);
    PathEnergy fine_path(scene.topology, scene.start, scene.end, steps, scene.material, scene.fixed);
    const Eigen::VectorXd prolongated = fine_path.unknowns(hierarchy.prolongate(0, coarse_path.shells(coarse_solved.x)));
    const double prolongated_energy = fine_path.energy(prolongated);
    const Solved fine_solved = solve_from(fine_path, prolongated, rtol);
    const double gap = (prolongated_energy - optimum) / optimum;
    // The prolongation alone: the fine optimum restricted to the coarse level and carried back.
    std::vector<Vertices> restricted;
    for (const Vertices& shell : fine_reference.shells(reference.x)) {
      Vertices coarse_shell(coarse.topology.num_vertices, 3);
      for (int i = 0; i < coarse_shell.rows(); ++i)
        coarse_shell.row(i) = shell.row(coarse.finest_vertex[static_cast<std::size_t>(i)]);
      restricted.push_back(std::move(coarse_shell));
    }
    const double restricted_gap =
        (fine_path.energy(fine_path.unknowns(hierarchy.prolongate(0, restricted))) - optimum) / optimum;
    std::printf("quality %-7s weight %-5g: %d coarse vertices, coarse %d it %.2f s; prolongated E = %.10g "
                "((E - E*)/E* = %.3e; of the prolongated restricted optimum %.3e); fine from it %d it, %.2f s, E = %.10g, %s\n",
                scene.name.c_str(), weight, coarse.topology.num_vertices, coarse_solved.summary.iterations,
                coarse_solved.summary.timings.total, prolongated_energy, gap, restricted_gap, fine_solved.summary.iterations,
                fine_solved.summary.timings.total, fine_path.energy(fine_solved.x),
                to_string(fine_solved.summary.status).c_str());
    std::fflush(stdout);
    out["runs"].push_back({{"deformation_weight", weight},
                           {"coarse_vertices", coarse.topology.num_vertices},
                           {"coarse_iterations", coarse_solved.summary.iterations},
                           {"coarse_seconds", coarse_solved.summary.timings.total},
                           {"coarse_status", to_string(coarse_solved.summary.status)},
                           {"prolongated_energy", prolongated_energy},
                           {"relative_gap_to_fine_optimum", gap},
                           {"restricted_optimum_relative_gap", restricted_gap},
                           {"fine_iterations", fine_solved.summary.iterations},
                           {"fine_seconds", fine_solved.summary.timings.total},
                           {"fine_energy", fine_path.energy(fine_solved.x)},
                           {"fine_status", to_string(fine_solved.summary.status)}});
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();
  auto options = bench::parse_options(argc, argv,
                                      {{"data", SHELLNEWTON_DATA_DIR},
                                       {"out", SHELLNEWTON_BENCH_RESULTS},
                                       {"repeats", "5"},
                                       {"steps", "4"},
                                       {"rtol", "1e-9"},
                                       {"weights", "0,3,10,30"},
                                       {"quality", "finger,cactus"},
                                       {"timing", "finger,cactus,sphere"}});
  const int repeats = std::stoi(options["repeats"]);
  nlohmann::json result = {{"timing", nlohmann::json::array()}, {"quality", nlohmann::json::array()}};
  std::ofstream timing_csv(options["out"] + "/bench_decimation_timing.csv");
  timing_csv << "scene,levels_asked,levels,vertices,median_wall_seconds,median_cpu_seconds\n";
  for (const std::string& name : bench::split(options["timing"])) {
    const Scene scene = load(options["data"], name);
    for (int levels : {2, 3, 4}) {
      const nlohmann::json record = timing(scene, levels, repeats);
      std::string sizes;
      for (int n : record["vertices"]) sizes += (sizes.empty() ? "" : " ") + std::to_string(n);
      timing_csv << name << ',' << levels << ',' << record["levels"] << ',' << sizes << ','
                 << record["median_wall_seconds"] << ',' << record["median_cpu_seconds"] << '\n';
      result["timing"].push_back(record);
    }
  }
  std::vector<double> weights;
  for (const std::string& w : bench::split(options["weights"])) weights.push_back(std::stod(w));
  std::ofstream quality_csv(options["out"] + "/bench_decimation_quality.csv");
  quality_csv << "scene,deformation_weight,coarse_vertices,relative_gap_to_fine_optimum,"
                 "restricted_optimum_relative_gap,fine_iterations,"
                 "fine_seconds,fine_from_linear_iterations,fine_from_linear_seconds\n";
  for (const std::string& name : bench::split(options["quality"])) {
    const nlohmann::json record =
        quality(load(options["data"], name), weights, std::stoi(options["steps"]), std::stod(options["rtol"]));
    for (const auto& run : record["runs"])
      quality_csv << name << ',' << run["deformation_weight"] << ',' << run["coarse_vertices"] << ','
                  << run["relative_gap_to_fine_optimum"] << ',' << run["restricted_optimum_relative_gap"] << ','
                  << run["fine_iterations"] << ','
                  << run["fine_seconds"] << ',' << record["fine_from_linear_iterations"] << ','
                  << record["fine_from_linear_seconds"] << '\n';
    result["quality"].push_back(record);
  }
  std::ofstream(options["out"] + "/bench_decimation.json") << result.dump(2) << '\n';
  return 0;
}
