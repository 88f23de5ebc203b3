// shellnewton render: checks a solve's output folder (report.json, shells
// with one connectivity and the face properties) so that bad input gets the
// usual one-line error, then runs render.py with the Python that has
// matplotlib. The script is found relative to the executable: installed in
// <prefix>/share/shellnewton, or in the build tree beside the executable.
#include "cli/render_command.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <shellnewton/errors.h>
#include <shellnewton/output.h>
#include <sstream>

extern char** environ;

namespace shellnewton::cli {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kQuantities = {"w_mem", "w_bend", "det_a", "tr_a"};

struct RenderOptions {
  std::string directory;
  std::string color = "w_mem";
  std::string out;  ///< FILE.png (the strip; the superimposed view beside it) or a prefix; empty: DIR/path
};

[[noreturn]] void fail(const std::string& what, const std::string& reason) { throw InputError(what + ": " + reason); }

bool has_extension(const std::string& path, const std::string& extension) {
  std::string actual = fs::path(path).extension().string();
  std::transform(actual.begin(), actual.end(), actual.begin(), [](unsigned char c) { return std::tolower(c); });
  return actual == extension;
}

/// The report's list of shells, after checking what the drawing reads from it.
std::vector<std::string> shells_of_report(const fs::path& report_path) {
  const std::string name = report_path.string();
  std::ifstream file(report_path, std::ios::binary);
  if (!file) fail(name, "missing or unreadable (not the output folder of shellnewton solve?)");
  nlohmann::json report;
  try {
    report = nlohmann::json::parse(file);
  } catch (const nlohmann::json::exception& e) {
    fail(name, std::string("not valid JSON: ") + e.what());
  }
  if (!report.is_object()) fail(name, "not a JSON object");
  const auto require = [&](const char* key, bool (*ok)(const nlohmann::json&), const char* what) {
    if (!report.contains(key) || !ok(report[key])) fail(name, std::string("key ") + key + ": " + what);
  };
  require("path_energy", [](const nlohmann::json& v) { return v.is_number(); }, "missing or not a number");
  require("eta", [](const nlohmann::json& v) { return v.is_number(); }, "missing or not a number");
  require("status", [](const nlohmann::json& v) { return v.is_string(); }, "missing or not a string");
  require("shells", [](const nlohmann::json& v) { return v.is_array() && v.size() >= 2; },
          "missing or not a list of at least 2 file names");
  require("steps", [](const nlohmann::json& v) { return v.is_number_integer(); }, "missing or not an integer");
  if (report["steps"].get<long>() + 1 != static_cast<long>(report["shells"].size()))
    fail(name, "key steps: is not the number of shells minus 1");
  std::vector<std::string> shells;
  for (const auto& shell : report["shells"]) {
    const bool plain = shell.is_string() && !shell.get<std::string>().empty() &&
                       fs::path(shell.get<std::string>()).filename() == shell.get<std::string>();
    if (!plain) fail(name, "key shells: an entry is not a file name in the folder");
    shells.push_back(shell.get<std::string>());
  }
  return shells;
}

/// The face properties the drawing needs, declared in the PLY header of a
/// shell that read_shells() has read (so the header itself is well formed).
void check_face_properties(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::string line, element;
  std::set<std::string> properties;
  bool binary = false;
  while (std::getline(file, line) && line != "end_header" && line != "end_header\r") {
    std::istringstream words(line);
    std::string word, type, name;
    words >> word;
    if (word == "format") {
      words >> type;
      binary = type == "binary_little_endian";
    } else if (word == "element") {
      words >> element;
    } else if (word == "property" && element == "face" && words >> type >> name && type != "list") {
      properties.insert(name);
    }
  }
  if (!binary) fail(path, "not binary little-endian PLY (not written by shellnewton solve?)");
  for (const std::string& quantity : kQuantities)
    if (!properties.count(quantity))
      fail(path, "no face property " + quantity + " (not written by shellnewton solve?)");
}

/// The folder's shells, read and checked as `path-energy` checks its input.
void check_folder(const std::string& directory) {
  std::error_code ec;
  if (!fs::exists(directory, ec)) fail(directory, "no such folder");
  if (!fs::is_directory(directory, ec)) fail(directory, "not a folder (expected the output folder of a solve)");
  std::vector<std::string> paths;
  for (const std::string& shell : shells_of_report(fs::path(directory) / "report.json")) {
    paths.push_back((fs::path(directory) / shell).string());
    if (!has_extension(paths.back(), ".ply")) fail(paths.back(), "a shell of the report is not a .ply file");
  }
  read_shells(paths);  // each one valid, all with the connectivity of the first
  for (const std::string& path : paths) check_face_properties(path);
}

std::string executable_directory() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw InternalError("render: cannot find the executable's folder: " + ec.message());
  return self.parent_path().string();
}

