// The multilevel cascade (the paper's §8) across backends and numbers of
// levels: the finger (fixed base, K = 8, η = 1e-4), the cactus (fixed
// bottom, K = 8, η = 1e-3) and the 10 242-vertex sphere of Table 2 (radius 2
// → 1, K = 8, η = 1e-4), with --levels 1, 2, 3, 4 and auto. Second-order
// backends stop at ‖∇E‖ <= rtol·‖∇E₀‖ (∇E₀ at the finest level's linear
// interpolation, the same tolerance for every number of levels), dfp and
// lbfgs at the paper's criterion. Per run: iterations and seconds per level,
// the wall time (hierarchy included), the final ‖∇E‖ and E; the paper's §8
// figures are printed beside, and the targets on the finger are judged from
// the runs of one invocation.
//
//   bench_cascade [--data DIR] [--out DIR] [--threads N] [--rtol R] [--minutes M]
//                 [--scenes finger,cactus,sphere] [--backends newton,newton-cg,kinsol,ipopt,dfp,lbfgs]
//                 [--levels 1,2,3,4,auto] [--coarsest-steps 0] [--second-order-method auto]
//                 [--processes each|one] [--repeats N] [--tag NAME]
//
// Each run is a process of its own (bench::run_in_child), as a command is;
// --processes one runs them all in this one, where a run finds the heap of
// the runs before it grown already. --repeats N runs each case N times and
// keeps the run of median wall time (all N in wall_seconds_repeats): on this
// noisy machine one run's time can be 1.4 times the next one's. Each run
// stops (status interrupted) after M minutes of wall time. A backend label
// "a/b" runs backend a on the coarse levels and b on the finest.
// --coarsest-steps K0 sets K on the coarsest level (0: the cascade's rule,
// K halved per level down to 2; 8: no temporal refinement). --tag names the
// output files (bench_cascade_<tag>.json), so that partial reruns do not
// overwrite each other. --second-order-method: how the end point is checked
// (auto, inertia, estimate; docs/stability.md, "The check at scale").

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <stdexcept>
#include <nlohmann/json.hpp>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "options.h"

