// Large paths on one machine: icospheres of radius 2 growing to radius 1
// (bench/icosphere.h, levels 4..7: 2 562 to 163 842 vertices), η = 1e-4, no
// fixed vertices, from the linear interpolation to ‖∇E‖ <= gtol. Each case
// runs in a child process, so that its peak resident memory (ru_maxrss of
// wait4) is its own; the time cap stops a case (status interrupted) that
// would run longer. Per case: vertices, K, unknowns, Hessian entries,
// status, iterations, wall time, the split of time (assembly, linear
// algebra, line search), peak memory and peak memory per unknown.
//
//   bench_scale [--levels 4,5,6] [--steps 8] [--backends newton-cg,newton] [--gtol 1e-9]
//               [--threads 2] [--minutes 10] [--second-order-check auto] [--out bench/results] [--name bench_scale]
//
// --second-order-check: how the end point is checked (SecondOrderMethod:
// auto, inertia, estimate), or off (also 0; status stationary). The inertia
// factorises the whole path's Hessian, which at level 5 takes longer than
// the solve and from level 6 passes CHOLMOD's 32-bit limit; the estimate
// factorises only shell blocks (docs/stability.md, "The check at scale").
//
// Writes OUT/NAME.json and OUT/NAME.csv (plot_scale.py draws the chart).

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "icosphere.h"
#include "options.h"

namespace {

using namespace shellnewton;

struct Case {
  int level = 0, steps = 0;
  std::string backend;
};

// Runs one case in this (child) process and returns its record.
nlohmann::json run_case(const Case& c, double gtol, int threads, double minutes, const std::string& check) {
  const Mesh unit = bench::icosphere(c.level);
  const Topology topology = build_topology(unit.faces, static_cast<int>(unit.vertices.rows()), "icosphere");
  Material material;
  material.eta = 1e-4;
  PathEnergy path(topology, 2.0 * unit.vertices, unit.vertices, c.steps, material);
  path.set_threads(threads);
  SolverOptions options;
  options.backend = backend_from_string(c.backend);
  options.gradient_tolerance = gtol;
  options.second_order_check = check != "off" && check != "0";
  if (options.second_order_check) options.second_order_method = second_order_method_from_string(check == "1" ? "auto" : check);
  options.threads = threads;
  const auto begin = std::chrono::steady_clock::now();
  options.progress = [&](const IterationRecord&) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count() < 60.0 * minutes;
  };
  Eigen::VectorXd x = path.linear_interpolation();
  const SolverSummary summary = solve(path, options, x);
  nlohmann::json record = bench::solve_record(path, summary, x);
  record.erase("step_energies");
  record["level"] = c.level;
  record["unknowns"] = path.num_unknowns();
  record["hessian_nonzeros"] = path.hessian_nonzeros();
  return record;
}

// Runs the case in a child process and returns its record with the child's peak memory.
nlohmann::json run_isolated(const Case& c, double gtol, int threads, double minutes, const std::string& check) {
  rusage usage{};
  nlohmann::json record = bench::run_in_child(
      [&] {
        try {
          return run_case(c, gtol, threads, minutes, check);
        } catch (const std::exception& e) {
          return nlohmann::json{{"status", "error"}, {"message", e.what()}};
        }
      },
      &usage);
  if (record.is_null()) record = {{"status", "crashed"}};
  record["backend"] = c.backend;
  record["level"] = c.level;
  record["steps"] = c.steps;
  record["vertices"] = 10 * (1L << (2 * c.level)) + 2;
  record["peak_rss_bytes"] = static_cast<double>(usage.ru_maxrss) * 1024.0;  // ru_maxrss is in KiB
  // Processor time of the case (all threads): steadier than wall time on a shared machine.
  record["cpu_seconds"] = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                          1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  if (record.contains("unknowns"))
    record["peak_rss_bytes_per_unknown"] = record["peak_rss_bytes"].get<double>() / record["unknowns"].get<double>();
  return record;
}

}  // namespace

