// Work against precision of one solve of a scene: the error along the run,
// from the iterates themselves (SolverOptions::iterate_observer), so that no
// shell is written per iteration. A reference minimiser (a path this program
// wrote with --write-path, converged as far as round-off allows) gives the
// errors: |E − E*| / |E*| and the largest vertex distance over all shells
// relative to the start shell's bounding-box diagonal. The run reads the scene
// file as `shellnewton solve` does and runs the cascade driver, so that
// `--levels auto` is the CLI's cascade; the clock includes decimation,
// prolongation and temporal refinement, and errors are recorded on the finest
// level only (a coarse path is no point of the fine problem; when the budget
// ends temporal refinement, final_steps < steps and the final errors are null).
//
//   bench_work_precision --scene S.toml [--backend newton] [--levels 1|auto|L] [--steps 0 (the scene's)]
//                        [--gtol -1] [--paper-factor 1] [--max-iter 100000] [--max-time 60] [--threads 1]
//                        [--reference DIR] [--write-path DIR] [--second-order-check 1]
//                        [--out bench/results] [--name NAME]
//
// A negative --gtol stops at paper-factor × the paper's criterion (1: the
// criterion itself; a run that should go past it for the diagram: 1e-3).
//
// Writes OUT/NAME.json: the run's settings, status, counts summed over the
// level solves, wall time, peak memory, final errors and the history
// [{seconds, level, iteration, path_energy, gradient_norm, energy_error, vertex_error}].

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/output.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "cli/cascade_settings.h"
#include "cli/command.h"
#include "cli/scene.h"
#include "options.h"

namespace {

using namespace shellnewton;
using Clock = std::chrono::steady_clock;

// The distance of a path to the reference path, per the header.
struct ReferenceErrors {
  std::vector<Vertices> shells;
  double energy = 0.0, size = 1.0;

