// The paper's Table 2 reproduced and checked against an independent
// reference (docs/accuracy.md): discrete geodesics between a sphere of
// radius 2 and one of radius 1 (both directions; λ = μ = 1, η = 1e-4, no
// fixed vertices) for K + 1 = 2, 3, 5, 9 shells. Per case: the best
// concentric path (bench/concentric.h), the residual ‖∇E‖ of the full
// problem there (zero only where symmetry forces it), a Newton solve from
// the linear interpolation to ‖∇E‖ <= gtol, the gaps between the two (E, and
// the largest vertex distance from the concentric shells relative to the
// radius, raw and after the best rigid motion of each shell), the paper's
// value, and a second solve to the paper's own criterion (how far it ends
// from the tight one). Per mesh and direction: the K → ∞ extrapolation
// E_K ≈ E_∞ + c K^−p through the last three K (extrapolate_steps, as
// `--steps auto` does).
//
//   bench_table2 [--meshes sphere/unitSphere3.ply,sphere/sphere_PLY_0.ply] [--shells 2,3,5,9]
//                [--gtol 1e-10] [--paper-criterion 1] [--threads 2] [--eta 1e-4] [--quick 0]
//                [--backend newton] [--second-order-check 1]
//                [--data DIR] [--out bench/results] [--name table2]
//
// A mesh is a file under DIR (the bundled data/) or ico:L, the icosphere of
// level L (bench/icosphere.h, exactly symmetric in double precision).
// --quick 1: the 162-vertex sphere and K + 1 <= 3 (name table2_quick).
// --second-order-check 0 skips the end point's inertia check, a factorisation
// of the whole path's Hessian (minutes on 10 242 vertices with K = 8): the
// solves then end `stationary`, and the concentric optimum is the check.
// Writes OUT/NAME.json and OUT/NAME.csv (plot_table2.py draws the chart),
// stamped with commit, machine and date. Wall times are recorded; on a
// shared machine they are not reliable.

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

#include "concentric.h"
#include "icosphere.h"
#include "options.h"

