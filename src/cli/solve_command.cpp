#include "cli/solve_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <shellnewton/errors.h>
#include <shellnewton/output.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>

#include "cli/scene.h"

namespace shellnewton::cli {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string scientific(double value, int digits) {
  char text[40];
  std::snprintf(text, sizeof text, "%.*e", digits, value);
  return text;
}

std::string seconds_text(double seconds) {
  char text[40];
  std::snprintf(text, sizeof text, "%.2f", seconds);
  return text;
}

// SIGINT asks the solver to stop (through the progress callback), so that the
// best path so far is still written.
volatile std::sig_atomic_t interrupt_requested = 0;

void on_interrupt(int) { interrupt_requested = 1; }

/// Catches SIGINT for its lifetime, then restores the previous action. The
/// action resets itself when it fires, so a second Ctrl-C ends the process at
/// once. A SIGINT that is ignored (a background job) stays ignored.
class InterruptHandler {
 public:
  InterruptHandler() {
    interrupt_requested = 0;
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    if (sigaction(SIGINT, nullptr, &previous_) == 0 && previous_.sa_handler != SIG_IGN)
      installed_ = sigaction(SIGINT, &action, nullptr) == 0;
  }
  InterruptHandler(const InterruptHandler&) = delete;
  InterruptHandler& operator=(const InterruptHandler&) = delete;
  ~InterruptHandler() {
    if (installed_) sigaction(SIGINT, &previous_, nullptr);
  }