/// render.py: installed (<bin>/SHELLNEWTON_SCRIPT_DIR) or in the build tree (<bin>/share/shellnewton).
std::string find_script() {
  const fs::path bin = executable_directory();
  const fs::path candidates[] = {bin / SHELLNEWTON_SCRIPT_DIR / "render.py", bin / "share/shellnewton/render.py"};
  for (const fs::path& candidate : candidates)
    if (fs::is_regular_file(candidate)) return candidate.lexically_normal().string();
  throw InternalError("render: render.py is not installed (looked for " + candidates[0].lexically_normal().string() +
                      " and " + candidates[1].string() + ")");
}

/// SHELLNEWTON_PYTHON from the environment, else the interpreter configured at build time.
std::string python_interpreter() {
  const char* chosen = std::getenv("SHELLNEWTON_PYTHON");
  const std::string python = chosen && *chosen ? chosen : SHELLNEWTON_PYTHON;
  if (::access(python.c_str(), X_OK) != 0)
    fail("render", "the Python interpreter " + python + " is missing (install python3-matplotlib, or set "
                   "SHELLNEWTON_PYTHON to a python3 with numpy and matplotlib)");
  return python;
}

/// The two pictures: the strip and the superimposed view.
std::pair<std::string, std::string> output_files(const RenderOptions& options) {
  const std::string out = options.out.empty() ? (fs::path(options.directory) / "path").string() : options.out;
  if (has_extension(out, ".png"))
    return {out, out.substr(0, out.size() - 4) + "_superimposed.png"};
  return {out + "_" + options.color + ".png", out + "_superimposed.png"};
}

int run_script(const std::vector<std::string>& arguments) {
  std::vector<char*> argv;
  for (const std::string& argument : arguments) argv.push_back(const_cast<char*>(argument.c_str()));
  argv.push_back(nullptr);
  pid_t child = 0;
  if (const int error = posix_spawn(&child, argv[0], nullptr, nullptr, argv.data(), environ); error != 0)
    throw InternalError("render: cannot run " + arguments[0] + ": " + std::strerror(error));
  int status = 0;
  while (waitpid(child, &status, 0) < 0)
    if (errno != EINTR) throw InternalError(std::string("render: waitpid: ") + std::strerror(errno));
  if (WIFSIGNALED(status))
    throw InternalError("render: " + arguments[1] + " was ended by signal " + std::to_string(WTERMSIG(status)));
  return WEXITSTATUS(status);
}

int run_render(const RenderOptions& options) {
  if (std::find(kQuantities.begin(), kQuantities.end(), options.color) == kQuantities.end())
    fail("--color " + options.color, "unknown quantity (choose w_mem, w_bend, det_a or tr_a)");
  check_folder(options.directory);
  const auto [strip, superimposed] = output_files(options);
  const fs::path folder = fs::path(strip).parent_path();
  prepare_output_directory(folder.empty() ? "." : folder.string());
  const std::string python = python_interpreter();
  const int status = run_script({python, find_script(), options.directory, options.color, strip, superimposed});
  if (status == 0) std::cout << strip << '\n' << superimposed << '\n';
  return status;  // render.py has printed its one line on failure
}

}  // namespace

Command add_render_command(CLI::App& parent, int& exit_status) {
  auto options = std::make_shared<RenderOptions>();
  CLI::App* app = parent.add_subcommand(
      "render", "PNG pictures of a solved path: the shells side by side, and all of them superimposed");
  app->add_option("dir", options->directory, "output folder of shellnewton solve (report.json, shell_*.ply)")
      ->required();
  app->add_option("--color", options->color, "face quantity of the strip: w_mem, w_bend, det_a or tr_a")
      ->capture_default_str();
  app->add_option("--out", options->out,
                  "FILE.png for the strip (the superimposed view goes to FILE_superimposed.png), or a prefix P "
                  "(P_<color>.png, P_superimposed.png); default DIR/path");
  app->footer("Prints the two file names on stdout. Needs python3 with numpy and matplotlib (SHELLNEWTON_PYTHON "
              "chooses the interpreter). Exit status: 0 drawn, 1 bad input or missing package, 3 internal error.");
  return {app, [options, &exit_status] { exit_status = run_render(*options); }};
}

}  // namespace shellnewton::cli