namespace {

using namespace shellnewton;
using Clock = std::chrono::steady_clock;

struct BenchScene {
  std::string name, start, end, fixed;
  double eta = 0.0, start_scale = 1.0;
};

const BenchScene kScenes[] = {
    {"finger", "finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt", 1e-4},
    {"cactus", "cactus/cactus0.ply", "cactus/cactus1.ply", "cactus/cactus_fixed.txt", 1e-3},
    {"sphere", "sphere/sphere_PLY_0.ply", "sphere/sphere_PLY_0.ply", "", 1e-4, 2.0},
};

struct Problem {
  Topology topology;
  Vertices start, end;
  std::vector<int> fixed;
  Material material;
};

Problem load(const BenchScene& scene, const std::string& data) {
  const Mesh a = read_mesh(data + "/" + scene.start), b = read_mesh(data + "/" + scene.end);
  Problem p{build_topology(a.faces, static_cast<int>(a.vertices.rows()), scene.start), a.vertices * scene.start_scale,
            b.vertices, {}, {}};
  if (!scene.fixed.empty()) p.fixed = read_vertex_indices(data + "/" + scene.fixed, p.topology.num_vertices);
  p.material.eta = scene.eta;
  return p;
}

/// "kinsol" (direct), "newton-cg", or "lbfgs/newton-cg": coarse levels / finest.
std::vector<Backend> backends_of(const std::string& label, int levels) {
  const std::size_t slash = label.find('/');
  if (slash == std::string::npos) return {backend_from_string(label)};
  std::vector<Backend> backends(static_cast<std::size_t>(levels), backend_from_string(label.substr(0, slash)));
  backends.back() = backend_from_string(label.substr(slash + 1));
  return backends;
}

nlohmann::json run(const BenchScene& scene, const Problem& problem, const std::string& label,
                   const std::string& levels_label, int threads, double rtol, double minutes, int coarsest_steps,
                   SecondOrderMethod check) {
  const Backend finest = backends_of(label, 1).back();
  // The tolerance is the benchmark's setting, not the cascade's work: untimed.
  double gradient_tolerance = -1.0;
  if (!gradient_only(finest)) {
    PathEnergy linear(problem.topology, problem.start, problem.end, 8, problem.material, problem.fixed);
    linear.set_threads(threads);
    Eigen::VectorXd grad;
    linear.gradient(linear.linear_interpolation(), grad);
    gradient_tolerance = rtol * grad.norm();
  }
  const Clock::time_point started = Clock::now();
  DecimationOptions decimation;
  const double turn = face_turn_degrees(problem.topology, problem.start, problem.end);
  decimation.levels = levels_label == "auto"
                          ? automatic_levels(problem.topology, problem.fixed, turn, automatic_levels_rule(finest, 0))
                          : std::stoi(levels_label);
  CascadeLevels levels = cascade_levels(
      Hierarchy::build(problem.topology, problem.start, problem.end, problem.fixed, decimation));
  const double hierarchy_seconds = std::chrono::duration<double>(Clock::now() - started).count();
  const int count = static_cast<int>(levels.levels.size());

  CascadeOptions options;
  options.steps = 8;
  options.coarsest_steps = coarsest_steps;
  options.backends = backends_of(label, count);
  options.base.threads = threads;
  options.base.second_order_method = check;
  if (gradient_only(finest)) {
    options.base.max_iterations = 100000000;  // the time cap stops them
  } else {
    options.base.gradient_tolerance = gradient_tolerance;
    options.base.max_iterations = 500;
  }
  options.base.progress = [&](const IterationRecord&) {
    return std::chrono::duration<double>(Clock::now() - started).count() < 60.0 * minutes;
  };
  options.on_stage = [&](const CascadeStage& s) {
    std::printf("  %s %s L=%s: level %d/%d, %d vertices, K = %d, %s%s\n", scene.name.c_str(), label.c_str(),
                levels_label.c_str(), s.level + 1, s.levels, s.vertices, s.steps, to_string(s.backend).c_str(),
                s.kind == CascadeStage::Kind::kRefineInTime ? " (temporal refinement)" : "");
    std::fflush(stdout);
  };
  const CascadeResult r = solve_cascade(levels, problem.material, options);
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();

  nlohmann::json per_level = nlohmann::json::array();
  for (const LevelSummary& l : r.per_level)
    per_level.push_back({{"vertices", l.vertices},
                         {"faces", l.faces},
                         {"steps", l.steps},
                         {"backend", to_string(l.backend)},
                         {"status", to_string(l.status)},
                         {"iterations", l.iterations},
                         {"refinement_iterations", l.refinement_iterations},
                         {"seconds", l.seconds},
                         {"refinement_seconds", l.refinement_seconds},
                         {"path_energy", l.path_energy},
                         {"gradient_norm", l.gradient_norm},
                         {"gradient_tolerance", l.gradient_tolerance}});
  return {{"scene", scene.name},
          {"backend", label},
          {"levels_asked", levels_label},
          {"levels", count},
          {"face_turn_degrees", turn},
          {"coarsest_steps", coarsest_steps},
          {"second_order_method", to_string(check)},
          {"status", to_string(r.summary.status)},
          {"message", r.summary.message},
          {"finest_iterations", r.per_level.back().iterations},
          {"wall_seconds", wall},
          {"hierarchy_seconds", hierarchy_seconds},
          {"gradient_norm", r.summary.gradient_norm},
          {"gradient_tolerance", r.summary.gradient_tolerance},
          {"path_energy", r.summary.path_energy},
          {"paper_criterion_met", r.summary.paper_criterion_met},
          {"per_level", per_level}};
}

/// The paper's §8 figures (finger, DFP, 2012 hardware), printed beside ours.
void print_paper() {
  std::printf("paper §8 (finger, 2000 nodes, DFP to its criterion): 1 level about 3e5 iterations, 2.5 h; "
              "4 levels (node factor 0.3) 628 s, 1616 / 4166 / 15 / 2033 iterations coarsest to finest\n");
}

const nlohmann::json* find_run(const nlohmann::json& runs, const std::string& scene, const std::string& backend,
                               const std::string& levels) {
  for (const nlohmann::json& r : runs)
    if (r["scene"] == scene && r["backend"] == backend && r["levels_asked"] == levels) return &r;
  return nullptr;
}

/// The fastest converged cascade (levels != "1") of `backend` on `scene`.
const nlohmann::json* best_cascade(const nlohmann::json& runs, const std::string& scene, const std::string& backend) {
  const nlohmann::json* best = nullptr;
  for (const nlohmann::json& r : runs)
    if (r["scene"] == scene && r["backend"] == backend && r["levels_asked"] != "1" && r["status"] == "converged" &&
        (!best || r["wall_seconds"].get<double>() < (*best)["wall_seconds"].get<double>()))
      best = &r;
  return best;
}

/// The cascade's targets on the finger (docs/multilevel.md), from this invocation's runs.
nlohmann::json judge_targets(const nlohmann::json& runs) {
  nlohmann::json targets = nlohmann::json::array();
  auto add = [&](const std::string& name, bool measured, double value, double limit, const std::string& detail) {
    targets.push_back({{"target", name}, {"measured", measured}, {"value", value}, {"limit", limit},
                       {"met", measured && value <= limit}, {"detail", detail}});
    std::printf("target %s: %s\n", name.c_str(),
                measured ? (std::to_string(value) + " (limit " + std::to_string(limit) + "): " +
                            (value <= limit ? "met" : "missed") + "; " + detail)
                               .c_str()
                         : "not measured in this run");
  };
  const nlohmann::json* newton_single = find_run(runs, "finger", "newton", "1");
  const nlohmann::json* newton_best = best_cascade(runs, "finger", "newton");
  const bool newton_pair = newton_single && newton_best;
  add("newton cascade / newton single level", newton_pair,
      newton_pair ? (*newton_best)["wall_seconds"].get<double>() / (*newton_single)["wall_seconds"].get<double>() : 0,
      0.5, newton_pair ? "levels " + (*newton_best)["levels_asked"].get<std::string>() : "");
  const nlohmann::json* fastest = nullptr;
  for (const nlohmann::json& r : runs)
    if (r["scene"] == "finger" && r["levels_asked"] != "1" && r["status"] == "converged" &&
        (!fastest || r["wall_seconds"].get<double>() < (*fastest)["wall_seconds"].get<double>()))
      fastest = &r;
  add("fastest cascade on the finger [s]", fastest != nullptr, fastest ? (*fastest)["wall_seconds"].get<double>() : 0,
      1.5,
      fastest ? (*fastest)["backend"].get<std::string>() + ", levels " + (*fastest)["levels_asked"].get<std::string>()
              : "");
  const nlohmann::json* dfp4 = find_run(runs, "finger", "dfp", "4");
  add("dfp with 4 levels [s]", dfp4 && (*dfp4)["status"] == "converged", dfp4 ? (*dfp4)["wall_seconds"].get<double>() : 0,
      300, dfp4 ? (*dfp4)["status"].get<std::string>() : "");
  const nlohmann::json* dfp1 = find_run(runs, "finger", "dfp", "1");
  const bool dfp_pair = dfp1 && dfp4;
  add("dfp finest iterations 4 levels / 1 level", dfp_pair,
      dfp_pair ? (*dfp4)["finest_iterations"].get<double>() / std::max(1, (*dfp1)["finest_iterations"].get<int>()) : 0,
      0.1, dfp_pair ? "single level " + (*dfp1)["status"].get<std::string>() : "");
  const nlohmann::json* kinsol_best = best_cascade(runs, "finger", "kinsol");
  const bool kinsol_pair = kinsol_best && newton_single;
  add("kinsol cascade / newton single level", kinsol_pair,
      kinsol_pair ? (*kinsol_best)["wall_seconds"].get<double>() / (*newton_single)["wall_seconds"].get<double>() : 0,
      3.0, kinsol_pair ? "levels " + (*kinsol_best)["levels_asked"].get<std::string>() : "");
  for (const nlohmann::json& r : runs) {
    if (r["levels_asked"] != "auto" || r["status"] != "converged") continue;
    double best_fixed = 0;
    for (const nlohmann::json& other : runs)
      if (other["scene"] == r["scene"] && other["backend"] == r["backend"] && other["levels_asked"] != "auto" &&
          other["status"] == "converged" && (best_fixed == 0 || other["wall_seconds"].get<double>() < best_fixed))
        best_fixed = other["wall_seconds"].get<double>();
    if (best_fixed > 0)
      add("levels auto / best fixed, " + r["scene"].get<std::string>() + " " + r["backend"].get<std::string>(), true,
          r["wall_seconds"].get<double>() / best_fixed, 1.25, "auto chose " + std::to_string(r["levels"].get<int>()));
  }
  return targets;
}

}  // namespace

