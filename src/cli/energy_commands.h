#pragma once
/// @file
/// The subcommands that evaluate energies of given shells (README, "energy, path-energy"):
///   shellnewton energy --undeformed A --deformed B [material] [--json]
///   shellnewton path-energy S0 S1 ... SK [material] [--json]

#include "cli/command.h"

namespace shellnewton::cli {

Command add_energy_command(CLI::App& parent);
Command add_path_energy_command(CLI::App& parent);

}  // namespace shellnewton::cli
