#pragma once
/// @file
/// The subcommand that draws a solved path (docs/render.md):
///   shellnewton render DIR [--color w_mem|w_bend|det_a|tr_a] [--out FILE.png or PREFIX]
/// It checks DIR here and draws with the installed script render.py
/// (matplotlib), whose exit status becomes the command's.

#include "cli/command.h"

namespace shellnewton::cli {

/// The action stores the exit status of the drawing (0, 1 or 3) in `exit_status`.
Command add_render_command(CLI::App& parent, int& exit_status);

}  // namespace shellnewton::cli
