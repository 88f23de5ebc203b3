// Runs `shellnewton solve` (SHELLNEWTON_CLI) as a user would: its outputs
// (shells with face properties, report.json), scene files, exit statuses,
// one-line diagnostics, atomic replacement of earlier outputs, and Ctrl-C.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <shellnewton/mesh.h>
#include <sstream>
#include <string>
#include <vector>

#include "cli_support.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const fs::path scenes_dir = fs::path(SHELLNEWTON_DATA_DIR).parent_path() / "scenes";
const std::string square = data_dir + "/simple/square4.ply";
const std::string square_bent = data_dir + "/simple/square4_bent.ply";
const std::string plate = data_dir + "/plate/plate121.ply";
const std::string plate_rolled = data_dir + "/plate/plate121_rolledA.ply";
const std::string big_plate = data_dir + "/plate/plate4SD.ply";
const std::string big_plate_rolled = data_dir + "/plate/plate4SD_rolledA.ply";

using shellnewton::test_support::read_file;
using shellnewton::test_support::Result;
using shellnewton::test_support::write_file;

bool close_relative(double a, double b, double tolerance) {
  return std::abs(a - b) <= tolerance * std::max(std::abs(a), std::abs(b));
}

/// A PLY file as shellnewton writes it: binary little-endian, double x y z,
/// `uchar int` vertex_indices, then double face properties.
struct PlyFile {
  std::vector<std::string> face_properties;
  shellnewton::Vertices vertices;
  std::map<std::string, std::vector<double>> values;  ///< per face property
};

template <class T>
T take(const std::string& bytes, std::size_t& at) {
  T value;
  if (at + sizeof value > bytes.size()) throw std::runtime_error("truncated PLY data");
  std::memcpy(&value, bytes.data() + at, sizeof value);
  at += sizeof value;
  return value;
}

PlyFile parse_ply(const fs::path& path) {
  const std::string bytes = read_file(path);
  const std::size_t header_end = bytes.find("end_header\n");
  if (header_end == std::string::npos) throw std::runtime_error(path.string() + ": no end_header");
  std::istringstream header(bytes.substr(0, header_end));
  std::string line, element;
  long vertices = 0, faces = 0;
  PlyFile ply;
  while (std::getline(header, line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "format" && line != "format binary_little_endian 1.0") throw std::runtime_error("format: " + line);
    if (keyword == "element") {
      long count = 0;
      words >> element >> count;
      (element == "vertex" ? vertices : faces) = count;
    }
    if (keyword == "property" && element == "face" && line.find(" list ") == std::string::npos) {
      std::string type, name;
      words >> type >> name;
      if (type != "double") throw std::runtime_error("face property type " + type);
      ply.face_properties.push_back(name);
    }
  }
  std::size_t at = header_end + std::strlen("end_header\n");
  ply.vertices.resize(vertices, 3);
  for (long v = 0; v < vertices; ++v)
    for (int c = 0; c < 3; ++c) ply.vertices(v, c) = take<double>(bytes, at);
  for (long f = 0; f < faces; ++f) {
    if (take<std::uint8_t>(bytes, at) != 3) throw std::runtime_error("not a triangle");
    for (int c = 0; c < 3; ++c) take<std::int32_t>(bytes, at);
    for (const std::string& name : ply.face_properties) ply.values[name].push_back(take<double>(bytes, at));
  }
  if (at != bytes.size()) throw std::runtime_error("trailing bytes");
  return ply;
}

double sum(const std::vector<double>& values) {
  double total = 0.0;
  for (double v : values) total += v;
  return total;
}

std::string shell_name(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "shell_%03d.ply", k);
  return name;
}

class SolveCliTest : public shellnewton::test_support::CliFixture {
 protected:

  fs::path temp(const std::string& name) const { return dir_ / name; }


  /// A solve from `start` to `end` in `steps` steps into `out`, plus `extra`.
  Result solve(const std::string& start, const std::string& end, int steps, const fs::path& out,
               const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> args = {"solve", "--start", start, "--end", end, "--steps", std::to_string(steps),
                                     "--out", out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    return run(args);
  }

  static json report(const fs::path& out) {
    try {
      return json::parse(read_file(out / "report.json"));
    } catch (const json::exception& e) {
      ADD_FAILURE() << out / "report.json" << " is not JSON: " << e.what();
      return json::object();
    }
  }

  /// Bad input: status 1, nothing on stdout, one line on stderr that names every `mention`.
  static void check_bad_input(const Result& result, const std::vector<std::string>& mentions) {
    expect_bad_input_result(result, mentions);
  }

  /// Runs a long solve into `out`, sends `signal_number` after iteration 0, and
  /// checks that it stopped with status 2 and wrote the path so far.
  void expect_interrupted_by(int signal_number, const fs::path& out) const;

  /// A scene file in the test folder.
  fs::path scene(const std::string& name, const std::string& text) const {
    write_file(temp(name), text);
    return temp(name);
  }

};

/// Every file in `dir` with its contents.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) files[entry.path().filename().string()] = read_file(entry);
  return files;
}