int main(int argc, char** argv) {
  retain_freed_memory();  // as the command-line tool does
  auto given = bench::parse_options(argc, argv,
                                    {{"data", SHELLNEWTON_DATA_DIR},
                                     {"out", "."},
                                     {"threads", "2"},
                                     {"rtol", "1e-9"},
                                     {"minutes", "10"},
                                     {"scenes", "finger,cactus,sphere"},
                                     {"backends", "newton,newton-cg,kinsol,ipopt,dfp,lbfgs"},
                                     {"levels", "1,2,3,4,auto"},
                                     {"coarsest-steps", "0"},
                                     {"second-order-method", "auto"},
                                     {"processes", "each"},
                                     {"repeats", "1"},
                                     {"tag", ""}});
  if (given["processes"] != "each" && given["processes"] != "one") {
    std::fprintf(stderr, "bench_cascade: --processes must be each or one\n");
    return 1;
  }
  const bool own_processes = given["processes"] == "each";
  const int repeats = std::stoi(given["repeats"]);
  if (repeats < 1) {
    std::fprintf(stderr, "bench_cascade: --repeats must be >= 1\n");
    return 1;
  }
  const int threads = std::stoi(given["threads"]), coarsest_steps = std::stoi(given["coarsest-steps"]);
  const double rtol = std::stod(given["rtol"]), minutes = std::stod(given["minutes"]);
  const std::string base = given["out"] + "/bench_cascade" + (given["tag"].empty() ? "" : "_" + given["tag"]);
  nlohmann::json runs = nlohmann::json::array();
  std::ofstream csv(base + ".csv");
  csv << "scene,backend,levels_asked,levels,status,wall_seconds,hierarchy_seconds,finest_iterations,"
         "iterations_per_level,seconds_per_level,vertices_per_level,steps_per_level,gradient_norm,path_energy\n";
  auto write_json = [&](const nlohmann::json& targets) {
    std::ofstream(base + ".json") << nlohmann::json{{"threads", threads},
                                                     {"repeats", repeats},
                                                     {"processes", given["processes"]},
                                                     {"rtol", rtol},
                                                     {"minutes", minutes},
                                                     {"coarsest_steps", coarsest_steps},
                                                     {"runs", runs},
                                                     {"targets", targets}}
                                         .dump(1)
                                  << '\n';
  };
  print_paper();
  try {
    for (const std::string& scene_name : bench::split(given["scenes"])) {
      const BenchScene* scene = nullptr;
      for (const BenchScene& s : kScenes)
        if (s.name == scene_name) scene = &s;
      if (!scene) throw InputError("unknown scene '" + scene_name + "' (known: finger, cactus, sphere)");
      const Problem problem = load(*scene, given["data"]);
      for (const std::string& backend : bench::split(given["backends"]))
        for (const std::string& levels : bench::split(given["levels"])) {
          const auto one_run = [&] {
            return run(*scene, problem, backend, levels, threads, rtol, minutes, coarsest_steps,
                       second_order_method_from_string(given["second-order-method"]));
          };
          std::vector<nlohmann::json> tries;
          nlohmann::json walls = nlohmann::json::array();
          for (int i = 0; i < repeats; ++i) {
            tries.push_back(own_processes ? bench::run_in_child(one_run) : one_run());
            if (tries.back().is_null())
              throw std::runtime_error("the run of " + backend + " with levels " + levels + " crashed");
            walls.push_back(tries.back()["wall_seconds"]);
          }
          std::sort(tries.begin(), tries.end(), [](const nlohmann::json& a, const nlohmann::json& b) {
            return a["wall_seconds"].get<double>() < b["wall_seconds"].get<double>();
          });
          nlohmann::json r = tries[tries.size() / 2];
          r["wall_seconds_repeats"] = walls;
          runs.push_back(r);
          std::string iterations, seconds, vertices, steps;
          for (const nlohmann::json& l : r["per_level"]) {
            const char* sep = iterations.empty() ? "" : "/";
            iterations += sep + std::to_string(l["iterations"].get<int>()) +
                          (l["refinement_iterations"].get<int>() > 0
                               ? "+" + std::to_string(l["refinement_iterations"].get<int>())
                               : "");
            char text[32];
            std::snprintf(text, sizeof text, "%s%.2f", sep, l["seconds"].get<double>());
            seconds += text;
            vertices += sep + std::to_string(l["vertices"].get<int>());
            steps += sep + std::to_string(l["steps"].get<int>());
          }
          std::printf("%s %s levels %s (%d): %s, %.2f s (hierarchy %.2f s); iterations per level %s, seconds %s, "
                      "vertices %s, K %s; |grad| %.3e, E = %.12g\n",
                      scene_name.c_str(), backend.c_str(), levels.c_str(), r["levels"].get<int>(),
                      r["status"].get<std::string>().c_str(), r["wall_seconds"].get<double>(),
                      r["hierarchy_seconds"].get<double>(), iterations.c_str(), seconds.c_str(), vertices.c_str(),
                      steps.c_str(), r["gradient_norm"].get<double>(), r["path_energy"].get<double>());
          std::fflush(stdout);
          char line[1024];
          std::snprintf(line, sizeof line, "%s,%s,%s,%d,%s,%.4f,%.4f,%d,%s,%s,%s,%s,%.6e,%.15g\n", scene_name.c_str(),
                        backend.c_str(), levels.c_str(), r["levels"].get<int>(), r["status"].get<std::string>().c_str(),
                        r["wall_seconds"].get<double>(), r["hierarchy_seconds"].get<double>(),
                        r["finest_iterations"].get<int>(), iterations.c_str(), seconds.c_str(), vertices.c_str(),
                        steps.c_str(), r["gradient_norm"].get<double>(), r["path_energy"].get<double>());
          csv << line << std::flush;
          write_json(nlohmann::json::array());
        }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_cascade: %s\n", e.what());
    return 1;
  }
  print_paper();
  write_json(judge_targets(runs));
  std::printf("wrote %s.json and %s.csv\n", base.c_str(), base.c_str());
  return 0;
}
