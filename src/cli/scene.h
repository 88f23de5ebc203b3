#pragma once
/// @file
/// The settings of `shellnewton solve` (README, "solve") and the scene file that can
/// hold them: a TOML table whose keys are the option names without "--"
/// (plus start-scale and end-scale). Options given on the command line
/// override the scene.

#include <functional>
#include <set>
#include <shellnewton/energy.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/solver.h>
#include <string>
#include <variant>
#include <vector>

namespace shellnewton::cli {

struct SolveSettings {
  std::string scene;  ///< the scene file; empty: none
  std::string start, end;
  std::string fixed;  ///< fixed-vertex file; empty: none
  int steps = 8;
  Material material;
  std::string backend = "newton";
  int levels = 1;
  bool auto_levels = false;  ///< --levels auto
  bool auto_steps = false;   ///< --steps auto
  double reduction = DecimationOptions{}.reduction;
  double steps_tol = 1e-3;
  double eta_from = 0.0;  ///< --eta-from: continuation in eta from this bending weight; 0: none
  std::string init;  ///< --init: a path that solve wrote; empty: none
  std::string write_levels;  ///< --write-levels: folder for every level's shells; empty: none
  double gtol = -1.0;  ///< negative: the paper's criterion
  int max_iter = SolverOptions{}.max_iterations;
  int threads = 0;  ///< 0: OpenMP's default
  std::string out = "shellnewton-out";
  bool quiet = false;
  double start_scale = 1.0, end_scale = 1.0;  ///< uniform scaling about the origin after reading
  // Backend-specific (see SolverOptions).
  std::string kinsol_linear_solver = "direct";
  std::string kinsol_jacobian = "phased";
  std::vector<std::string> ipopt_options;  ///< "name=value", repeatable
  int memory = 0;
  int precondition_every = 0;
  double wolfe_c1 = SolverOptions{}.wolfe_c1, wolfe_c2 = SolverOptions{}.wolfe_c2;
  double max_time = SolverOptions{}.max_time;
  bool no_second_order_check = false;
  std::string second_order_method = "auto";

  std::set<std::string> from_scene;  ///< the keys whose value the scene set
};

/// One setting under its name: `--name` on the command line, `name` in a scene.
struct Setting {
  std::string name;
  std::variant<std::string*, int*, double*, bool*, std::vector<std::string>*> value;
  std::string help;
  bool scene_relative = false;  ///< a file name, relative to the scene's folder in a scene
  bool* automatic = nullptr;    ///< an integer setting that also takes "auto", which sets this
};

/// Every setting of `settings` (the pointers point into it).
std::vector<Setting> solve_settings(SolveSettings& settings);

/// Reads the scene file `settings.scene` and takes from it every key for which
/// `on_command_line(name)` is false; file names in it are relative to its
/// folder. Checks the type of every key, even where the command line overrides it. Throws
/// InputError naming the scene file (and the key) for an unreadable or
/// malformed file, an unknown key, a value of the wrong type, an empty file
/// name or a missing file, or when start or end is given nowhere.
void read_scene(SolveSettings& settings, const std::function<bool(const std::string&)>& on_command_line);

/// The setting `name` as the user gave it, for messages: "--steps 0", or
/// "scene.toml: steps = 0" when the scene set it.
std::string describe_setting(SolveSettings& settings, const std::string& name);

}  // namespace shellnewton::cli
