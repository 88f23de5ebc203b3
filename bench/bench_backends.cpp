// Every second-order backend (docs/backends.md) on the finger (fixed base,
// K = 8, η = 1e-4) and the cactus (fixed bottom, K = 8, η = 1e-3), from the
// linear interpolation, to one common tolerance ‖∇E‖ <= rtol · ‖∇E₀‖. Per
// run: status, iterations, Hessian evaluations, linear solves,
// factorisations, Krylov iterations, wall time, time per iteration, final
// ‖∇E‖ and path energy, and the time at which the paper's criterion was met;
// per scene with a newton run, each run's wall time over newton's
// (wall_ratio_to_newton; printed against the targets on the finger:
// ipopt <= 2, newton-cg <= 3). The histories go to the JSON for the chart of
// ‖∇E‖ against wall time (plot_convergence.py).
//
//   bench_backends [--data DIR] [--out DIR] [--threads N] [--rtol R]
//                  [--scenes finger,cactus] [--backends newton,newton-cg,kinsol,kinsol-krylov,ipopt]
//                  [--max-iter N] [--minutes M]
//
// Each run stops (status interrupted) after M minutes of wall time, so that
// a backend that stalls (kinsol's direct variant takes about 75 short
// line-search steps on the finger) still says where it stood.
// kinsol-krylov is the kinsol backend with the Newton–Krylov linear solver.

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>
#include <sstream>
#include <string>
#include <vector>

#include "options.h"

