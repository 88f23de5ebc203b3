#include "cli/cascade_settings.h"

#include <cstdio>
#include <shellnewton/errors.h>
#include <sstream>

namespace shellnewton::cli {
namespace {

std::string number(const char* format, double value) {
  char text[48];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

std::string plural(int count, const char* word) {
  return std::to_string(count) + " " + word + (count == 1 ? "" : "s");
}

}  // namespace

std::optional<std::vector<Vertices>> read_initial_path(SolveSettings& settings, const Shells& shells) {
  if (settings.init.empty()) return std::nullopt;
  const std::string prefix = settings.from_scene.count("init") ? settings.scene + ": key init: " : "";
  if (settings.auto_levels || settings.levels != 1)
    throw InputError(prefix + describe_setting(settings, "init") +
                     ": a path on the input meshes starts the finest level: use --levels 1");
  std::vector<Vertices> path;
  try {
    path = read_solved_path(settings.init, shells.topology, shells.vertices[0], shells.vertices[1]);
  } catch (const InputError& e) {
    throw InputError(prefix + e.what());
  }
  const int steps = static_cast<int>(path.size()) - 1;
  if (!settings.auto_steps && !reachable_by_refinement(steps, settings.steps))
    throw InputError(describe_setting(settings, "steps") + ": cannot be reached from the K = " +
                     std::to_string(steps) + " of " + settings.init + " by halving steps (K = " +
                     std::to_string(steps) + "·2^m)");
  return path;
}

Hierarchy build_hierarchy(const SolveSettings& settings, const Shells& shells, const std::vector<int>& fixed,
                          Backend finest_backend, std::string& note) {
  DecimationOptions decimation;
  decimation.reduction = settings.reduction;
  decimation.material = settings.material;
  decimation.levels = settings.levels;
  double turn = 0.0;
  if (settings.auto_levels) {
    turn = face_turn_degrees(shells.topology, shells.vertices[0], shells.vertices[1]);
    decimation.levels =
        automatic_levels(shells.topology, fixed, turn, automatic_levels_rule(finest_backend, settings.precondition_every),
                         settings.reduction);
  }
  Hierarchy hierarchy =
      Hierarchy::build(shells.topology, shells.vertices[0], shells.vertices[1], fixed, decimation);
  if (settings.auto_levels)
    note = "levels auto: " + std::to_string(hierarchy.num_levels()) + " (the faces turn by " + number("%.1f", turn) +
           " degrees, 90th percentile; one level below " + number("%g", kAutomaticMinTurnDegrees) + " degrees"
           " unless the backend is newton or lbfgs without a preconditioner; dfp and lbfgs without one down to " +
           std::to_string(kAutomaticCoarsestFreeVerticesGradientOnly) + " free vertices)\n";
  else if (hierarchy.num_levels() < settings.levels)
    note = "note: " + std::to_string(hierarchy.num_levels()) + " levels, not " + std::to_string(settings.levels) +
           ": the mesh cannot be decimated further (fixed vertices, boundaries, the angle bound)\n";
  return hierarchy;
}

CascadeOptions cascade_options(SolveSettings& settings, const SolverOptions& base,
                               const std::vector<Backend>& backends, int levels,
                               const std::optional<std::vector<Vertices>>& initial) {
  CascadeOptions options;
  options.auto_steps = settings.auto_steps;
  options.steps = !settings.auto_steps ? settings.steps : initial ? static_cast<int>(initial->size()) - 1 : 2;
  options.steps_tolerance = settings.steps_tol;
  options.eta_from = settings.eta_from;
  options.base = base;
  if (backends.size() > 1) options.backends = backends;
  if (backends.size() > 1 && static_cast<int>(backends.size()) != levels)
    throw InputError(describe_setting(settings, "backend") + ": " + plural(static_cast<int>(backends.size()), "backend") +
                     " for " + plural(levels, "level") +
                     (settings.auto_levels ? " (--levels auto chose " + std::to_string(levels) + ")" : "") +
                     ": give one, or one per level (coarsest first)");
  if (const std::string why = options.validate(levels); !why.empty()) throw InputError(why);
  return options;
}

bool is_cascade(const CascadeOptions& options, int levels, const std::optional<std::vector<Vertices>>& initial) {
  return levels > 1 || options.auto_steps || options.eta_from > 0 ||
         (initial && static_cast<int>(initial->size()) - 1 != options.steps);
}

std::string stage_line(const CascadeStage& stage) {
  std::ostringstream line;
  line << "level " << stage.level + 1 << " of " << stage.levels << ": " << stage.vertices << " vertices, ";
  if (stage.kind == CascadeStage::Kind::kRefineInTime)
    line << "temporal refinement to K = " << stage.steps << " (" << to_string(stage.backend) << ")\n";
  else if (stage.kind == CascadeStage::Kind::kEtaContinuation)
    line << "K = " << stage.steps << ", " << to_string(stage.backend) << ", continuation in eta: eta = "
         << number("%g", stage.eta) << "\n";
  else
    line << "K = " << stage.steps << ", " << to_string(stage.backend) << "\n";
  return line.str();
}

std::string cascade_lines(const CascadeResult& result) {
  std::ostringstream lines;
  const int count = static_cast<int>(result.per_level.size());
  for (int l = 0; l < count; ++l) {
    const LevelSummary& level = result.per_level[static_cast<std::size_t>(l)];
    lines << "level " << l + 1 << " of " << count << ": " << level.vertices << " vertices, K = " << level.steps
          << ", " << to_string(level.backend) << ": " << to_string(level.status) << ", "
          << plural(level.iterations, "iteration");
    if (level.refinement_iterations > 0)
      lines << " (+ " << level.refinement_iterations << " in temporal refinement)";
    int continuation_iterations = 0;
    for (const ContinuationStage& stage : level.eta_continuation) continuation_iterations += stage.iterations;
    if (!level.eta_continuation.empty())
      lines << " (+ " << continuation_iterations << " in continuation in eta)";
    lines << ", E = " << number("%.10e", level.path_energy) << ", " << number("%.2f", level.seconds) << " s\n";
    for (const ContinuationStage& stage : level.eta_continuation)
      lines << "  eta = " << number("%g", stage.eta) << ": " << to_string(stage.status) << ", "
            << plural(stage.iterations, "iteration") << ", E = " << number("%.10e", stage.path_energy)
            << ", |grad E| = " << number("%.3e", stage.gradient_norm) << ", " << number("%.2f", stage.seconds)
            << " s\n";
  }
  if (result.steps_auto) {
    const StepsRefinement& refinement = *result.steps_auto;
    lines << "steps auto:";
    for (const StepsSample& sample : refinement.samples)
      lines << " K = " << sample.steps << ": E = " << number("%.10e", sample.path_energy) << ";";
    lines << (refinement.converged ? " settled" : " not settled") << " to " << number("%.3g", refinement.tolerance)
          << " (relative)";
    const StepsExtrapolation& fit = refinement.extrapolation;
    if (fit.valid)
      lines << "; K -> inf: E = " << number("%.10e", fit.path_energy) << " +- " << number("%.2e", fit.error)
            << " (order " << number("%.2f", fit.order) << ")";
    else
      lines << "; no extrapolation: " << fit.message;
    lines << "\n";
  }
  return lines.str();
}

}  // namespace shellnewton::cli