const char* const report_keys[] = {
    "backend", "steps", "vertices", "faces", "eta", "lambda", "mu", "fixed_vertices", "levels", "status",
    "converged", "iterations", "energy_evaluations", "gradient_evaluations", "hessian_evaluations", "path_energy",
    "gradient_norm", "paper_criterion_met", "wall_seconds", "step_energies", "history", "per_level", "message",
    "gradient_tolerance", "initial_gradient_norm", "linear_solves", "factorizations", "timings", "start", "end",
    "scene", "version", "second_order_checked", "negative_eigenvalues", "lowest_eigenvalue", "rigid_modes",
    "saddle_escapes", "second_order_method"};

TEST_F(SolveCliTest, ConvergesAndWritesThePathWithItsReport) {
  const int steps = 3;
  const fs::path out = temp("out");
  const Result result = solve(plate, plate_rolled, steps, out, {"--eta", "1e-3"});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(result.out, "");

  const json r = report(out);
  for (const char* key : report_keys) EXPECT_TRUE(r.contains(key)) << key;
  EXPECT_EQ(r["backend"], "newton");
  EXPECT_EQ(r["steps"], steps);
  EXPECT_EQ(r["vertices"], 121);
  EXPECT_EQ(r["faces"], 200);
  EXPECT_EQ(r["eta"], 1e-3);
  EXPECT_EQ(r["lambda"], 1.0);
  EXPECT_EQ(r["mu"], 1.0);
  EXPECT_EQ(r["fixed_vertices"], 0);
  EXPECT_EQ(r["levels"], 1);
  EXPECT_EQ(r["status"], "converged");
  EXPECT_EQ(r["converged"], true);
  EXPECT_EQ(r["second_order_checked"], true);
  EXPECT_EQ(r["second_order_method"], "inertia");
  EXPECT_EQ(r["negative_eigenvalues"], 0);
  EXPECT_EQ(r["rigid_modes"], 6 * (steps - 1));
  EXPECT_EQ(r["paper_criterion_met"], true);
  EXPECT_EQ(r["start"], plate);
  EXPECT_EQ(r["end"], plate_rolled);
  EXPECT_TRUE(r["scene"].is_null());
  // The default tolerance is the paper's 1e-4 sqrt(K n).
  EXPECT_NEAR(r["gradient_tolerance"].get<double>(), 1e-4 * std::sqrt(3.0 * 121), 1e-15);
  EXPECT_LE(r["gradient_norm"].get<double>(), r["gradient_tolerance"].get<double>());
  EXPECT_GT(r["initial_gradient_norm"].get<double>(), r["gradient_norm"].get<double>());
  const int iterations = r["iterations"];
  EXPECT_GE(iterations, 1);
  // One Hessian per iteration, two where the exact one was indefinite and the step used the projected one.
  EXPECT_GE(r["hessian_evaluations"].get<int>(), iterations);
  EXPECT_LE(r["hessian_evaluations"].get<int>(), 2 * iterations);
  EXPECT_GE(r["gradient_evaluations"].get<int>(), iterations + 1);
  EXPECT_GE(r["energy_evaluations"].get<int>(), r["gradient_evaluations"].get<int>());
  // Each Newton system is solved by a new factorisation or by CG on the last one.
  EXPECT_EQ(r["linear_solves"].get<int>(), iterations);
  EXPECT_GE(r["factorizations"].get<int>(), 1);
  EXPECT_GE(r["factorizations"].get<int>() + r["krylov_iterations"].get<int>(), r["linear_solves"].get<int>());
  EXPECT_GE(r["wall_seconds"].get<double>(), r["timings"]["total"].get<double>());
  for (const char* part : {"assembly", "factorization", "line_search", "total", "second_order_check"})
    EXPECT_GE(r["timings"][part].get<double>(), 0.0) << part;

  // The history: one entry per iteration and the start, decreasing energy.
  const json& history = r["history"];
  ASSERT_EQ(history.size(), static_cast<std::size_t>(iterations) + 1);
  for (std::size_t i = 0; i < history.size(); ++i) {
    EXPECT_EQ(history[i]["iteration"], static_cast<int>(i));
    for (const char* key : {"path_energy", "gradient_norm", "seconds", "step_length", "regularization"})
      EXPECT_TRUE(history[i][key].is_number()) << key;
    if (i > 0) {
      EXPECT_LT(history[i]["path_energy"].get<double>(), history[i - 1]["path_energy"].get<double>());
    }
  }
  EXPECT_EQ(history.back()["path_energy"], r["path_energy"]);
  EXPECT_EQ(history.back()["gradient_norm"], r["gradient_norm"]);
  ASSERT_EQ(r["per_level"].size(), 1u);
  EXPECT_EQ(r["per_level"][0]["vertices"], 121);
  EXPECT_EQ(r["per_level"][0]["iterations"], iterations);
  EXPECT_TRUE(r["per_level"][0]["seconds"].is_number());

  // One progress line per history entry, and a summary.
  std::size_t progress = 0;
  for (std::size_t at = 0; (at = result.err.find("\niteration ", at)) != std::string::npos; ++at) ++progress;
  EXPECT_EQ(progress, history.size()) << result.err;
  EXPECT_NE(result.err.find("converged after"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find(out.string()), std::string::npos) << result.err;

  // The shells: K+1 of them, the end shells exactly the inputs.
  const shellnewton::Mesh start = shellnewton::read_mesh(plate), end = shellnewton::read_mesh(plate_rolled);
  std::vector<std::string> files;
  for (int k = 0; k <= steps; ++k) {
    files.push_back((out / shell_name(k)).string());
    const shellnewton::Mesh shell = shellnewton::read_mesh(files.back());
    EXPECT_EQ(shell.faces, start.faces) << k;
    if (k == 0) {
      EXPECT_EQ(shell.vertices, start.vertices);
    } else if (k == steps) {
      EXPECT_EQ(shell.vertices, end.vertices);
    } else {  // moved away from the linear interpolation
      const double t = static_cast<double>(k) / steps;
      EXPECT_GT((shell.vertices - ((1 - t) * start.vertices + t * end.vertices)).norm(), 1e-3);
    }
  }
  EXPECT_FALSE(fs::exists(out / shell_name(steps + 1)));
  EXPECT_EQ(r["shells"].size(), static_cast<std::size_t>(steps) + 1);

  // Its energy as `path-energy` evaluates it, step by step.
  std::vector<std::string> evaluate = {"path-energy", "--eta", "1e-3", "--json"};
  evaluate.insert(evaluate.end(), files.begin(), files.end());
  const Result checked = run(evaluate);
  ASSERT_EQ(checked.status, 0) << checked.err;
  const json e = json::parse(checked.out);
  EXPECT_TRUE(close_relative(r["path_energy"], e["path_energy"], 1e-12)) << r["path_energy"] << " " << e["path_energy"];
  ASSERT_EQ(r["step_energies"].size(), static_cast<std::size_t>(steps));
  for (int k = 0; k < steps; ++k) EXPECT_TRUE(close_relative(r["step_energies"][k], e["step_energies"][k], 1e-12));
  EXPECT_TRUE(close_relative(steps * sum(r["step_energies"].get<std::vector<double>>()), r["path_energy"], 1e-12));
  // A geodesic spreads the energy evenly over the steps (up to the tolerance).
  for (int k = 0; k < steps; ++k)
    EXPECT_TRUE(close_relative(r["step_energies"][k], r["step_energies"][0], 0.05)) << r["step_energies"];

  // The face properties: of the step into each shell, zero for shell 0.
  for (int k = 0; k <= steps; ++k) {
    SCOPED_TRACE(files[k]);
    const PlyFile ply = parse_ply(files[k]);
    ASSERT_EQ(ply.face_properties, (std::vector<std::string>{"w_mem", "w_bend", "det_a", "tr_a"}));
    for (const auto& [name, values] : ply.values) {
      ASSERT_EQ(values.size(), 200u) << name;
      if (k == 0) {
        EXPECT_TRUE(std::all_of(values.begin(), values.end(), [](double v) { return v == 0.0; })) << name;
      }
    }
    if (k == 0) continue;
    EXPECT_TRUE(close_relative(sum(ply.values.at("w_mem")), e["step_membrane"][k - 1], 1e-10));
    EXPECT_TRUE(close_relative(sum(ply.values.at("w_bend")), e["step_bending"][k - 1], 1e-10));
    for (std::size_t f = 0; f < 200; ++f) {
      EXPECT_GT(ply.values.at("det_a")[f], 0.0);
      EXPECT_GT(ply.values.at("tr_a")[f], 0.0);
    }
  }
}

TEST_F(SolveCliTest, OneStepHasNoUnknownsAndIsTheEnergyOfThePair) {
  const fs::path out = temp("out");
  const Result result = solve(square, square_bent, 1, out, {"--quiet"});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(result.err, "");  // --quiet
  const json r = report(out);
  EXPECT_EQ(r["status"], "converged");
  EXPECT_EQ(r["iterations"], 0);
  EXPECT_EQ(r["history"].size(), 1u);
  EXPECT_EQ(shellnewton::read_mesh((out / shell_name(1)).string()).vertices,
            shellnewton::read_mesh(square_bent).vertices);
  EXPECT_FALSE(fs::exists(out / shell_name(2)));
  const Result pair = run({"energy", "--undeformed", square, "--deformed", square_bent, "--json"});
  ASSERT_EQ(pair.status, 0) << pair.err;
  EXPECT_TRUE(close_relative(r["path_energy"], json::parse(pair.out)["total"], 1e-14));
}

TEST_F(SolveCliTest, FixedVerticesKeepTheirInterpolation) {
  write_file(temp("fixed.txt"), "# the boundary\n1\n2\n\n3\n4\n");
  const fs::path out = temp("out");
  const Result result = solve(square, square_bent, 4, out, {"--fixed", temp("fixed.txt").string()});
  ASSERT_EQ(result.status, 0) << result.err;
  const json r = report(out);
  EXPECT_EQ(r["fixed_vertices"], 4);
  EXPECT_EQ(r["fixed"], temp("fixed.txt").string());
  const shellnewton::Mesh a = shellnewton::read_mesh(square), b = shellnewton::read_mesh(square_bent);
  for (int k = 0; k <= 4; ++k) {
    const shellnewton::Mesh shell = shellnewton::read_mesh((out / shell_name(k)).string());
    const double t = k / 4.0;
    for (int v = 1; v <= 4; ++v)
      EXPECT_LT((shell.vertices.row(v) - ((1 - t) * a.vertices.row(v) + t * b.vertices.row(v))).norm(), 1e-15);
  }
}

TEST_F(SolveCliTest, SceneFormEqualsFlagFormWithoutTheWordSolve) {
  // Meshes next to the scene, named relative to it (not to the current directory).
  fs::create_directories(temp("meshes"));
  fs::copy_file(plate, temp("meshes/a.ply"));
  fs::copy_file(plate_rolled, temp("meshes/b.ply"));
  write_file(temp("meshes/fixed.txt"), "0\n10\n");
  const fs::path file = scene("scene.toml",
                              "start = \"meshes/a.ply\"\nend = \"meshes/b.ply\"\nfixed = \"meshes/fixed.txt\"\n"
                              "steps = 2\neta = 0.01\nlambda = 2\nmu = 1.5\nbackend = \"newton\"\nlevels = 1\n"
                              "gtol = 1e-6\nmax-iter = 50\nthreads = 1\nquiet = true\nout = \"" +
                                  temp("from_scene").string() + "\"\n");
  const Result from_scene = run({file.string()});
  ASSERT_EQ(from_scene.status, 0) << from_scene.err;
  EXPECT_EQ(from_scene.err, "");  // quiet = true
  const Result from_flags =
      run({"--start", temp("meshes/a.ply").string(), "--end", temp("meshes/b.ply").string(), "--fixed",
           temp("meshes/fixed.txt").string(), "--steps", "2", "--eta", "0.01", "--lambda", "2", "--mu", "1.5",
           "--backend", "newton", "--levels", "1", "--gtol", "1e-6", "--max-iter", "50", "--threads", "1", "--quiet",
           "--out", temp("from_flags").string()});
  ASSERT_EQ(from_flags.status, 0) << from_flags.err;

  const json s = report(temp("from_scene")), f = report(temp("from_flags"));
  EXPECT_EQ(s["scene"], file.string());
  EXPECT_TRUE(f["scene"].is_null());
  EXPECT_EQ(s["start"], (file.parent_path() / "meshes/a.ply").string());
  EXPECT_TRUE(fs::equivalent(s["start"].get<std::string>(), temp("meshes/a.ply")));
  EXPECT_TRUE(fs::equivalent(s["fixed"].get<std::string>(), temp("meshes/fixed.txt")));
  for (const char* key : {"steps", "eta", "lambda", "mu", "fixed_vertices", "gradient_tolerance", "iterations",
                          "status", "backend", "levels"})
    EXPECT_EQ(s[key], f[key]) << key;
  EXPECT_EQ(s["eta"], 0.01);
  EXPECT_EQ(s["lambda"], 2.0);
  EXPECT_EQ(s["mu"], 1.5);
  EXPECT_EQ(s["fixed_vertices"], 2);
  EXPECT_EQ(s["gradient_tolerance"], 1e-6);
  EXPECT_TRUE(close_relative(s["path_energy"], f["path_energy"], 1e-12));
  EXPECT_EQ(snapshot(temp("from_scene")).size(), 8u);  // 3 shells as .ply and .vtp, path.pvd, the report

  // `solve` spelled out, and flags before the scene, make no difference.
  const Result spelled = run({"solve", "--out", temp("spelled").string(), file.string()});
  ASSERT_EQ(spelled.status, 0) << spelled.err;
  EXPECT_TRUE(close_relative(report(temp("spelled"))["path_energy"], s["path_energy"], 1e-12));
  const Result backend_first = run({"--backend", "newton", "--start", plate, "--end", plate_rolled, "--steps", "2",
                                    "--quiet", "--out", temp("backend_first").string()});
  EXPECT_EQ(backend_first.status, 0) << backend_first.err;
}

TEST_F(SolveCliTest, FlagsOverrideTheScene) {
  const fs::path file = scene("scene.toml", "start = \"" + square + "\"\nend = \"" + square_bent +
                                                "\"\nsteps = 2\neta = 0.5\nmu = 2\nout = \"" +
                                                temp("scene_out").string() + "\"\n");
  const Result result = run({file.string(), "--steps", "3", "--eta", "0.25", "--out", temp("flag_out").string()});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_FALSE(fs::exists(temp("scene_out")));
  const json r = report(temp("flag_out"));
  EXPECT_EQ(r["steps"], 3);
  EXPECT_EQ(r["eta"], 0.25);
  EXPECT_EQ(r["mu"], 2.0);  // not overridden: from the scene
  EXPECT_TRUE(fs::exists(temp("flag_out") / shell_name(3)));

  // A start on the command line overrides the scene's, which then need not exist.
  const fs::path broken = scene("broken.toml", "start = \"nowhere.ply\"\nend = \"" + square_bent + "\"\n");
  const Result overridden = run({broken.string(), "--start", square, "--steps", "2", "--out", temp("o2").string()});
  EXPECT_EQ(overridden.status, 0) << overridden.err;
  EXPECT_EQ(report(temp("o2"))["start"], square);
}

TEST_F(SolveCliTest, IterationLimitExitsWithTwoAndWritesThePath) {
  const fs::path out = temp("out");
  const Result result = solve(plate, plate_rolled, 4, out, {"--max-iter", "1"});
  EXPECT_EQ(result.status, 2) << result.err;
  EXPECT_EQ(result.out, "");
  EXPECT_NE(result.err.find("max_iterations"), std::string::npos) << result.err;
  const json r = report(out);
  EXPECT_EQ(r["status"], "max_iterations");
  EXPECT_EQ(r["converged"], false);
  EXPECT_EQ(r["iterations"], 1);
  EXPECT_EQ(r["history"].size(), 2u);
  EXPECT_GT(r["gradient_norm"].get<double>(), r["gradient_tolerance"].get<double>());
  for (int k = 0; k <= 4; ++k) EXPECT_NO_THROW(shellnewton::read_mesh((out / shell_name(k)).string())) << k;
}

// --max-time ends a long solve (dfp to tolerance 0 on the plate) soon after
// it passes: status time_limit, exit status 2, the path so far written. In
// a scene too, and --no-second-order-check leaves a stationary end point
// unchecked (exit status 0).
TEST_F(SolveCliTest, TimeLimitExitsWithTwoAndWritesThePath) {
  const fs::path out = temp("out");
  const Result result =
      solve(plate, plate_rolled, 3, out, {"--backend", "dfp", "--gtol", "0", "--max-iter", "10000000", "--max-time", "1"});
  EXPECT_EQ(result.status, 2) << result.err;
  EXPECT_NE(result.err.find("time_limit"), std::string::npos) << result.err;
  const json r = report(out);
  EXPECT_EQ(r["status"], "time_limit");
  EXPECT_EQ(r["converged"], false);
  // The limit is the whole run's (the solve itself starts a little later).
  EXPECT_GT(r["wall_seconds"].get<double>(), 1.0);
  EXPECT_LT(r["wall_seconds"].get<double>(), 10.0);
  EXPECT_NE(r["message"].get<std::string>().find("time limit"), std::string::npos);
  for (int k = 0; k <= 3; ++k) EXPECT_NO_THROW(shellnewton::read_mesh((out / shell_name(k)).string())) << k;

  const fs::path unchecked = temp("unchecked");
  const fs::path file = scene("unchecked.toml", "start = \"" + plate + "\"\nend = \"" + plate_rolled +
                                                    "\"\nsteps = 2\nno-second-order-check = true\nmax-time = 600\n");
  const Result stationary = run({file.string(), "--out", unchecked.string(), "--quiet"});
  EXPECT_EQ(stationary.status, 0) << stationary.err;
  const json u = report(unchecked);
  EXPECT_EQ(u["status"], "stationary");
  EXPECT_EQ(u["second_order_checked"], false);
  EXPECT_EQ(u["second_order_method"], nullptr);
  EXPECT_EQ(u["negative_eigenvalues"], -1);

  const fs::path estimated = temp("estimated");
  const Result by_estimate = solve(plate, plate_rolled, 3, estimated, {"--second-order-method", "estimate"});
  ASSERT_EQ(by_estimate.status, 0) << by_estimate.err;
  const json e = report(estimated);
  EXPECT_EQ(e["status"], "converged");
  EXPECT_EQ(e["second_order_method"], "estimate");
  EXPECT_NE(e["message"].get<std::string>().find("a minimum by estimate"), std::string::npos);
}

// Backend-specific options reach their backend, from the command line and
// from a scene: an Ipopt iteration limit, and an unknown Ipopt option.
TEST_F(SolveCliTest, BackendOptionsReachTheBackend) {
  const Result limited = solve(plate, plate_rolled, 3, temp("limited"),
                               {"--backend", "ipopt", "--ipopt-option", "max_iter=2", "--ipopt-option", "print_level=0"});
  EXPECT_EQ(limited.status, 2) << limited.err;
  EXPECT_EQ(report(temp("limited"))["status"], "max_iterations");
  EXPECT_EQ(report(temp("limited"))["iterations"], 2);
  const fs::path file = scene("ipopt.toml", "start = \"" + plate + "\"\nend = \"" + plate_rolled +
                                                "\"\nsteps = 3\nbackend = \"ipopt\"\nipopt-option = [\"max_iter=1\"]\n");
  const Result from_scene = run({file.string(), "--quiet", "--out", temp("scene_out").string()});
  EXPECT_EQ(from_scene.status, 2) << from_scene.err;
  EXPECT_EQ(report(temp("scene_out"))["iterations"], 1);
  check_bad_input(solve(plate, plate_rolled, 3, temp("bad"), {"--backend", "ipopt", "--ipopt-option", "frobnicate=1"}),
                  {"frobnicate"});
  EXPECT_FALSE(fs::exists(temp("bad")));
  const Result noted = solve(plate, plate_rolled, 2, temp("noted"), {"--memory", "7"});
  EXPECT_EQ(noted.status, 0) << noted.err;
  EXPECT_NE(noted.err.find("note: memory is ignored by the newton backend"), std::string::npos) << noted.err;
}

TEST_F(SolveCliTest, BadInputExitsWithOneLineAndWritesNothing) {
  write_file(temp("fixed_out_of_range.txt"), "1\n5\n");
  write_file(temp("a_file"), "not a directory\n");
  const fs::path out = temp("out");
  const std::vector<std::string> pair = {"--start", square, "--end", square_bent, "--out", out.string()};
  auto with = [&](std::vector<std::string> extra) {
    extra.insert(extra.begin(), pair.begin(), pair.end());
    return extra;
  };
  const std::string missing_mesh = temp("no_such_mesh.ply").string();
  const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> cases = {
      {with({"--steps", "0"}), {"--steps 0", "must be >= 1"}},
      {with({"--eta", "-1"}), {"eta"}},
      {with({"--lambda", "0"}), {"lambda"}},
      {with({"--mu", "0"}), {"mu"}},
      {with({"--fixed", temp("fixed_out_of_range.txt").string()}), {"fixed_out_of_range.txt", "out of range"}},
      {with({"--fixed", temp("no_fixed.txt").string()}), {"no_fixed.txt"}},
      {with({"--backend", "simplex"}), {"--backend simplex", "unknown backend"}},
      {with({"--ipopt-option", "tol"}), {"--ipopt-option tol", "NAME=VALUE"}},
      {with({"--ipopt-option", "=1"}), {"--ipopt-option =1", "NAME=VALUE"}},
      {with({"--kinsol-linear-solver", "lu"}), {"--kinsol-linear-solver lu", "unknown kinsol linear solver"}},
      {with({"--kinsol-jacobian", "newton"}), {"--kinsol-jacobian newton", "unknown kinsol jacobian"}},
      {with({"--second-order-method", "exact"}), {"--second-order-method exact", "unknown second-order method"}},
      {with({"--memory", "-1"}), {"--memory -1"}},
      {with({"--precondition-every", "-3"}), {"--precondition-every -3", "must be >= 0"}},
      {with({"--wolfe-c1", "0.95"}), {"--wolfe-c1 0.95", "wolfe-c2"}},
      {with({"--wolfe-c2", "1"}), {"--wolfe-c2 1"}},
      {with({"--levels", "0"}), {"--levels 0: must be >= 1"}},
      {with({"--gtol", "nan"}), {"gtol"}},
      {with({"--max-iter", "-1"}), {"max-iter"}},
      {with({"--max-time", "-1"}), {"--max-time -1", "seconds"}},
      {with({"--start-scale", "0"}), {"start-scale"}},
      {with({"--frobnicate"}), {"--frobnicate"}},
      {{"--start", missing_mesh, "--end", square_bent, "--out", out.string()}, {"no_such_mesh.ply"}},
      {{"--start", plate, "--end", square_bent, "--out", out.string()}, {"square4_bent.ply"}},
      {{"--start", square, "--out", out.string()}, {"no end shell"}},
      {{temp("no_scene.toml").string(), "--out", out.string()}, {"no_scene.toml"}},
      {{"--start", square, "--end", square_bent, "--out", "/proc/shellnewton-test"}, {"/proc/shellnewton-test"}},
      {{"--start", square, "--end", square_bent, "--out", temp("a_file/out").string()}, {"a_file/out"}},
      {{"--start", square, "--end", square_bent, "--out", temp("a_file").string()}, {"a_file", "not a directory"}},
  };
  for (const auto& [args, mentions] : cases) {
    SCOPED_TRACE(::testing::PrintToString(args));
    check_bad_input(run(args), mentions);
    EXPECT_FALSE(fs::exists(out));
  }
  EXPECT_EQ(read_file(temp("a_file")), "not a directory\n");
}

TEST_F(SolveCliTest, BadScenesNameTheFileAndTheKey) {
  const std::string ends = "start = \"" + square + "\"\nend = \"" + square_bent + "\"\nout = \"" +
                           temp("out").string() + "\"\n";
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {ends + "frobnicate = 1\n", {"unknown key 'frobnicate'"}},
      {ends + "steps = \"eight\"\n", {"steps", "expected an integer", "a string"}},
      {ends + "steps = 2.5\n", {"steps", "expected an integer"}},
      {ends + "quiet = 1\n", {"quiet", "boolean"}},
      {ends + "steps = 0\n", {"steps = 0", "must be >= 1"}},
      {ends + "eta = -1\n", {"eta"}},
      {ends + "lambda = 0\n", {"lambda"}},
      {ends + "levels = 0\n", {"levels = 0", "must be >= 1"}},
      {ends + "ipopt-option = \"tol=1e-9\"\n", {"ipopt-option", "an array of strings"}},
      {ends + "ipopt-option = [\"tol\"]\n", {"ipopt-option = [\"tol\"]", "NAME=VALUE"}},
      {ends + "kinsol-linear-solver = \"lu\"\n", {"kinsol-linear-solver = \"lu\"", "unknown kinsol"}},
      {ends + "kinsol-jacobian = 1\n", {"kinsol-jacobian"}},
      {ends + "second-order-method = \"dense\"\n", {"second-order-method = \"dense\"", "unknown second-order"}},
      {ends + "precondition-every = -2\n", {"precondition-every = -2", "must be >= 0"}},
      {ends + "fixed = \"missing_fixed.txt\"\n", {"fixed", "missing_fixed.txt"}},
      {"end = \"" + square_bent + "\"\n", {"start", "missing"}},
      {"start = \"missing_mesh.ply\"\nend = \"" + square_bent + "\"\n", {"start", "missing_mesh.ply"}},
      {"start = \"" + square + "\"\nend = \"" + plate + "\"\n", {"key end", "plate121.ply", "connectivity"}},
      {ends + "steps = \n", {"line 4"}},
      {ends + "[solver]\nsteps = 2\n", {"unknown key 'solver'"}},
  };
  int i = 0;
  for (const auto& [text, mentions] : cases) {
    const std::string name = "bad" + std::to_string(i++) + ".toml";
    SCOPED_TRACE(text);
    std::vector<std::string> expected = mentions;
    expected.push_back(name);
    check_bad_input(run({scene(name, text).string()}), expected);
    EXPECT_FALSE(fs::exists(temp("out")));
  }
}

