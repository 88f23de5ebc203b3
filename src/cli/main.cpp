// The `shellnewton` executable: parses the command line and dispatches to a
// subcommand; a first argument that is not a subcommand means `solve`.
// Exit status: 0 done, 1 bad input or usage, 2 the solver stopped without
// meeting its tolerance, 3 internal error; on failure exactly one line
// "shellnewton: <reason>" on stderr and nothing on stdout.

#include <iostream>
#include <shellnewton/config.h>
#include <shellnewton/errors.h>
#include <shellnewton/solver.h>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/decimate_command.h"
#include "cli/energy_commands.h"
#include "cli/solve_command.h"

namespace {

constexpr int exit_bad_input = 1;
constexpr int exit_internal_error = 3;

void report(const std::string& reason) {
  std::string line = reason;
  for (char& c : line)
    if (c == '\n' || c == '\r') c = ' ';  // the contract is one line
  std::cerr << "shellnewton: " << line << std::endl;
}

/// "shellnewton energy --help" when the error is in a subcommand.
std::string help_command(const std::vector<shellnewton::cli::Command>& commands) {
  std::string help = "shellnewton";
  for (const auto& command : commands)
    if (command.app->parsed()) help += " " + command.app->get_name();
  return help + " --help";
}

/// The arguments, with "solve" inserted when the first one is neither a
/// subcommand nor a top-level option, so that `shellnewton scene.toml` and
/// `shellnewton --start A --end B` solve.
std::vector<char*> with_default_command(int argc, char** argv, const CLI::App& app) {
  std::vector<char*> args(argv, argv + argc);
  if (argc < 2) return args;  // nothing to solve: "a subcommand is required"
  const std::string first = argv[1];
  if (first == "-h" || first == "--help" || first == "--version") return args;
  for (const CLI::App* command : app.get_subcommands({}))
    if (command->check_name(first)) return args;
  static char solve[] = "solve";
  args.insert(args.begin() + 1, solve);
  return args;
}

int run(int argc, char** argv) {
  CLI::App app{"Time-discrete geodesics in the space of thin shells (Heeren, Rumpf, Wardetzky, Wirth 2012)",
               "shellnewton"};
  app.set_version_flag("--version", std::string("shellnewton ") + SHELLNEWTON_VERSION);
  app.footer("Without a subcommand the arguments are those of solve: shellnewton SCENE.toml [options] or "
             "shellnewton --start A.ply --end B.ply [options].");
  // New subcommands are added here.
  int exit_status = 0;
  const std::vector<shellnewton::cli::Command> commands = {
      shellnewton::cli::add_solve_command(app, exit_status),
      shellnewton::cli::add_energy_command(app),
      shellnewton::cli::add_path_energy_command(app),
      shellnewton::cli::add_decimate_command(app),
  };

  try {
    std::vector<char*> args = with_default_command(argc, argv, app);
    app.parse(static_cast<int>(args.size()), args.data());
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version: printed on stdout
    throw shellnewton::InputError(std::string(e.what()) + " (see " + help_command(commands) + ")");
  }
  for (const auto& command : commands) {
    if (command.app->parsed()) {
      command.run();
      std::cout.flush();
      if (!std::cout) throw std::runtime_error("cannot write the result to standard output");
      return exit_status;
    }
  }
  // Not CLI11's require_subcommand(): an unknown word should be named as such (an ExtrasError).
  std::string names;
  for (const auto& command : commands) names += (names.empty() ? "" : ", ") + command.app->get_name();
  throw shellnewton::InputError("a subcommand is required: " + names + " (see shellnewton --help)");
}

}  // namespace

int main(int argc, char** argv) {
  shellnewton::retain_freed_memory();
  try {
    return run(argc, argv);
  } catch (const shellnewton::InputError& e) {
    report(e.what());
    return exit_bad_input;
  } catch (const std::exception& e) {
    report(std::string("internal error: ") + e.what());
    return exit_internal_error;
  } catch (...) {
    report("internal error: unknown exception");
    return exit_internal_error;
  }
}