namespace {

using namespace shellnewton;

struct BenchScene {
  std::string name, start, end, fixed;
  double eta = 0.0;
};

const BenchScene kScenes[] = {
    {"finger", "finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt", 1e-4},
    {"cactus", "cactus/cactus0.ply", "cactus/cactus1.ply", "cactus/cactus_fixed.txt", 1e-3},
};

PathEnergy load(const BenchScene& scene, const std::string& data) {
  return bench::load_path(data, scene.start, scene.end, scene.fixed, scene.eta, 8);
}

/// The solver options of a backend label ("kinsol-krylov": kinsol with Newton–Krylov).
SolverOptions options_for(const std::string& label) {
  SolverOptions options;
  const bool krylov = label == "kinsol-krylov";
  options.backend = backend_from_string(krylov ? "kinsol" : label);
  if (krylov) options.kinsol_linear_solver = KinsolLinearSolver::kKrylov;
  return options;
}

nlohmann::json run(const BenchScene& scene, const std::string& label, const std::string& data, int threads,
                   double rtol, int max_iterations, double minutes) {
  PathEnergy path = load(scene, data);
  path.set_threads(threads);
  Eigen::VectorXd x = path.linear_interpolation(), grad;
  const double initial_norm = (path.gradient(x, grad), grad.norm());
  SolverOptions options = options_for(label);
  options.threads = threads;
  options.gradient_tolerance = rtol * initial_norm;
  options.max_iterations = max_iterations;
  options.progress = [&](const IterationRecord& r) {
    std::printf("  %s %s %4d  E = %.15g  |grad| = %.3e  %.2f s\n", scene.name.c_str(), label.c_str(), r.iteration,
                r.path_energy, r.gradient_norm, r.seconds);
    std::fflush(stdout);
    return r.seconds < 60.0 * minutes;
  };
  const SolverSummary s = solve(path, options, x);
  nlohmann::json record = bench::solve_record(path, s, x);
  record["scene"] = scene.name;
  record["backend"] = label;  // kinsol's variants apart
  return record;
}

void write_json(const std::string& out, int threads, double rtol, double minutes, const nlohmann::json& runs) {
  const nlohmann::json all = {{"threads", threads}, {"rtol", rtol}, {"minutes", minutes}, {"runs", runs}};
  std::ofstream(out + "/bench_backends.json") << all.dump(1) << '\n';
}

// The speed targets on the finger, as multiples of newton's wall time.
double target_ratio(const std::string& scene, const std::string& backend) {
  if (scene != "finger") return 0.0;
  return backend == "ipopt" ? 2.0 : backend == "newton-cg" ? 3.0 : 0.0;
}

// wall_ratio_to_newton for the scene's runs (from first_run on), when newton is among them; printed with the targets.
void add_ratios_to_newton(const BenchScene& scene, nlohmann::json& runs, std::size_t first_run) {
  double newton = 0.0;
  for (std::size_t k = first_run; k < runs.size(); ++k)
    if (runs[k]["backend"] == "newton") newton = runs[k]["wall_seconds"].get<double>();
  if (newton <= 0.0) return;
  std::printf("%s, wall time against newton's %.2f s:", scene.name.c_str(), newton);
  for (std::size_t k = first_run; k < runs.size(); ++k) {
    const std::string label = runs[k]["backend"].get<std::string>();
    const double ratio = runs[k]["wall_seconds"].get<double>() / newton, target = target_ratio(scene.name, label);
    runs[k]["wall_ratio_to_newton"] = ratio;
    std::printf("  %s %.2f", label.c_str(), ratio);
    if (target > 0) std::printf(" (target <= %.0f: %s)", target, ratio <= target ? "met" : "missed");
  }
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();  // as the command-line tool does
  auto given = bench::parse_options(argc, argv,
                                    {{"data", SHELLNEWTON_DATA_DIR},
                                     {"out", "."},
                                     {"threads", "2"},
                                     {"rtol", "1e-9"},
                                     {"scenes", "finger,cactus"},
                                     {"backends", "newton,newton-cg,kinsol,kinsol-krylov,ipopt"},
                                     {"max-iter", "500"},
                                     {"minutes", "10"}});
  const int threads = std::stoi(given["threads"]), max_iterations = std::stoi(given["max-iter"]);
  const double rtol = std::stod(given["rtol"]), minutes = std::stod(given["minutes"]);
  nlohmann::json runs = nlohmann::json::array();
  std::ofstream csv(given["out"] + "/bench_backends.csv");
  csv << "scene,backend,status,iterations,hessian_evaluations,linear_solves,factorizations,krylov_iterations,"
         "wall_seconds,seconds_per_iteration,final_gradient_norm,path_energy,paper_criterion_seconds\n";
  try {
    for (const std::string& scene_name : bench::split(given["scenes"])) {
      const BenchScene* scene = nullptr;
      for (const BenchScene& s : kScenes)
        if (s.name == scene_name) scene = &s;
      if (!scene) throw InputError("unknown scene '" + scene_name + "' (known: finger, cactus)");
      const std::size_t first_run = runs.size();
      for (const std::string& backend : bench::split(given["backends"])) {
        const nlohmann::json r = run(*scene, backend, given["data"], threads, rtol, max_iterations, minutes);
        runs.push_back(r);
        std::printf("%s %s: %s after %d iterations, %ld Hessians, %ld solves, %ld factorisations, %ld Krylov; "
                    "%.2f s (%.3f s/iteration); |grad| %.3e, E = %.15g\n",
                    scene_name.c_str(), backend.c_str(), r["status"].get<std::string>().c_str(),
                    r["iterations"].get<int>(), r["hessian_evaluations"].get<long>(),
                    r["linear_solves"].get<long>(), r["factorizations"].get<long>(),
                    r["krylov_iterations"].get<long>(), r["wall_seconds"].get<double>(),
                    r["seconds_per_iteration"].get<double>(), r["gradient_norm"].get<double>(),
                    r["path_energy"].get<double>());
        char line[512];
        std::snprintf(line, sizeof line, "%s,%s,%s,%d,%ld,%ld,%ld,%ld,%.4f,%.4f,%.6e,%.15g,%.4f\n", scene_name.c_str(),
                      backend.c_str(), r["status"].get<std::string>().c_str(), r["iterations"].get<int>(),
                      r["hessian_evaluations"].get<long>(), r["linear_solves"].get<long>(),
                      r["factorizations"].get<long>(), r["krylov_iterations"].get<long>(),
                      r["wall_seconds"].get<double>(), r["seconds_per_iteration"].get<double>(),
                      r["gradient_norm"].get<double>(), r["path_energy"].get<double>(),
                      r["paper_criterion_seconds"].get<double>());
        csv << line << std::flush;
        write_json(given["out"], threads, rtol, minutes, runs);
      }
      add_ratios_to_newton(*scene, runs, first_run);
      write_json(given["out"], threads, rtol, minutes, runs);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_backends: %s\n", e.what());
    return 1;
  }
  std::printf("wrote %s/bench_backends.json and bench_backends.csv\n", given["out"].c_str());
  return 0;
}
