#pragma once
/// @file
/// What `solve` needs for the multilevel cascade beyond a plain solve: the
/// levels (--levels, --reduction), the cascade's options (--backend per
/// level, --steps auto, --steps-tol), the start path of --init, and the
/// lines that say on stderr what the cascade did.

#include <optional>
#include <shellnewton/cascade.h>
#include <vector>

#include "cli/command.h"
#include "cli/scene.h"

namespace shellnewton::cli {

/// The path of --init, checked against the end shells (connectivity,
/// positions) and the steps; nullopt without --init. Throws InputError.
std::optional<std::vector<Vertices>> read_initial_path(SolveSettings& settings, const Shells& shells);

/// The hierarchy of the cascade (--levels, --reduction; --levels auto
/// weighs the deformation and `finest_backend`), the finest level being the
/// problem itself. It may have fewer levels than asked for. `note` becomes
/// a line for stderr: what --levels auto chose and why, or that there are
/// fewer levels than asked (else empty).
Hierarchy build_hierarchy(const SolveSettings& settings, const Shells& shells, const std::vector<int>& fixed,
                          Backend finest_backend, std::string& note);

/// The cascade's options over `base` (checked: a per-level backend list must
/// fit the number of levels); `initial` is the --init path, if any.
CascadeOptions cascade_options(SolveSettings& settings, const SolverOptions& base,
                               const std::vector<Backend>& backends, int levels,
                               const std::optional<std::vector<Vertices>>& initial);

/// Whether the cascade is more than one solve of the problem from its start.
bool is_cascade(const CascadeOptions& options, int levels, const std::optional<std::vector<Vertices>>& initial);

/// "level 2 of 3: 612 vertices, K = 4, newton" before each stage.
std::string stage_line(const CascadeStage& stage);

/// What the cascade did, one line per level (and per K for --steps auto).
std::string cascade_lines(const CascadeResult& result);

}  // namespace shellnewton::cli
