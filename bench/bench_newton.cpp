// Benchmark of the Newton backend on the finger with fixed base: K = 8, η = 1e-4, from the linear interpolation,
// to ‖∇E‖ <= 1e-9 ‖∇E₀‖ (or until no step decreases E any more: the
// round-off floor of ‖∇E‖). Reports iterations and time to the paper's
// criterion and to the tight tolerance, the time per iteration split into
// assembly, factorisation and line search, and peak memory; writes JSON.
//
//   bench_newton [--data DIR] [--out DIR] [--threads N]

#include <sys/resource.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/solver.h>
#include <string>

#include "options.h"

int main(int argc, char** argv) {
  shellnewton::retain_freed_memory();  // as the command-line tool does
  auto options_given = shellnewton::bench::parse_options(argc, argv, {{"data", SHELLNEWTON_DATA_DIR}, {"out", "."}, {"threads", "2"}});
  const std::string data = options_given["data"], out = options_given["out"];
  const int threads = std::stoi(options_given["threads"]);
  using namespace shellnewton;
  PathEnergy path = bench::fixed_base_finger(data);
  Eigen::VectorXd x = path.linear_interpolation(), grad;
  path.set_threads(threads);
  const double initial_norm = (path.gradient(x, grad), grad.norm());
  const double paper = paper_gradient_tolerance(path);

  SolverOptions options;
  options.threads = threads;
  options.gradient_tolerance = 1e-9 * initial_norm;
  options.max_iterations = 100;
  options.progress = [](const IterationRecord& r) {
    std::printf("%3d  E = %.15g  |grad| = %.3e  t = %.3g  shift = %.2e  %.2f s\n", r.iteration, r.path_energy,
                r.gradient_norm, r.step_length, r.regularization, r.seconds);
    return true;
  };
  const SolverSummary s = solve(path, options, x);

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  nlohmann::json j = bench::solve_record(path, s, x);
  j["scene"] = "finger, fixed base, K = 8, eta = 1e-4, linear interpolation";
  j["threads"] = threads;
  j["peak_memory_mb"] = usage.ru_maxrss / 1024.0;
  const int paper_iteration = j["paper_criterion_iteration"];
  const double paper_seconds = j["paper_criterion_seconds"], per_iteration = j["seconds_per_iteration"];
  std::printf("%s after %d iterations (%ld factorisations, %ld CG iterations, %ld Hessians): E = %.15g, |grad| = %.3e (tight %.3e, paper %.3e)\n",
              to_string(s.status).c_str(), s.iterations, s.factorizations, s.krylov_iterations, s.hessian_evaluations, s.path_energy, s.gradient_norm,
              options.gradient_tolerance, paper);
  std::printf("paper criterion at iteration %d (%.2f s); wall %.2f s, %.3f s/iteration: assembly %.2f s, "
              "factorisation %.2f s, line search %.2f s; peak memory %.0f MB\n",
              paper_iteration, paper_seconds, s.timings.total, per_iteration, s.timings.assembly,
              s.timings.factorization, s.timings.line_search, usage.ru_maxrss / 1024.0);
  std::ofstream(out + "/bench_newton.json") << j.dump(2) << '\n';
  std::printf("wrote %s/bench_newton.json\n", out.c_str());
  return 0;
}
