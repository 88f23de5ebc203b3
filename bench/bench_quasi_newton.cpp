// Benchmark of the quasi-Newton backends dfp and lbfgs on the finger with
// fixed base (dfp is the paper's method): K = 8, η = 1e-4, from the linear
// interpolation, to the paper's criterion ‖∇E‖² < 1e-8·K·n, each run capped
// at a wall-clock limit (through the progress callback: status
// "interrupted" then says where it stood). The runs go concurrently, one
// thread each (--concurrent 0: one after the other on --threads threads).
// newton, in the default methods, runs in the same program to the same
// criterion, so that its row is measured with the others.
// Writes bench_quasi_newton.json, a table as bench_quasi_newton.csv and the
// thinned-out histories as bench_quasi_newton_history.csv.
//
//   bench_quasi_newton [--data DIR] [--out DIR] [--minutes M] [--steps K]
//                      [--methods dfp,lbfgs,newton] [--memory 0 | m1,m2,...] [--threads N] [--concurrent 1]
//
// --memory applies to dfp and lbfgs (one run per value); the other methods run once.

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/solver.h>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "options.h"

namespace {

using namespace shellnewton;

struct Run {
  Backend backend;
  int memory;
  SolverSummary summary;
};

// The figures of a run for the table.
nlohmann::json figures(const std::string& method, int memory, const SolverSummary& s, int history_stride) {
  const long energy_only = s.energy_evaluations - s.gradient_evaluations;
  const double iterations = std::max(s.iterations, 1);
  nlohmann::json history = nlohmann::json::array();
  for (std::size_t i = 0; i < s.history.size(); ++i)
    if (i % history_stride == 0 || i + 1 == s.history.size()) {
      const IterationRecord& r = s.history[i];
      history.push_back({r.iteration, r.path_energy, r.gradient_norm, r.step_length, r.seconds,
                         r.energy_evaluations, r.gradient_evaluations});
    }
  return {{"method", method},
          {"memory", memory},
          {"status", to_string(s.status)},
          {"message", s.message},
          {"iterations", s.iterations},
          {"energy_only_evaluations", energy_only},
          {"gradient_evaluations", s.gradient_evaluations},
          {"energies_per_iteration", energy_only / iterations},
          {"gradients_per_iteration", s.gradient_evaluations / iterations},
          {"skipped_updates", s.skipped_updates},
          {"path_energy", s.path_energy},
          {"initial_gradient_norm", s.initial_gradient_norm},
          {"final_gradient_norm", s.gradient_norm},
          {"paper_tolerance", s.gradient_tolerance},
          {"paper_criterion_met", s.paper_criterion_met},
          {"wall_seconds", s.timings.total},
          {"seconds_per_iteration", s.timings.total / iterations},
          {"history_columns", {"iteration", "E", "gradient_norm", "step", "seconds", "energy_evaluations",
                               "gradient_evaluations"}},
          {"history", history}};
}

}  // namespace

