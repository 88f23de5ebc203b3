#pragma once
// Command-line options of the benchmarks: "--name value" pairs over defaults.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <shellnewton/config.h>
#include <shellnewton/mesh.h>
#include <shellnewton/output.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace shellnewton::bench {

/// body() in a child process of its own, its JSON passed back through a
/// pipe: a case of a benchmark then starts as a command does, with memory
/// that it touches for the first time, and does not find the heap an
/// earlier case grew and kept (retain_freed_memory; docs/multilevel.md,
/// "Measuring a cascade"). Returns null when the child died without an
/// answer (a crash, the out-of-memory killer); an exception in the child
/// becomes an std::runtime_error here. `usage`, if given, receives the
/// child's resource usage (peak memory, processor time). The parent must
/// not have started OpenMP or OpenBLAS threads (the child of a threaded
/// process inherits locks held by threads it does not have).
inline nlohmann::json run_in_child(const std::function<nlohmann::json()>& body, rusage* usage = nullptr) {
  int pipe_ends[2];
  if (pipe(pipe_ends) != 0) throw std::runtime_error("bench: no pipe for a child process");
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t child = fork();
  if (child < 0) throw std::runtime_error("bench: fork failed");
  if (child == 0) {
    close(pipe_ends[0]);
    std::string text;
    try {
      text = body().dump();
    } catch (const std::exception& e) {
      text = nlohmann::json{{"child_error", e.what()}}.dump();
    }
    std::fflush(stdout);
    for (std::size_t done = 0; done < text.size();) {
      const ssize_t n = write(pipe_ends[1], text.data() + done, text.size() - done);
      if (n <= 0) _exit(2);
      done += static_cast<std::size_t>(n);
    }
    _exit(0);
  }
  close(pipe_ends[1]);
  std::string text;
  char buffer[65536];
  for (ssize_t n; (n = read(pipe_ends[0], buffer, sizeof buffer)) > 0;) text.append(buffer, static_cast<std::size_t>(n));
  close(pipe_ends[0]);
  int status = 0;
  rusage ignored{};
  wait4(child, &status, 0, usage ? usage : &ignored);
  if (text.empty()) return nullptr;
  nlohmann::json result = nlohmann::json::parse(text);
  if (result.contains("child_error")) throw std::runtime_error(result["child_error"].get<std::string>());
  return result;
}

/// Returns `defaults` with the values given on the command line; exits with
/// status 1 on an unknown option or a missing value, or when the output
/// folder (option "out", created if missing) cannot be written, so that no
/// result is computed only to be lost.
inline std::map<std::string, std::string> parse_options(int argc, char** argv,
                                                        std::map<std::string, std::string> defaults) {
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag.rfind("--", 0) != 0 || !defaults.count(flag.substr(2)) || i + 1 >= argc) {
      std::fprintf(stderr, "%s: unknown option or missing value: %s\n", argv[0], flag.c_str());
      std::exit(1);
    }
    defaults[flag.substr(2)] = argv[i + 1];
  }
  if (defaults.count("out")) {
    const std::filesystem::path out = defaults["out"], probe = out / ".bench_write_test";
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (!std::ofstream(probe)) {
      std::fprintf(stderr, "%s: cannot write to the output folder %s\n", argv[0], out.c_str());
      std::exit(1);
    }
    std::filesystem::remove(probe, ec);
  }
  return defaults;
}

/// The comma-separated items of `list` ("a,b,c"), empty ones dropped.
inline std::vector<std::string> split(const std::string& list) {
  std::vector<std::string> items;
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) items.push_back(item);
  return items;
}

/// The median of `values` (the upper one of an even count).
inline double median(std::vector<double> values) {
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2), values.end());
  return values[values.size() / 2];
}

/// The path energy of a bundled scene: meshes and fixed-vertex file relative to `data`.
inline PathEnergy load_path(const std::string& data, const std::string& start, const std::string& end,
                            const std::string& fixed, double eta, int steps) {
  const Mesh a = read_mesh(data + "/" + start), b = read_mesh(data + "/" + end);
  const Topology topology = build_topology(a.faces, static_cast<int>(a.vertices.rows()), start);
  Material material;
  material.eta = eta;
  return PathEnergy(topology, a.vertices, b.vertices, steps, material,
                    read_vertex_indices(data + "/" + fixed, topology.num_vertices));
}

/// The finger with fixed base, η = 1e-4: the scene of the solver benchmarks.
inline PathEnergy fixed_base_finger(const std::string& data, int steps = 8) {
  return load_path(data, "finger/finger0.ply", "finger/finger1.ply", "finger/finger_fixed.txt", 1e-4, steps);
}

/// The record of a benchmark's solve: its report (solve_report: status,
/// message, evaluation counts, tolerances, timings, history, …), plus the
/// time per iteration and the iteration and time at which ‖∇E‖ first fell
/// below the paper's criterion (−1 if it never did).
inline nlohmann::json solve_record(const PathEnergy& path, const SolverSummary& s, const Eigen::VectorXd& x) {
  nlohmann::json record = nlohmann::json::parse(solve_report(path, s, x));
  record["seconds_per_iteration"] = s.iterations > 0 ? s.timings.total / s.iterations : 0.0;
  record["paper_criterion_iteration"] = -1;
  record["paper_criterion_seconds"] = -1.0;
  const double paper = paper_gradient_tolerance(path);
  for (const IterationRecord& r : s.history)
    if (r.gradient_norm < paper) {
      record["paper_criterion_iteration"] = r.iteration;
      record["paper_criterion_seconds"] = r.seconds;
      break;
    }
  return record;
}

/// The first line `command` prints ("" if it fails).
inline std::string command_line_output(const std::string& command) {
  std::string line;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buffer[512];
    if (std::fgets(buffer, sizeof buffer, pipe)) line = buffer;
    pclose(pipe);
  }
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  return line;
}

/// Where and when a result was made: the commit of the source tree `source`
/// (and whether it had uncommitted changes), the date (UTC), the machine's
/// cores and processor, the BLAS the library was configured with and the
/// BLAS/OpenMP thread settings of the environment.
inline nlohmann::json stamp(const std::string& source) {
  const std::string git = "git -C '" + source + "' ";
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  const auto env = [](const char* name) { const char* v = std::getenv(name); return v ? std::string(v) : std::string(); };
  std::string cpu = command_line_output("grep -m1 'model name' /proc/cpuinfo 2>/dev/null");
  if (const auto colon = cpu.find(':'); colon != std::string::npos) cpu = cpu.substr(colon + 2);
  return {{"commit", command_line_output(git + "rev-parse HEAD 2>/dev/null")},
          {"uncommitted_changes", !command_line_output(git + "status --porcelain --untracked-files=no 2>/dev/null").empty()},
          {"date", date},
          {"cores", std::thread::hardware_concurrency()},
          {"cpu", cpu},
          {"blas", SHELLNEWTON_BLAS_LIBRARY},
          {"OPENBLAS_NUM_THREADS", env("OPENBLAS_NUM_THREADS")},
          {"OMP_NUM_THREADS", env("OMP_NUM_THREADS")},
          {"version", SHELLNEWTON_VERSION}};
}

}  // namespace shellnewton::bench