 private:
  struct sigaction previous_ {};
  bool installed_ = false;
};

bool given_on_command_line(const CLI::App& app, const std::string& name) {
  return app.get_option("--" + name)->count() > 0;
}

/// Prefix for a message about setting `name` that does not show its value
/// (the message names the parameter, or the file): the scene file, and with
/// `key` the key, when the scene set it.
std::string scene_prefix(const SolveSettings& settings, const std::string& name, bool key = false) {
  if (!settings.from_scene.count(name)) return "";
  return settings.scene + ": " + (key ? "key " + name + ": " : "");
}

/// Material::validate for each parameter on its own, so that the message can
/// say where the bad one came from.
void check_material(const SolveSettings& settings) {
  const std::pair<const char*, double Material::*> parameters[] = {
      {"lambda", &Material::lambda}, {"mu", &Material::mu}, {"eta", &Material::eta}};
  for (const auto& [name, member] : parameters) {
    Material one;  // the defaults are valid
    one.*member = settings.material.*member;
    try {
      one.validate();
    } catch (const InputError& e) {
      throw InputError(scene_prefix(settings, name) + e.what());
    }
  }
}

/// Every parameter, before any file is read.
SolverOptions checked_options(SolveSettings& settings) {
  auto require = [&](bool ok, const std::string& name, const std::string& rule) {
    if (!ok) throw InputError(describe_setting(settings, name) + ": " + rule);
  };
  if (settings.start.empty() || settings.end.empty())
    throw InputError(std::string("no ") + (settings.start.empty() ? "start" : "end") +
                     " shell: give --start A.ply --end B.ply or a scene file (see shellnewton solve --help)");
  require(settings.steps >= 1, "steps", "the number of steps K must be >= 1");
  check_material(settings);
  require(settings.levels >= 1, "levels", "must be >= 1 (1: no cascade)");
  require(settings.levels == 1, "levels", "the multilevel cascade is not available in this build");
  require(!std::isnan(settings.gtol), "gtol", "must be a number (negative: the paper's criterion)");
  require(settings.max_iter >= 0, "max-iter", "must be >= 0");
  require(settings.threads >= 0, "threads", "must be >= 1 (or 0 for OpenMP's default)");
  require(std::isfinite(settings.start_scale) && settings.start_scale > 0, "start-scale", "must be finite and > 0");
  require(std::isfinite(settings.end_scale) && settings.end_scale > 0, "end-scale", "must be finite and > 0");
  require(!settings.out.empty(), "out", "the output directory name is empty");

  SolverOptions options;
  try {
    options.backend = backend_from_string(settings.backend);
  } catch (const InputError& e) {
    require(false, "backend", e.what());
  }
  const std::string unavailable = options.validate();  // only the backend can fail here
  require(unavailable.empty(), "backend", unavailable);
  options.gradient_tolerance = settings.gtol;
  options.max_iterations = settings.max_iter;
  options.threads = settings.threads;
  try {
    options.kinsol_linear_solver = kinsol_linear_solver_from_string(settings.kinsol_linear_solver);
  } catch (const InputError& e) {
    require(false, "kinsol-linear-solver", e.what());
  }
  for (const std::string& option : settings.ipopt_options) {
    const auto equals = option.find('=');
    require(equals != std::string::npos && equals > 0 && equals + 1 < option.size(), "ipopt-option",
            "expected NAME=VALUE, got '" + option + "'");
    options.ipopt_options.emplace_back(option.substr(0, equals), option.substr(equals + 1));
  }
  if (options.backend == Backend::kIpopt && !settings.ipopt_options.empty()) {
    const std::string why = options.validate();  // Ipopt checks the names and values
    require(why.empty(), "ipopt-option", why);
  }
  require(settings.memory >= 0, "memory", "must be >= 1 (or 0 for the backend's default)");
  options.memory = settings.memory;
  options.wolfe_c1 = settings.wolfe_c1;
  options.wolfe_c2 = settings.wolfe_c2;
  require(settings.wolfe_c1 > 0 && settings.wolfe_c1 < settings.wolfe_c2, "wolfe-c1", "need 0 < wolfe-c1 < wolfe-c2");
  require(settings.wolfe_c2 < 1, "wolfe-c2", "need wolfe-c1 < wolfe-c2 < 1");
  require(std::isfinite(settings.max_time) && settings.max_time >= 0, "max-time",
          "must be a finite number of seconds >= 0 (0: no limit)");
  options.max_time = settings.max_time;
  options.second_order_check = !settings.no_second_order_check;
  if (const std::string why = options.validate(); !why.empty()) throw InputError(why);
  return options;
}

/// The setting (start or end) whose file a reading error is about, for the scene prefix.
std::string mesh_setting(const SolveSettings& settings, const std::string& message) {
  return message.rfind(settings.end + ":", 0) == 0 && message.rfind(settings.start + ":", 0) != 0 ? "end" : "start";
}

Shells read_end_shells(const SolveSettings& settings) {
  Shells shells;
  try {
    shells = read_shells({settings.start, settings.end});
  } catch (const InputError& e) {
    throw InputError(scene_prefix(settings, mesh_setting(settings, e.what()), true) + e.what());
  }
  const double scales[] = {settings.start_scale, settings.end_scale};
  for (std::size_t i = 0; i < 2; ++i) {
    if (scales[i] == 1.0) continue;
    shells.vertices[i] *= scales[i];
    shells.names[i] += " scaled by " + format_number(scales[i]);
    validate_shell(Mesh{shells.vertices[i], shells.topology.faces}, shells.names[i]);  // tiny scales can degenerate
  }
  return shells;
}

std::vector<int> read_fixed(const SolveSettings& settings, int num_vertices) {
  if (settings.fixed.empty()) return {};
  try {
    return read_vertex_indices(settings.fixed, num_vertices);
  } catch (const InputError& e) {
    throw InputError(scene_prefix(settings, "fixed", true) + e.what());
  }
}

/// The linear interpolation must have finite energy for the solver to start.
void check_start_path(const PathEnergy& energy, const Eigen::VectorXd& x, const Shells& shells) {
  std::vector<EnergyTerms> steps;
  if (std::isfinite(energy.energy(x, &steps))) return;
  if (energy.steps() == 1) checked_energy(shells, energy.material(), 0, 1);  // names the triangle
  const std::string path = "the start path (the linear interpolation of " + shells.names[0] + " and " +
                           shells.names[1] + " in " + std::to_string(energy.steps()) + " steps)";
  for (std::size_t k = 0; k < steps.size(); ++k)
    if (!std::isfinite(steps[k].total(energy.material().eta)))
      throw InputError(path + " has a collapsed triangle in shell " + std::to_string(k + 1) +
                       " (the energy of step " + std::to_string(k + 1) + " is +inf)");
  throw InputError(path + ": the path energy overflows to +inf (coordinates too large?)");
}

std::string progress_line(const IterationRecord& record) {
  char line[200];
  std::snprintf(line, sizeof line, "iteration %d: E = %.10e  |grad E| = %.3e  step %.3g  %.2f s\n", record.iteration,
                record.path_energy, record.gradient_norm, record.step_length, record.seconds);
  return line;
}

void print_summary(const SolveSettings& settings, const PathEnergy& energy, const SolverSummary& summary,
                   double wall_seconds) {
  const int steps = energy.steps();
  std::cerr << to_string(summary.status) << " after " << summary.iterations << " iteration"
            << (summary.iterations == 1 ? "" : "s") << " (" << summary.message << ")\n"
            << "E = " << scientific(summary.path_energy, 10) << ", |grad E| = " << scientific(summary.gradient_norm, 3)
            << ", " << seconds_text(wall_seconds) << " s; wrote " << shell_file_name(0, steps) << " ... "
            << shell_file_name(steps, steps) << " and report.json to " << settings.out << "\n";
}

/// A backend-specific setting given for a backend that does not use it is
/// probably a mistake, but harmless (a scene may keep options for several
/// backends): say so on stderr.
void note_unused_settings(const SolveSettings& settings, const CLI::App& app, Backend backend) {
  const std::pair<const char*, std::vector<Backend>> users[] = {
      {"kinsol-linear-solver", {Backend::kKinsol}},
      {"ipopt-option", {Backend::kIpopt}},
      {"memory", {Backend::kDfp, Backend::kLbfgs}},
      {"wolfe-c1", {Backend::kDfp, Backend::kLbfgs}},
      {"wolfe-c2", {Backend::kDfp, Backend::kLbfgs}},
  };
  for (const auto& [name, backends] : users) {
    const bool given = given_on_command_line(app, name) || settings.from_scene.count(name);
    if (given && std::find(backends.begin(), backends.end(), backend) == backends.end())
      std::cerr << "note: " << name << " is ignored by the " << to_string(backend) << " backend\n";
  }
}

int run_solve(SolveSettings& settings, const CLI::App& app) {
  const Clock::time_point started = Clock::now();
  if (!settings.scene.empty())
    read_scene(settings, [&app](const std::string& name) { return given_on_command_line(app, name); });
  SolverOptions options = checked_options(settings);
  if (!settings.quiet) note_unused_settings(settings, app, options.backend);
  Shells shells = read_end_shells(settings);
  const std::vector<int> fixed = read_fixed(settings, shells.topology.num_vertices);
  PathEnergy energy(shells.topology, shells.vertices[0], shells.vertices[1], settings.steps, settings.material, fixed);
  if (settings.threads > 0) energy.set_threads(settings.threads);
  Eigen::VectorXd x = energy.linear_interpolation();
  check_start_path(energy, x, shells);
  prepare_output_directory(settings.out);  // last: bad input leaves no directory behind

  if (!settings.quiet)
    std::cerr << "solving: " << energy.num_vertices() << " vertices, " << energy.topology().num_faces() << " faces, "
              << fixed.size() << " fixed, K = " << energy.steps() << ", " << energy.num_unknowns() << " unknowns, "
              << "backend " << to_string(options.backend) << "\n";
  const bool quiet = settings.quiet;
  options.progress = [quiet](const IterationRecord& record) {
    if (!quiet) std::cerr << progress_line(record);
    return interrupt_requested == 0;
  };

  // Until the output is written: a Ctrl-C while writing must not leave half of it.
  InterruptHandler interrupt;
  const SolverSummary summary = solve(energy, options, x);
  RunDescription run;
  run.start = settings.start;
  run.end = settings.end;
  run.scene = settings.scene;
  run.fixed = settings.fixed;
  run.start_scale = settings.start_scale;
  run.end_scale = settings.end_scale;
  run.wall_seconds = seconds_since(started);
  if ((summary.status == Status::kInterrupted || summary.status == Status::kTimeLimit) && !quiet)
    std::cerr << to_string(summary.status) << ": writing the path so far\n";
  write_solve_output(settings.out, energy, summary, x, run);
  if (!quiet) print_summary(settings, energy, summary, run.wall_seconds);
  // A stationary end point that was not checked met the tolerance, as asked.
  return summary.converged() || summary.status == Status::kStationary ? 0 : exit_solver_stopped;
}

template <class T>
void add_setting(CLI::App& app, const Setting& setting, T* value) {
  app.add_option("--" + setting.name, *value, setting.help)->capture_default_str();
}
void add_setting(CLI::App& app, const Setting& setting, bool* value) {
  app.add_flag("--" + setting.name, *value, setting.help);
}
void add_setting(CLI::App& app, const Setting& setting, std::vector<std::string>* values) {
  // One value per occurrence, so that the option does not swallow a scene file after it.
  app.add_option("--" + setting.name, *values, setting.help)->expected(1)->multi_option_policy(
      CLI::MultiOptionPolicy::TakeAll);
}

}  // namespace

Command add_solve_command(CLI::App& parent, int& exit_status) {
  auto settings = std::make_shared<SolveSettings>();
  CLI::App* app = parent.add_subcommand(
      "solve",
      "Discrete geodesic M_0, ..., M_K from --start to --end, or as a scene file says (the default subcommand)");
  app->add_option("scene", settings->scene,
                  "scene file (TOML): the keys are the option names without --; files relative to its folder");
  add_material_options(*app, settings->material);
  for (const Setting& setting : solve_settings(*settings))
    if (!app->get_option_no_throw("--" + setting.name))  // the material options are there already
      std::visit([&](auto* value) { add_setting(*app, setting, value); }, setting.value);
  app->footer(
      "Writes OUT/shell_000.ply ... OUT/shell_K.ply and OUT/report.json. Exit status: 0 converged (or stationary "
      "with --no-second-order-check), 1 bad input, "
      "2 stopped without meeting the tolerance (the path so far is written), 3 internal error.");
  return {app, [settings, app, &exit_status] { exit_status = run_solve(*settings, *app); }};
}

}  // namespace shellnewton::cli