TEST_F(SolveCliTest, OutputsOfAnEarlierRunSurviveAFailingRun) {
  const fs::path out = temp("out");
  ASSERT_EQ(solve(plate, plate_rolled, 3, out, {"--quiet"}).status, 0);
  const auto before = snapshot(out);
  ASSERT_EQ(before.size(), 10u);  // 4 shells as .ply and .vtp, path.pvd, report.json
  check_bad_input(solve(plate, plate_rolled, 2, out, {"--eta", "-1"}), {"eta"});
  check_bad_input(solve(plate, square_bent, 2, out), {"square4_bent.ply"});
  EXPECT_EQ(snapshot(out), before);

  // A complete new run replaces them, shells of the longer path included; no temporaries remain.
  ASSERT_EQ(solve(plate, plate_rolled, 2, out, {"--quiet"}).status, 0);
  const auto after = snapshot(out);
  EXPECT_EQ(after.size(), 8u);
  for (const auto& file : after) EXPECT_NE(file.first.front(), '.') << file.first;
  EXPECT_FALSE(fs::exists(out / shell_name(3)));
  EXPECT_FALSE(fs::exists(out / "shell_003.vtp"));
  EXPECT_EQ(report(out)["steps"], 2);
  EXPECT_NE(after.at("report.json"), before.at("report.json"));
}