namespace {

using namespace shellnewton;
using Clock = std::chrono::steady_clock;


// The paper's Table 2 (K + 1 shells: r 2 → 1, r 1 → 2).
const std::map<int, std::pair<double, double>> kPaper = {
    {2, {55.0227, 58.6711}}, {3, {51.5990, 52.0550}}, {5, {50.6144, 50.6688}}, {9, {50.3408, 50.3480}}};

struct UnitMesh {
  std::string name;
  Mesh mesh;
  Topology topology;
};

UnitMesh load_unit_mesh(const std::string& spec, const std::string& data) {
  UnitMesh m{spec, {}, {}};
  if (spec.rfind("ico:", 0) == 0) {
    const std::string level_text = spec.substr(4);
    if (level_text.size() != 1 || level_text[0] < '0' || level_text[0] > '7')
      throw InputError(spec + ": the icosphere level must be 0..7");
    const int level = level_text[0] - '0';
    m.mesh = bench::icosphere(level);
  } else {
    m.mesh = read_mesh(data + "/" + spec);
  }
  m.topology = build_topology(m.mesh.faces, static_cast<int>(m.mesh.vertices.rows()), spec);
  return m;
}

// The largest |x_i − c_i| / radius over the vertices of one shell, as given
// and after the rigid motion of `shell` that best fits `target` (Kabsch).
std::pair<double, double> shell_distance(const Vertices& shell, const Vertices& target, double radius) {
  const double raw = (shell - target).rowwise().norm().maxCoeff() / radius;
  const Eigen::RowVector3d a = shell.colwise().mean(), b = target.colwise().mean();
  const Eigen::Matrix3d cross = (shell.rowwise() - a).transpose() * (target.rowwise() - b);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  const Eigen::Matrix3d rotation = svd.matrixV() * d * svd.matrixU().transpose();  // target ≈ R (shell − a) + b
  const Vertices moved = ((shell.rowwise() - a) * rotation.transpose()).rowwise() + b;
  return {raw, (moved - target).rowwise().norm().maxCoeff() / radius};
}

// Over the interior shells of two paths: the largest shell_distance.
std::pair<double, double> path_distance(const std::vector<Vertices>& path, const std::vector<Vertices>& target,
                                        const std::vector<double>& radii) {
  std::pair<double, double> worst{0.0, 0.0};
  for (std::size_t k = 1; k + 1 < path.size(); ++k) {
    const auto [raw, aligned] = shell_distance(path[k], target[k], radii[k]);
    worst = {std::max(worst.first, raw), std::max(worst.second, aligned)};
  }
  return worst;
}

struct Solved {
  SolverSummary summary;
  Eigen::VectorXd x;
  double seconds = 0.0;
};

// `settings`: the backend, threads and end-point check of every solve.
Solved solve_from_linear_interpolation(PathEnergy& path, double gtol, const SolverOptions& settings) {
  Solved s;
  s.x = path.linear_interpolation();
  SolverOptions options = settings;
  options.gradient_tolerance = gtol;
  options.max_iterations = 100;
  const auto begin = Clock::now();
  s.summary = solve(path, options, s.x);
  s.seconds = std::chrono::duration<double>(Clock::now() - begin).count();
  return s;
}

nlohmann::json summary_record(const Solved& s) {
  return {{"status", to_string(s.summary.status)},
          {"iterations", s.summary.iterations},
          {"factorizations", s.summary.factorizations},
          {"path_energy", s.summary.path_energy},
          {"gradient_norm", s.summary.gradient_norm},
          {"initial_gradient_norm", s.summary.initial_gradient_norm},
          {"gradient_tolerance", s.summary.gradient_tolerance},
          {"paper_criterion_met", s.summary.paper_criterion_met},
          {"wall_seconds", s.seconds}};
}

nlohmann::json run_case(const UnitMesh& unit, int shells, bool shrinking, const Material& material, double gtol,
                        bool paper_criterion, const SolverOptions& settings) {
  const int steps = shells - 1;
  const double r0 = shrinking ? 2.0 : 1.0, rK = shrinking ? 1.0 : 2.0;
  const Vertices& u = unit.mesh.vertices;
  const auto begin = Clock::now();
  const bench::ConcentricPath concentric = bench::concentric_optimum(unit.topology, u, r0, rK, steps, material);
  const double concentric_seconds = std::chrono::duration<double>(Clock::now() - begin).count();

  PathEnergy path(unit.topology, r0 * u, rK * u, steps, material);
  path.set_threads(settings.threads);
  const Eigen::VectorXd xc = bench::concentric_unknowns(path, u, concentric.radii);
  Eigen::VectorXd gc;
  path.gradient(xc, gc);
  const double paper = shrinking ? kPaper.at(shells).first : kPaper.at(shells).second;

  nlohmann::json record = {{"mesh", unit.name},
                           {"vertices", u.rows()},
                           {"shells", shells},
                           {"steps", steps},
                           {"direction", shrinking ? "2->1" : "1->2"},
                           {"unknowns", path.num_unknowns()},
                           {"paper", paper},
                           {"concentric",
                            {{"path_energy", concentric.path_energy},
                             {"radii", concentric.radii},
                             {"radial_gradient_norm", concentric.gradient_norm},
                             {"initial_radial_gradient_norm", concentric.initial_gradient_norm},
                             {"newton_steps", concentric.iterations},
                             {"wall_seconds", concentric_seconds},
                             // The full problem's gradient at the concentric optimum: zero
                             // only where the mesh's symmetry forces it (docs/accuracy.md).
                             {"full_gradient_norm", gc.size() ? gc.norm() : 0.0},
                             {"paper_gradient_tolerance", paper_gradient_tolerance(path)}}},
                           {"concentric_vs_paper", (concentric.path_energy - paper) / paper}};
  if (steps == 1) {  // no unknowns: both are W[start, end]
    record["solve"] = {{"status", "no_unknowns"}, {"iterations", 0}, {"path_energy", concentric.path_energy}};
    record["solve_vs_concentric"] = 0.0;
    record["solve_vs_paper"] = record["concentric_vs_paper"];
    return record;
  }

  const Solved tight = solve_from_linear_interpolation(path, gtol, settings);
  const std::vector<Vertices> solved_shells = path.shells(tight.x), concentric_shells = path.shells(xc);
  const auto [raw, aligned] = path_distance(solved_shells, concentric_shells, concentric.radii);
  const double e = tight.summary.path_energy;
  record["solve"] = summary_record(tight);
  record["solve_vs_concentric"] = (e - concentric.path_energy) / concentric.path_energy;
  // E(x_c) − E(x_s) ≈ ½ (x_c − x_s)·∇E(x_c) near the minimiser x_s: the gap
  // to second order from quantities with full relative accuracy, where the
  // difference of the two E is at the round-off of E.
  record["quadratic_gap"] = -0.5 * (xc - tight.x).dot(gc) / concentric.path_energy;
  record["max_distance_from_concentric"] = raw;
  record["max_distance_from_concentric_aligned"] = aligned;
  record["solve_vs_paper"] = (e - paper) / paper;

  if (paper_criterion) {
    const Solved loose = solve_from_linear_interpolation(path, -1.0, settings);
    const auto [loose_raw, loose_aligned] = path_distance(path.shells(loose.x), solved_shells, concentric.radii);
    record["paper_criterion_solve"] = summary_record(loose);
    record["paper_criterion_vs_tight"] = (loose.summary.path_energy - e) / e;
    record["paper_criterion_max_distance"] = loose_raw;
    record["paper_criterion_max_distance_aligned"] = loose_aligned;
  }
  return record;
}

nlohmann::json extrapolation_record(const std::vector<StepsSample>& samples) {
  const StepsExtrapolation fit = extrapolate_steps(samples);
  if (!fit.valid) return {{"valid", false}, {"message", fit.message}};
  return {{"valid", true}, {"path_energy", fit.path_energy}, {"error", fit.error}, {"order", fit.order},
          {"coefficient", fit.coefficient}};
}

std::string number(const nlohmann::json& v, const char* format) {
  if (!v.is_number()) return "";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, v.get<double>());
  return buffer;
}

}  // namespace