int main(int argc, char** argv) {
  auto given = bench::parse_options(argc, argv,
                                    {{"data", SHELLNEWTON_DATA_DIR},
                                     {"out", "."},
                                     {"minutes", "30"},
                                     {"steps", "8"},
                                     {"methods", "dfp,lbfgs,newton"},
                                     {"memory", "0"},
                                     {"threads", "1"},
                                     {"concurrent", "1"}});
  const std::string data = given["data"], out = given["out"];
  const double cap_seconds = 60 * std::stod(given["minutes"]);
  const int steps = std::stoi(given["steps"]), threads = std::stoi(given["threads"]);

  std::vector<Run> runs;
  for (const std::string& method : bench::split(given["methods"])) {
    const Backend backend = backend_from_string(method);
    if (backend != Backend::kDfp && backend != Backend::kLbfgs) {
      runs.push_back({backend, 0, {}});
      continue;
    }
    for (const std::string& memory : bench::split(given["memory"])) runs.push_back({backend, std::stoi(memory), {}});
  }

  auto run = [&](Run& r) {
    PathEnergy path = bench::fixed_base_finger(data, steps);
    Eigen::VectorXd x = path.linear_interpolation();
    SolverOptions options;
    options.backend = r.backend;
    options.memory = r.memory;
    options.threads = threads;
    options.max_iterations = 100000000;  // the wall-clock cap decides
    const std::string label = to_string(r.backend) + " m=" + std::to_string(r.memory);
    options.progress = [&](const IterationRecord& i) {
      if (i.iteration % 1000 == 0)
        std::printf("%s %7d  E = %.12g  |grad| = %.3e  evaluations %ld E, %ld grad  %.1f s\n", label.c_str(),
                    i.iteration, i.path_energy, i.gradient_norm, i.energy_evaluations, i.gradient_evaluations,
                    i.seconds);
      std::fflush(stdout);
      return i.seconds < cap_seconds;
    };
    r.summary = solve(path, options, x);
    std::printf("%s: %s (%s)\n", label.c_str(), to_string(r.summary.status).c_str(), r.summary.message.c_str());
  };
  if (given["concurrent"] == "1") {
    std::vector<std::thread> workers;
    for (Run& r : runs) workers.emplace_back(run, std::ref(r));
    for (auto& w : workers) w.join();
  } else {
    for (Run& r : runs) run(r);
  }

  nlohmann::json table = nlohmann::json::array();
  for (const Run& r : runs) table.push_back(figures(to_string(r.backend), r.memory, r.summary, 100));
  nlohmann::json j = {{"scene", "finger, fixed base, K = " + std::to_string(steps) + ", eta = 1e-4, linear interpolation"},
                      {"threads_per_run", threads},
                      {"concurrent", given["concurrent"] == "1"},
                      {"cap_minutes", std::stod(given["minutes"])},
                      {"runs", table}};

  std::ofstream csv(out + "/bench_quasi_newton.csv"), history(out + "/bench_quasi_newton_history.csv");
  csv << "method,memory,status,iterations,energy_only_evaluations,gradient_evaluations,seconds_per_iteration,"
         "wall_seconds,final_gradient_norm,paper_tolerance,path_energy\n";
  history << "method,memory,iteration,path_energy,gradient_norm,step,seconds,energy_evaluations,gradient_evaluations\n";
  std::printf("\n%-8s %4s %-15s %9s %10s %10s %8s %10s %10s %10s %16s\n", "method", "m", "status", "iterations",
              "E evals", "grad evals", "s/iter", "wall s", "|grad|", "paper tol", "E");
  auto row = [&](const std::string& method, int memory, const std::string& status, long iterations, long energies,
                 long gradients, double per_iteration, double wall, double gradient_norm, double tolerance,
                 double energy) {
    std::printf("%-8s %4d %-15s %9ld %10ld %10ld %8.4f %10.1f %10.3e %10.3e %16.12g\n", method.c_str(), memory,
                status.c_str(), iterations, energies, gradients, per_iteration, wall, gradient_norm, tolerance, energy);
    csv << method << ',' << memory << ',' << status << ',' << iterations << ',' << energies << ',' << gradients << ','
        << per_iteration << ',' << wall << ',' << gradient_norm << ',' << tolerance << ',' << energy << '\n';
  };
  for (const auto& r : table) {
    row(r["method"], r["memory"], r["status"], r["iterations"], r["energy_only_evaluations"],
        r["gradient_evaluations"], r["seconds_per_iteration"], r["wall_seconds"], r["final_gradient_norm"],
        r["paper_tolerance"], r["path_energy"]);
    for (const auto& h : r["history"]) {
      history << std::string(r["method"]) << ',' << int(r["memory"]);
      for (const auto& value : h) history << ',' << value;
      history << '\n';
    }
  }
  std::ofstream(out + "/bench_quasi_newton.json") << j.dump(1) << '\n';
  std::printf("wrote %s/bench_quasi_newton.{json,csv} and bench_quasi_newton_history.csv\n", out.c_str());
  return 0;
}