int main(int argc, char** argv) {
  auto o = bench::parse_options(argc, argv,
                                {{"levels", "4,5,6"},
                                 {"steps", "8"},
                                 {"backends", "newton-cg,newton"},
                                 {"gtol", "1e-9"},
                                 {"threads", "2"},
                                 {"minutes", "10"},
                                 {"second-order-check", "auto"},
                                 {"out", "bench/results"},
                                 {"name", "bench_scale"}});
  const double gtol = std::stod(o["gtol"]), minutes = std::stod(o["minutes"]);
  const int threads = std::stoi(o["threads"]);
  nlohmann::json results = nlohmann::json::array();
  std::printf("%-9s %5s %8s %2s %9s %11s %-12s %5s %9s %8s %8s %8s %8s %8s %9s %7s\n", "backend", "level", "vertices",
              "K", "unknowns", "hess_nnz", "status", "iter", "wall_s", "cpu_s", "asm_s", "linalg_s", "search_s",
              "check_s", "peak_MB", "B/unk");
  for (const std::string& level : bench::split(o["levels"]))
    for (const std::string& steps : bench::split(o["steps"]))
      for (const std::string& backend : bench::split(o["backends"])) {
        const Case c{std::stoi(level), std::stoi(steps), backend};
        nlohmann::json r = run_isolated(c, gtol, threads, minutes, o["second-order-check"]);
        const auto number = [&r](const char* key) { return r.contains(key) ? r[key].get<double>() : -1.0; };
        const auto timing = [&r](const char* key) {
          return r.contains("timings") && r["timings"].contains(key) ? r["timings"][key].get<double>() : -1.0;
        };
        std::printf("%-9s %5d %8ld %2d %9.0f %11.0f %-12s %5.0f %9.2f %8.2f %8.2f %8.2f %8.2f %8.2f %9.0f %7.0f\n",
                    backend.c_str(), c.level, r["vertices"].get<long>(), c.steps, number("unknowns"),
                    number("hessian_nonzeros"), r.value("status", std::string("?")).c_str(), number("iterations"),
                    number("wall_seconds"), number("cpu_seconds"), timing("assembly"), timing("factorization"),
                    timing("line_search"), timing("second_order_check"), number("peak_rss_bytes") / 1e6,
                    number("peak_rss_bytes_per_unknown"));
        std::fflush(stdout);
        results.push_back(r);
      }
  const std::string base = o["out"] + "/" + o["name"];
  std::ofstream(base + ".json") << results.dump(1) << "\n";
  std::ofstream csv(base + ".csv");
  csv << "backend,level,vertices,steps,unknowns,hessian_nonzeros,status,iterations,wall_seconds,cpu_seconds,"
         "assembly_seconds,"
         "linear_algebra_seconds,line_search_seconds,second_order_check_seconds,second_order_method,gradient_norm,"
         "peak_rss_bytes,peak_rss_bytes_per_unknown\n";
  for (const auto& r : results) {
    const auto field = [&r](const char* key) { return r.contains(key) ? r[key].dump() : std::string("-1"); };
    const auto timing = [&r](const char* key) {
      return r.contains("timings") && r["timings"].contains(key) ? r["timings"][key].dump() : std::string("-1");
    };
    csv << r["backend"].get<std::string>() << "," << field("level") << "," << field("vertices") << ","
        << field("steps") << "," << field("unknowns") << "," << field("hessian_nonzeros") << ","
        << r.value("status", std::string("?")) << "," << field("iterations") << "," << field("wall_seconds") << "," << field("cpu_seconds") << ","
        << timing("assembly") << "," << timing("factorization") << "," << timing("line_search") << ","
        << timing("second_order_check") << ","
        << (r.contains("second_order_method") && r["second_order_method"].is_string()
                ? r["second_order_method"].get<std::string>()
                : std::string("none"))
        << "," << field("gradient_norm") << "," << field("peak_rss_bytes") << "," << field("peak_rss_bytes_per_unknown")
        << "\n";
  }
  return 0;
}