int main(int argc, char** argv) {
  auto o = bench::parse_options(argc, argv,
                                {{"meshes", "sphere/unitSphere3.ply,sphere/sphere_PLY_0.ply"},
                                 {"shells", "2,3,5,9"},
                                 {"gtol", "1e-10"},
                                 {"paper-criterion", "1"},
                                 {"threads", "2"},
                                 {"eta", "1e-4"},
                                 {"quick", "0"},
                                 {"backend", "newton"},
                                 {"second-order-check", "1"},
                                 {"data", SHELLNEWTON_DATA_DIR},
                                 {"out", SHELLNEWTON_SOURCE_DIR "/bench/results"},
                                 {"name", ""}});
  try {
    retain_freed_memory();
    const bool quick = o["quick"] == "1";
    if (quick) {
      o["meshes"] = "sphere/unitSphere1.ply";
      o["shells"] = "2,3";
    }
    if (o["name"].empty()) o["name"] = quick ? "table2_quick" : "table2";
    const auto option_number = [&](const std::string& name) {
      try {
        return std::stod(o[name]);
      } catch (const std::exception&) {
        throw InputError("--" + name + ": not a number: " + o[name]);
      }
    };
    const double gtol = option_number("gtol");
    const Material material{1.0, 1.0, option_number("eta")};  // the paper's λ = μ = 1; its values are for η = 1e-4
    material.validate();
    const int threads = static_cast<int>(option_number("threads"));
    if (threads < 1 || threads > 1024) throw InputError("--threads must be 1..1024");
    if (o["second-order-check"] != "0" && o["second-order-check"] != "1")
      throw InputError("--second-order-check must be 0 or 1");
    SolverOptions solve_settings;
    solve_settings.backend = backend_from_string(o["backend"]);
    solve_settings.second_order_check = o["second-order-check"] == "1";
    solve_settings.threads = threads;
    std::vector<int> shells;
    for (const std::string& s : bench::split(o["shells"])) {
      if (s != "2" && s != "3" && s != "5" && s != "9") throw InputError("--shells: the paper has K + 1 = 2, 3, 5, 9 only");
      shells.push_back(std::stoi(s));
    }
    nlohmann::json result = {{"stamp", bench::stamp(SHELLNEWTON_SOURCE_DIR)},
                             {"settings",
                              {{"meshes", o["meshes"]},
                               {"shells", o["shells"]},
                               {"gtol", gtol},
                               {"threads", threads},
                               {"lambda", material.lambda},
                               {"mu", material.mu},
                               {"eta", material.eta},
                               {"backend", to_string(solve_settings.backend)},
                               {"second_order_check", solve_settings.second_order_check},
                               {"start", "linear interpolation"}}},
                             {"cases", nlohmann::json::array()},
                             {"extrapolation", nlohmann::json::array()}};
    std::printf("%-26s %4s %5s %17s %17s %9s %10s %10s %9s %9s %9s %9s %5s\n", "mesh", "K+1", "dir", "E solved",
                "E concentric", "paper", "vs conc.", "quad.gap", "dist", "|g(xc)|", "vs paper", "paper-cr", "iter");
    for (const std::string& spec : bench::split(o["meshes"])) {
      const UnitMesh unit = load_unit_mesh(spec, o["data"]);
      for (bool shrinking : {true, false}) {
        std::vector<StepsSample> solved_samples, concentric_samples;
        for (int s : shells) {
          const nlohmann::json c = run_case(unit, s, shrinking, material, gtol, o["paper-criterion"] == "1", solve_settings);
          result["cases"].push_back(c);
          solved_samples.push_back({s - 1, c["solve"]["path_energy"].get<double>(), c["solve"]["iterations"].get<int>(),
                                    0.0, Status::kConverged});
          concentric_samples.push_back({s - 1, c["concentric"]["path_energy"].get<double>(), 0, 0.0, Status::kConverged});
          std::printf("%-26s %4d %5s %17.12f %17.12f %9.4f %10s %10s %9s %9s %9s %9s %5s %s\n", spec.c_str(), s,
                      shrinking ? "2->1" : "1->2", c["solve"]["path_energy"].get<double>(),
                      c["concentric"]["path_energy"].get<double>(), c["paper"].get<double>(),
                      number(c["solve_vs_concentric"], "%+.2e").c_str(), number(c.value("quadratic_gap", nlohmann::json()), "%+.2e").c_str(),
                      number(c.value("max_distance_from_concentric_aligned", nlohmann::json()), "%.2e").c_str(),
                      number(c["concentric"]["full_gradient_norm"], "%.2e").c_str(),
                      number(c["solve_vs_paper"], "%+.2e").c_str(),
                      number(c.value("paper_criterion_vs_tight", nlohmann::json()), "%+.1e").c_str(),
                      std::to_string(c["solve"]["iterations"].get<int>()).c_str(),
                      c["solve"]["status"].get<std::string>().c_str());
          std::fflush(stdout);
        }
        // The fit through the last three K (they must double: K + 1 = 3, 5, 9).
        nlohmann::json fit = {{"mesh", spec}, {"direction", shrinking ? "2->1" : "1->2"},
                              {"solved", extrapolation_record(solved_samples)},
                              {"concentric", extrapolation_record(concentric_samples)}};
        if (fit["solved"]["valid"].get<bool>())
          std::printf("%-26s  K -> inf %5s: E_inf = %.10f +- %.1e, order p = %.3f (concentric: %s)\n", spec.c_str(),
                      shrinking ? "2->1" : "1->2", fit["solved"]["path_energy"].get<double>(),
                      fit["solved"]["error"].get<double>(), fit["solved"]["order"].get<double>(),
                      number(fit["concentric"].value("path_energy", nlohmann::json()), "%.10f").c_str());
        result["extrapolation"].push_back(fit);
        // Written after every mesh and direction, so that an interrupted run keeps what it has.
        std::ofstream(o["out"] + "/" + o["name"] + ".json") << result.dump(2) << "\n";
      }
    }

    std::ofstream csv(o["out"] + "/" + o["name"] + ".csv");
    csv << "mesh,vertices,shells,direction,paper,concentric_energy,concentric_full_gradient_norm,solved_energy,"
           "status,iterations,factorizations,gradient_norm,solve_vs_concentric,quadratic_gap,"
           "max_distance_from_concentric,max_distance_from_concentric_aligned,solve_vs_paper,concentric_vs_paper,"
           "paper_criterion_energy,paper_criterion_iterations,paper_criterion_vs_tight,"
           "paper_criterion_max_distance_aligned,wall_seconds\n";
    csv.precision(17);
    const auto field = [](const nlohmann::json& c, const char* key) {
      return c.contains(key) ? c[key].dump() : std::string();
    };
    for (const nlohmann::json& c : result["cases"]) {
      const nlohmann::json& s = c["solve"];
      const nlohmann::json p = c.value("paper_criterion_solve", nlohmann::json::object());
      csv << c["mesh"].get<std::string>() << "," << c["vertices"] << "," << c["shells"] << ","
          << c["direction"].get<std::string>() << "," << c["paper"] << "," << c["concentric"]["path_energy"] << ","
          << c["concentric"]["full_gradient_norm"] << "," << s["path_energy"] << ","
          << s["status"].get<std::string>() << "," << s["iterations"] << "," << field(s, "factorizations") << ","
          << field(s, "gradient_norm") << "," << c["solve_vs_concentric"] << "," << field(c, "quadratic_gap") << ","
          << field(c, "max_distance_from_concentric") << "," << field(c, "max_distance_from_concentric_aligned")
          << "," << c["solve_vs_paper"] << "," << c["concentric_vs_paper"] << "," << field(p, "path_energy") << ","
          << field(p, "iterations") << "," << field(c, "paper_criterion_vs_tight") << ","
          << field(c, "paper_criterion_max_distance_aligned") << "," << field(s, "wall_seconds") << "\n";
    }
    std::printf("wrote %s/%s.json and .csv\n", o["out"].c_str(), o["name"].c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}
