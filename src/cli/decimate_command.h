#pragma once
/// @file
/// The subcommand that writes every level of the multilevel hierarchy, so
/// that a user can look at what a cascade solves:
///   shellnewton decimate --start A --end B [--fixed F] --levels L|auto
///                        [--reduction F] [--min-angle DEG]
///                        [--deformation-weight W] [material] --out DIR

#include "cli/command.h"

namespace shellnewton::cli {

Command add_decimate_command(CLI::App& parent);

}  // namespace shellnewton::cli
