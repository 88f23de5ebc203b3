// Reading back a path that write_solve_output() wrote, to start a solve from
// it (`solve --init DIR`): K from its report.json, then every shell, each
// checked against the problem it is to start (connectivity, end shells).

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <shellnewton/cascade.h>
#include <shellnewton/errors.h>
#include <sstream>

namespace shellnewton {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const fs::path& path, const std::string& reason) {
  throw InputError(path.string() + ": " + reason);
}

int steps_from_report(const fs::path& directory) {
  const fs::path report = directory / "report.json";
  std::error_code ec;
  if (!fs::is_regular_file(report, ec)) fail(directory, "no report.json: not a path written by shellnewton solve");
  std::ifstream in(report, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::exception&) {
    fail(report, "not valid JSON");
  }
  const auto steps = json.find("steps");
  if (!json.is_object() || steps == json.end() || !steps->is_number_integer() || steps->get<long>() < 1 ||
      steps->get<long>() > 1000000)
    fail(report, "no valid \"steps\" (the number of steps K)");
  return steps->get<int>();
}

/// Throws when `shell` is not `expected` to round-off: the files hold doubles.
void check_end_shell(const fs::path& file, const Vertices& shell, const Vertices& expected, const char* which) {
  const double size = (expected.colwise().maxCoeff() - expected.colwise().minCoeff()).norm();
  Eigen::Index worst = 0;
  const double distance = (shell - expected).rowwise().norm().maxCoeff(&worst);
  if (distance > 1e-12 * size)
    fail(file, std::string("not the ") + which + " shell of this solve (vertex " + std::to_string(worst) + " is " +
                   std::to_string(distance) + " away from it)");
}

}  // namespace

std::vector<Vertices> read_solved_path(const std::string& directory, const Topology& topology, const Vertices& start,
                                       const Vertices& end) {
  const fs::path dir(directory);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) fail(dir, "not a directory (a path written by shellnewton solve)");
  const int steps = steps_from_report(dir);
  const Mesh reference{start, topology.faces};
  std::vector<Vertices> shells;
  for (int k = 0; k <= steps; ++k) {
    const fs::path file = dir / shell_file_name(k, steps);
    if (!fs::is_regular_file(file, ec))
      fail(file, "missing (report.json says K = " + std::to_string(steps) + ": " + shell_file_name(0, steps) +
                     " ... " + shell_file_name(steps, steps) + ")");
    const Mesh mesh = read_mesh(file.string());
    check_same_connectivity(reference, "the start shell", mesh, file.string());
    validate_shell(mesh, file.string());
    shells.push_back(mesh.vertices);
  }
  check_end_shell(dir / shell_file_name(0, steps), shells.front(), start, "start");
  check_end_shell(dir / shell_file_name(steps, steps), shells.back(), end, "end");
  return shells;
}

}  // namespace shellnewton