// SIGINT (Ctrl-C) and SIGTERM (a batch scheduler's) alike.
TEST_F(SolveCliTest, InterruptStopsWithTwoAndWritesThePathSoFar) {
  for (const int signal_number : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(signal_number == SIGINT ? "SIGINT" : "SIGTERM");
    expect_interrupted_by(signal_number, temp(std::to_string(signal_number)));
  }
}

void SolveCliTest::expect_interrupted_by(int signal_number, const fs::path& out) const {
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  const std::vector<std::string> args = {SHELLNEWTON_CLI, "--start", big_plate, "--end", big_plate_rolled,
                                         "--steps", "8", "--gtol", "1e-12", "--max-iter", "30",
                                         "--out", out.string()};
  std::vector<char*> argv;
  for (const std::string& arg : args) argv.push_back(const_cast<char*>(arg.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // An ignored or blocked signal would be inherited: give the child the default.
    ::signal(signal_number, SIG_DFL);
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, signal_number);
    ::sigprocmask(SIG_UNBLOCK, &set, nullptr);
    ::dup2(pipe_fds[1], STDERR_FILENO);
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  std::string err;
  bool sent = false;
  char buffer[4096];
  for (ssize_t n; (n = ::read(pipe_fds[0], buffer, sizeof buffer)) > 0;) {
    err.append(buffer, static_cast<std::size_t>(n));
    if (!sent && err.find("\niteration 0:") != std::string::npos &&
        err.find('\n', err.find("\niteration 0:") + 1) != std::string::npos) {
      sent = ::kill(pid, signal_number) == 0;
    }
  }
  ::close(pipe_fds[0]);
  int raw = 0;
  ASSERT_EQ(::waitpid(pid, &raw, 0), pid);
  ASSERT_TRUE(sent) << err;
  ASSERT_TRUE(WIFEXITED(raw)) << "killed by signal " << (WIFSIGNALED(raw) ? WTERMSIG(raw) : 0) << "\n" << err;
  EXPECT_EQ(WEXITSTATUS(raw), 2) << err;
  EXPECT_NE(err.find("interrupted"), std::string::npos) << err;

  const json r = report(out);
  EXPECT_EQ(r["status"], "interrupted");
  EXPECT_NE(r["message"].get<std::string>().find(signal_number == SIGINT ? "(SIGINT)" : "(SIGTERM)"),
            std::string::npos)
      << r["message"];
  EXPECT_EQ(r["converged"], false);
  EXPECT_LT(r["iterations"].get<int>(), 30);
  EXPECT_EQ(r["history"].size(), r["iterations"].get<std::size_t>() + 1);
  for (int k = 0; k <= 8; ++k) {
    const shellnewton::Mesh shell = shellnewton::read_mesh((out / shell_name(k)).string());
    EXPECT_EQ(shell.vertices.rows(), 1089) << k;
  }
  EXPECT_EQ(snapshot(out).size(), 20u);  // 9 shells as .ply and .vtp, path.pvd, report.json
}

TEST_F(SolveCliTest, BundledScenesAreValid) {
  // One step: every scene is read and checked, its files found, nothing solved.
  int found = 0;
  for (const auto& entry : fs::directory_iterator(scenes_dir)) {
    if (entry.path().extension() != ".toml") continue;
    ++found;
    SCOPED_TRACE(entry.path().string());
    const fs::path out = temp(entry.path().stem().string());
    const Result result = run({entry.path().string(), "--steps", "1", "--quiet", "--out", out.string()});
    ASSERT_EQ(result.status, 0) << result.err;
    const json r = report(out);
    EXPECT_EQ(r["scene"], entry.path().string());
    EXPECT_TRUE(fs::exists(r["start"].get<std::string>()));
    if (entry.path().stem() == "finger") {
      EXPECT_EQ(r["fixed_vertices"], 487);
      EXPECT_EQ(r["eta"], 1e-4);
    }
    if (entry.path().stem() == "sphere") {
      // Radius 2 to radius 1: one mesh, scaled.
      const shellnewton::Mesh start = shellnewton::read_mesh((out / shell_name(0)).string());
      const shellnewton::Mesh end = shellnewton::read_mesh((out / shell_name(1)).string());
      EXPECT_NEAR(start.vertices.rowwise().norm().mean(), 2.0, 1e-3);
      EXPECT_NEAR(end.vertices.rowwise().norm().mean(), 1.0, 1e-3);
      EXPECT_EQ(r["start_scale"], 2.0);
      EXPECT_EQ(r["eta"], 1e-4);
    }
  }
  EXPECT_GE(found, 5);
}

// A failing rename halfway through replacing an earlier output (a directory
// stands where the new path's shell_004.ply goes) leaves the earlier files
// as they were, and no temporaries or backups.
TEST_F(SolveCliTest, AFailingRenameLeavesTheEarlierOutputIntact) {
  const fs::path out = temp("out");
  ASSERT_EQ(solve(plate, plate_rolled, 3, out, {"--quiet"}).status, 0);
  const auto before = snapshot(out);
  fs::create_directories(out / "shell_004.ply" / "inside");
  const Result result = solve(plate, plate_rolled, 4, out, {"--quiet"});
  check_bad_input(result, {"shell_004.ply", "cannot replace the file", "earlier files are left as they were"});
  auto after = snapshot(out);
  EXPECT_EQ(after.erase("shell_004.ply"), 1u);
  EXPECT_EQ(after, before);
  EXPECT_TRUE(fs::is_directory(out / "shell_004.ply" / "inside"));
}

// An internal error (as a failing factorisation library throws) or an
// allocation failure during the solve, injected at iteration 2 through the
// test hook: exit status 3, one line, and the best valid path held written
// with a report whose status is error.
TEST_F(SolveCliTest, AFaultDuringTheSolveWritesTheBestPathAndExitsWithThree) {
  struct Case {
    std::string backend, fault, expected_message;
    bool writes_the_iterate;  // else the start: ipopt keeps its iterate to itself
  };
  const std::vector<Case> cases = {
      {"newton", "internal", "injected internal error at iteration 2", true},
      {"newton", "bad_alloc", "out of memory during the solve", true},
      {"newton-cg", "internal", "injected internal error", true},
      {"kinsol", "bad_alloc", "out of memory", true},
      {"ipopt", "internal", "injected internal error", false},
      {"lbfgs", "bad_alloc", "out of memory", true},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.backend + " " + c.fault);
    const fs::path out = temp(c.backend + "_" + c.fault);
    ASSERT_EQ(::setenv("SHELLNEWTON_INJECT_FAULT", (c.fault + ":2").c_str(), 1), 0);
    const Result result = solve(plate, plate_rolled, 3, out, {"--quiet", "--backend", c.backend, "--gtol", "1e-12"});
    ::unsetenv("SHELLNEWTON_INJECT_FAULT");
    EXPECT_EQ(result.status, 3) << result.err;
    EXPECT_EQ(result.out, "");
    EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
    EXPECT_EQ(result.err.rfind("shellnewton: internal error: ", 0), 0u) << result.err;
    EXPECT_NE(result.err.find(c.expected_message), std::string::npos) << result.err;
    EXPECT_NE(result.err.find("written to " + out.string()), std::string::npos) << result.err;
    const json r = report(out);
    EXPECT_EQ(r["status"], "error");
    EXPECT_EQ(r["converged"], false);
    EXPECT_NE(r["message"].get<std::string>().find(c.expected_message), std::string::npos) << r["message"];
    EXPECT_EQ(r["iterations"], 2);
    ASSERT_EQ(r["history"].size(), 3u);
    const double start_energy = r["history"][0]["path_energy"].get<double>();
    EXPECT_TRUE(std::isfinite(r["path_energy"].get<double>()));
    const double written = c.writes_the_iterate ? r["history"][2]["path_energy"].get<double>() : start_energy;
    EXPECT_NEAR(r["path_energy"].get<double>(), written, 1e-12 * start_energy);
    EXPECT_NE(r["message"].get<std::string>().find(c.writes_the_iterate ? "the iterate" : "the start"),
              std::string::npos)
        << r["message"];
    double sum_of_steps = 0.0;
    for (const auto& step : r["step_energies"]) sum_of_steps += step.get<double>();
    EXPECT_NEAR(r["path_energy"].get<double>(), 3 * sum_of_steps, 1e-12 * start_energy);
    for (int k = 0; k <= 3; ++k) EXPECT_NO_THROW(shellnewton::read_mesh((out / shell_name(k)).string())) << k;
  }
}

TEST_F(SolveCliTest, HelpListsSolve) {
  const Result help = run({"--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("solve"), std::string::npos) << help.out;
  const Result solve_help = run({"solve", "--help"});
  EXPECT_EQ(solve_help.status, 0);
  for (const char* option : {"--start", "--end", "--steps", "--eta", "--lambda", "--mu", "--fixed", "--backend",
                             "--levels", "--gtol", "--max-iter", "--threads", "--out", "--quiet", "--start-scale"})
    EXPECT_NE(solve_help.out.find(option), std::string::npos) << option;
  // No arguments at all is still a usage error, not a solve.
  check_bad_input(run({}), {"subcommand"});
}

}  // namespace