  double energy_error(double e) const { return std::abs(e - energy) / std::abs(energy); }
  double vertex_error(const std::vector<Vertices>& path) const {
    double largest = 0.0;
    for (std::size_t k = 0; k < path.size(); ++k)
      largest = std::max(largest, (path[k] - shells[k]).rowwise().norm().maxCoeff());
    return largest / size;
  }
};

// Counts summed over the level solves (the cascade's or the single solve).
struct Totals {
  long iterations = 0, energy_evaluations = 0, gradient_evaluations = 0, hessian_evaluations = 0, linear_solves = 0,
       factorizations = 0, krylov_iterations = 0;
  void add(const SolverSummary& s) {
    iterations += s.iterations;
    energy_evaluations += s.energy_evaluations;
    gradient_evaluations += s.gradient_evaluations;
    hessian_evaluations += s.hessian_evaluations;
    linear_solves += s.linear_solves;
    factorizations += s.factorizations;
    krylov_iterations += s.krylov_iterations;
  }
  nlohmann::json json() const {
    return {{"iterations", iterations},
            {"energy_evaluations", energy_evaluations},
            {"gradient_evaluations", gradient_evaluations},
            {"hessian_evaluations", hessian_evaluations},
            {"linear_solves", linear_solves},
            {"factorizations", factorizations},
            {"krylov_iterations", krylov_iterations}};
  }
};

nlohmann::json number_or_null(double value) { return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(); }

int run(std::map<std::string, std::string> o) {
  const Clock::time_point started = Clock::now();
  const auto elapsed = [started] { return std::chrono::duration<double>(Clock::now() - started).count(); };

  cli::SolveSettings settings;
  settings.scene = o["scene"];
  cli::read_scene(settings, [](const std::string&) { return false; });
  if (std::stoi(o["steps"]) < 0) throw InputError("--steps " + o["steps"] + ": K must be >= 1 (0: the scene's)");
  if (std::stoi(o["steps"]) > 0) settings.steps = std::stoi(o["steps"]);
  settings.backend = o["backend"];
  settings.auto_levels = o["levels"] == "auto";
  settings.levels = settings.auto_levels ? 1 : std::stoi(o["levels"]);
  cli::Shells shells = cli::read_shells({settings.start, settings.end});
  shells.vertices[0] *= settings.start_scale;
  shells.vertices[1] *= settings.end_scale;
  const std::vector<int> fixed =
      settings.fixed.empty() ? std::vector<int>{} : read_vertex_indices(settings.fixed, shells.topology.num_vertices);
  const PathEnergy finest(shells.topology, shells.vertices[0], shells.vertices[1], settings.steps, settings.material,
                          fixed);

  std::optional<ReferenceErrors> reference;
  if (!o["reference"].empty()) {
    reference.emplace();
    reference->shells = read_solved_path(o["reference"], shells.topology, shells.vertices[0], shells.vertices[1]);
    if (static_cast<int>(reference->shells.size()) != settings.steps + 1)
      throw InputError(o["reference"] + ": the reference path has another K than the run");
    reference->energy = finest.energy(finest.unknowns(reference->shells));
    const Vertices& m0 = shells.vertices[0];
    reference->size = (m0.colwise().maxCoeff() - m0.colwise().minCoeff()).norm();
  }

  SolverOptions base;
  base.backend = backend_from_string(settings.backend);
  const double paper_tolerance = paper_gradient_tolerance(finest);
  base.gradient_tolerance =
      std::stod(o["gtol"]) >= 0 ? std::stod(o["gtol"]) : std::stod(o["paper-factor"]) * paper_tolerance;
  base.max_iterations = std::stoi(o["max-iter"]);
  base.threads = std::stoi(o["threads"]);
  // 0 for huge paths: the check factorises the Hessian of the whole path (then status stationary).
  base.second_order_check = o["second-order-check"] != "0";
  const double budget = std::stod(o["max-time"]);
  // The budget covers the whole run (every level and temporal refinement).
  base.progress = [&](const IterationRecord&) { return budget <= 0 || elapsed() < budget; };
  std::string levels_note;  // (the run records the levels it got)
  Hierarchy hierarchy = cli::build_hierarchy(settings, shells, fixed, base.backend, levels_note);
  const int level_count = hierarchy.num_levels();
  CascadeOptions cascade = cli::cascade_options(settings, base, {base.backend}, level_count, std::nullopt);

  nlohmann::json history = nlohmann::json::array();
  Totals totals;
  int solves = 0;
  long finest_iterations = 0;  // of the finest level's solves (none when the budget ends the cascade earlier)
  double finest_seconds = 0.0;
  double paper_criterion_seconds = -1.0;
  cascade.level_solver = [&](PathEnergy& level, const SolverOptions& level_options, Eigen::VectorXd& y) {
    SolverOptions observed = level_options;
    // An iteration that meets the tolerance as the budget passes converges
    // (the backends test the tolerance after the progress callback).
    observed.progress = [&, tolerance = level_options.gradient_tolerance](const IterationRecord& r) {
      return budget <= 0 || elapsed() < budget || r.gradient_norm <= tolerance;
    };
    const bool on_finest = level.num_vertices() == finest.num_vertices() && level.steps() == finest.steps();
    const int index = solves++;
    observed.iterate_observer = [&, on_finest, index](const IterationRecord& r, const Eigen::VectorXd& x) {
      nlohmann::json point = {{"seconds", elapsed()},         {"solve", index},
                              {"finest", on_finest},          {"iteration", r.iteration},
                              {"path_energy", r.path_energy}, {"gradient_norm", r.gradient_norm}};
      if (on_finest && reference) {
        point["energy_error"] = reference->energy_error(r.path_energy);
        point["vertex_error"] = reference->vertex_error(level.shells(x));
      }
      if (on_finest && paper_criterion_seconds < 0 && r.gradient_norm < paper_tolerance)
        paper_criterion_seconds = point["seconds"];
      history.push_back(point);
    };
    const SolverSummary solved = solve(level, observed, y);
    totals.add(solved);
    if (on_finest) {
      finest_iterations += solved.iterations;
      finest_seconds += solved.timings.total - solved.timings.second_order_check;  // the method's own time
    }
    return solved;
  };
  const CascadeResult result = solve_cascade(cascade_levels(std::move(hierarchy)), settings.material, cascade);
  const double wall = elapsed();
  // A budget that ends temporal refinement early leaves a path of fewer steps:
  // no point of the problem, so no errors (and no path to write).
  const bool full_path = result.steps == finest.steps();
  if (!o["write-path"].empty()) {
    if (!full_path)
      throw InputError("the budget ended the run before the path had K = " + std::to_string(finest.steps()) +
                       " steps: no path to write to " + o["write-path"]);
    prepare_output_directory(o["write-path"]);
    write_solve_output(o["write-path"], finest, result.summary, finest.unknowns(result.shells));
  }

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const SolverSummary& s = result.summary;
  nlohmann::json record = {
      {"scene", settings.scene},
      {"backend", settings.backend},
      {"levels_asked", o["levels"]},
      {"levels", level_count},
      {"steps", settings.steps},
      {"final_steps", result.steps},
      {"vertices", finest.num_vertices()},
      {"unknowns", finest.num_unknowns()},
      {"eta", settings.material.eta},
      {"threads", base.threads},
      {"second_order_check", base.second_order_check},
      {"max_time", budget},
      {"status", to_string(s.status)},
      {"stopped_by_budget", budget > 0 && wall >= budget &&
                                (s.status == Status::kInterrupted || s.status == Status::kTimeLimit)},
      {"message", s.message},
      {"converged", s.converged()},
      {"path_energy", s.path_energy},
      {"gradient_norm", s.gradient_norm},
      {"gradient_tolerance", s.gradient_tolerance},
      {"paper_gradient_tolerance", paper_tolerance},
      {"paper_criterion_seconds", paper_criterion_seconds},
      {"finest_iterations", finest_iterations},
      {"totals", totals.json()},
      {"wall_seconds", wall},
      {"finest_seconds", finest_seconds},
      {"seconds_per_iteration", finest_iterations > 0 ? finest_seconds / static_cast<double>(finest_iterations) : 0.0},
      {"peak_rss_bytes", static_cast<double>(usage.ru_maxrss) * 1024.0},  // ru_maxrss is in KiB
      {"history", history}};
  nlohmann::json levels = nlohmann::json::array();
  for (const LevelSummary& l : result.per_level)
    levels.push_back({{"vertices", l.vertices},
                      {"steps", l.steps},
                      {"iterations", l.iterations},
                      {"seconds", l.seconds},
                      {"status", to_string(l.status)},
                      {"refinement_iterations", l.refinement_iterations},
                      {"refinement_seconds", l.refinement_seconds}});
  record["per_level"] = levels;
  if (reference) {
    record["reference"] = {{"path", o["reference"]}, {"path_energy", reference->energy}, {"size", reference->size}};
    record["energy_error"] = full_path ? number_or_null(reference->energy_error(s.path_energy)) : nlohmann::json();
    record["vertex_error"] = full_path ? number_or_null(reference->vertex_error(result.shells)) : nlohmann::json();
  }
  const std::string file = o["out"] + "/" + o["name"] + ".json";
  std::ofstream(file) << record.dump(1) << "\n";
  std::printf("%s %s levels %s: %s, %ld iterations on the finest level (%ld in all), E = %.12g, |grad E| = %.3g, "
              "%.2f s -> %s\n",
              settings.scene.c_str(), settings.backend.c_str(), o["levels"].c_str(), to_string(s.status).c_str(),
              finest_iterations, totals.iterations, s.path_energy, s.gradient_norm, wall, file.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();
  const auto o = bench::parse_options(argc, argv,
                                      {{"scene", ""},
                                       {"backend", "newton"},
                                       {"levels", "1"},
                                       {"steps", "0"},
                                       {"gtol", "-1"},
                                       {"paper-factor", "1"},
                                       {"max-iter", "100000"},
                                       {"max-time", "60"},
                                       {"threads", "1"},
                                       {"reference", ""},
                                       {"write-path", ""},
                                       {"second-order-check", "1"},
                                       {"out", "bench/results"},
                                       {"name", "work_precision"}});
  try {
    if (o.at("scene").empty()) throw InputError("--scene is required");
    return run(o);
  } catch (const InputError& e) {
    std::fprintf(stderr, "bench_work_precision: %s\n", e.what());
    return 1;
  } catch (const std::invalid_argument&) {
    std::fprintf(stderr, "bench_work_precision: a numeric option is not a number\n");
    return 1;
  }
}
