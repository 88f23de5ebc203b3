#pragma once
/// @file
/// What the subcommands of the `shellnewton` executable share: how a
/// subcommand plugs into main(), the material options, reading and checking
/// the input shells, and number formatting.

#include <CLI/CLI.hpp>
#include <cstddef>
#include <functional>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <string>
#include <vector>

namespace shellnewton::cli {

/// A subcommand: its parser (owned by the parent CLI::App) and the action run
/// after a successful parse. The action prints its result on stdout and throws
/// InputError on bad input, so that main() owns the exit statuses.
struct Command {
  CLI::App* app = nullptr;
  std::function<void()> run;
};

/// Adds --eta, --lambda and --mu (defaults: those of Material) to `app`.
void add_material_options(CLI::App& app, Material& material);

/// Input shells that have passed every check: each one read, valid
/// (validate_shell), and with the connectivity of the first one.
struct Shells {
  std::vector<std::string> names;  ///< the paths as given
  std::vector<Vertices> vertices;
  Topology topology;  ///< of the first shell, shared by all
};

/// Reads and checks every file before anything is computed; throws InputError
/// naming the first bad file.
Shells read_shells(const std::vector<std::string>& paths);

/// W[shells i, shells j] by terms. Throws InputError when W is +inf (naming the
/// collapsed triangle of the deformed shell), so no caller ever prints inf.
EnergyTerms checked_energy(const Shells& shells, const Material& material, std::size_t undeformed,
                           std::size_t deformed);

/// `value` with 17 significant digits: enough to round-trip a double.
std::string format_number(double value);

}  // namespace shellnewton::cli
