// `shellnewton decimate`: builds the hierarchy of the multilevel cascade
// from the command line and writes its levels (write_levels), so that a user
// can look at what a cascade would solve. Every option is checked before the
// meshes are read, the meshes before anything is written.

#include "cli/decimate_command.h"

#include <chrono>
#include <iostream>
#include <memory>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>

namespace shellnewton::cli {
namespace {

struct DecimateOptions {
  std::string start, end, fixed, out;
  std::string levels;
  DecimationOptions decimation;
};

/// --levels: a positive integer; 0 for "auto" (levels_for_size, once the mesh is read).
int parse_levels(const std::string& text) {
  if (text == "auto") return 0;
  std::size_t used = 0;
  int levels = 0;
  try {
    levels = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || levels < 1)
    throw InputError("--levels: expected a positive integer or auto, got '" + text + "'");
  return levels;
}

void run_decimate(DecimateOptions options) {
  const int levels = parse_levels(options.levels);
  if (const std::string problem = options.decimation.validate(); !problem.empty())
    throw InputError("decimate: " + problem);
  if (options.decimation.deformation_weight > 0.0) options.decimation.material.validate();
  const Shells shells = read_shells({options.start, options.end});
  const std::vector<int> fixed =
      options.fixed.empty() ? std::vector<int>{} : read_vertex_indices(options.fixed, shells.topology.num_vertices);
  options.decimation.levels =
      levels > 0 ? levels : levels_for_size(shells.topology, fixed, options.decimation.reduction);
  const auto began = std::chrono::steady_clock::now();
  const Hierarchy hierarchy =
      Hierarchy::build(shells.topology, shells.vertices[0], shells.vertices[1], fixed, options.decimation);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
  write_levels(hierarchy, options.out);

  std::cout << "levels: " << hierarchy.num_levels() << " (asked for " << options.decimation.levels << ")\n";
  if (hierarchy.num_levels() < options.decimation.levels)
    std::cout << "note: the mesh could not be decimated further with its fixed vertices, boundaries and "
                 "angle bound\n";
  for (int l = 0; l < hierarchy.num_levels(); ++l) {
    const Level& level = hierarchy.level(l);
    std::cout << "level " << l << ": " << level.topology.num_vertices << " vertices, " << level.topology.num_faces()
              << " faces, " << level.fixed_vertices.size() << " fixed\n";
  }
  std::cout << "seconds: " << format_number(seconds) << '\n';
}

}  // namespace

Command add_decimate_command(CLI::App& parent) {
  auto options = std::make_shared<DecimateOptions>();
  CLI::App* app = parent.add_subcommand(
      "decimate", "Write every level of the multilevel hierarchy (coarsest first) as level_<l>_start.ply, "
                  "level_<l>_end.ply and level_<l>_fixed.txt");
  app->add_option("--start", options->start, "start shell (PLY, OBJ or OFF)")->required();
  app->add_option("--end", options->end, "end shell, with the connectivity of the start shell")->required();
  app->add_option("--fixed", options->fixed, "fixed-vertex file (zero-based indices, one a line)");
  app->add_option("--levels", options->levels, "number of levels, the input included, or auto")->required();
  app->add_option("--reduction", options->decimation.reduction, "node factor between levels, in (0, 1)")
      ->capture_default_str();
  app->add_option("--min-angle", options->decimation.min_angle_degrees,
                  "smallest triangle angle (degrees) a collapse may leave, in either shell")
      ->capture_default_str();
  app->add_option("--deformation-weight", options->decimation.deformation_weight,
                  "weight of the deformation energy density in the collapse cost (0: quadrics only)")
      ->capture_default_str();
  add_material_options(*app, options->decimation.material);
  app->add_option("--out", options->out, "output directory (created if missing)")->required();
  return {app, [options] { run_decimate(*options); }};
}

}  // namespace shellnewton::cli
