#include "cli/solve_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <sstream>
#include <shellnewton/errors.h>
#include <shellnewton/output.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>

#include "cli/cascade_settings.h"
#include "cli/guarded_solve.h"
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

// SIGINT (Ctrl-C) and SIGTERM (what batch schedulers send before they kill
// a job) ask the solver to stop (through the progress callback), so that the
// best path so far is still written. Holds the signal's number, 0 for none.
volatile std::sig_atomic_t interrupt_requested = 0;

void on_interrupt(int signal) { interrupt_requested = signal; }

/// Catches SIGINT and SIGTERM for its lifetime, then restores the previous
/// actions. Each action resets itself when it fires, so a second signal of
/// the same kind ends the process at once. A signal that is ignored (SIGINT
/// in a background job) stays ignored.
class InterruptHandler {
 public:
  InterruptHandler() {
    interrupt_requested = 0;
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    for (Caught& caught : caught_)
      if (sigaction(caught.signal, nullptr, &caught.previous) == 0 && caught.previous.sa_handler != SIG_IGN)
        caught.installed = sigaction(caught.signal, &action, nullptr) == 0;
  }
  InterruptHandler(const InterruptHandler&) = delete;
  InterruptHandler& operator=(const InterruptHandler&) = delete;
  ~InterruptHandler() {
    for (Caught& caught : caught_)
      if (caught.installed) sigaction(caught.signal, &caught.previous, nullptr);
  }

 private:
  struct Caught {
    int signal;
    struct sigaction previous {};
    bool installed = false;
  };
  Caught caught_[2] = {{SIGINT}, {SIGTERM}};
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

/// The backends of `list` ("newton" or "lbfgs,lbfgs,newton-cg": one per level, coarsest first).
std::vector<Backend> backend_list(const std::string& list) {
  std::vector<Backend> backends;
  std::size_t begin = 0;
  for (std::size_t comma; (comma = list.find(',', begin)) != std::string::npos; begin = comma + 1)
    backends.push_back(backend_from_string(list.substr(begin, comma - begin)));
  backends.push_back(backend_from_string(list.substr(begin)));
  return backends;
}

bool uses(const std::vector<Backend>& backends, Backend backend) {
  return std::find(backends.begin(), backends.end(), backend) != backends.end();
}

/// Every parameter, before any file is read.
SolverOptions checked_options(SolveSettings& settings) {
  auto require = [&](bool ok, const std::string& name, const std::string& rule) {
    if (!ok) throw InputError(describe_setting(settings, name) + ": " + rule);
  };
  if (settings.start.empty() || settings.end.empty())
    throw InputError(std::string("no ") + (settings.start.empty() ? "start" : "end") +
                     " shell: give --start A.ply --end B.ply or a scene file (see shellnewton solve --help)");
  require(settings.auto_steps || settings.steps >= 1, "steps", "the number of steps K must be >= 1 (or auto)");
  check_material(settings);
  require(settings.auto_levels || settings.levels >= 1, "levels", "must be >= 1 (1: no cascade) or auto");
  require(settings.reduction > 0 && settings.reduction < 1, "reduction", "the node factor F must be in (0, 1)");
  require(std::isfinite(settings.steps_tol) && settings.steps_tol > 0, "steps-tol", "must be finite and > 0");
  require(settings.eta_from == 0 || (settings.eta_from > 0 && settings.eta_from < settings.material.eta), "eta-from",
          "must be > 0 and below eta (0: no continuation in eta)");
  require(!std::isnan(settings.gtol), "gtol", "must be a number (negative: the paper's criterion)");
  require(std::isfinite(settings.gtol), "gtol", "must be finite (negative: the paper's criterion)");
  require(settings.max_iter >= 0, "max-iter", "must be >= 0");
  require(settings.threads >= 0, "threads", "must be >= 1 (or 0 for OpenMP's default)");
  require(settings.threads <= SolverOptions::kMaxThreads, "threads",
          "must be at most " + std::to_string(SolverOptions::kMaxThreads));
  require(std::isfinite(settings.start_scale) && settings.start_scale > 0, "start-scale", "must be finite and > 0");
  require(std::isfinite(settings.end_scale) && settings.end_scale > 0, "end-scale", "must be finite and > 0");
  require(!settings.out.empty(), "out", "the output directory name is empty");

  SolverOptions options;
  std::vector<Backend> backends;
  try {
    backends = backend_list(settings.backend);
  } catch (const InputError& e) {
    require(false, "backend", e.what());
  }
  for (const Backend backend : backends) {
    options.backend = backend;
    const std::string unavailable = options.validate();  // only the backend can fail here
    require(unavailable.empty(), "backend", unavailable);
  }
  require(settings.auto_levels || backends.size() == 1 || static_cast<int>(backends.size()) == settings.levels,
          "backend",
          std::to_string(backends.size()) + " backends for " + std::to_string(settings.levels) +
              " levels: give one, or one per level (coarsest first)");
  options.gradient_tolerance = settings.gtol;
  options.max_iterations = settings.max_iter;
  options.threads = settings.threads;
  try {
    options.kinsol_linear_solver = kinsol_linear_solver_from_string(settings.kinsol_linear_solver);
  } catch (const InputError& e) {
    require(false, "kinsol-linear-solver", e.what());
  }
  try {
    options.kinsol_jacobian = kinsol_jacobian_from_string(settings.kinsol_jacobian);
  } catch (const InputError& e) {
    require(false, "kinsol-jacobian", e.what());
  }
  for (const std::string& option : settings.ipopt_options) {
    const auto equals = option.find('=');
    require(equals != std::string::npos && equals > 0 && equals + 1 < option.size(), "ipopt-option",
            "expected NAME=VALUE, got '" + option + "'");
    options.ipopt_options.emplace_back(option.substr(0, equals), option.substr(equals + 1));
  }
  if (uses(backends, Backend::kIpopt) && !settings.ipopt_options.empty()) {
    options.backend = Backend::kIpopt;
    const std::string why = options.validate();  // Ipopt checks the names and values
    require(why.empty(), "ipopt-option", why);
  }
  options.backend = backends.back();
  require(settings.memory >= 0, "memory", "must be >= 1 (or 0 for the backend's default)");
  options.memory = settings.memory;
  require(settings.precondition_every >= 0, "precondition-every", "must be >= 0 (0: no preconditioner)");
  options.precondition_every = settings.precondition_every;
  options.wolfe_c1 = settings.wolfe_c1;
  options.wolfe_c2 = settings.wolfe_c2;
  require(settings.wolfe_c1 > 0 && settings.wolfe_c1 < settings.wolfe_c2, "wolfe-c1", "need 0 < wolfe-c1 < wolfe-c2");
  require(settings.wolfe_c2 < 1, "wolfe-c2", "need wolfe-c1 < wolfe-c2 < 1");
  require(std::isfinite(settings.max_time) && settings.max_time >= 0, "max-time",
          "must be a finite number of seconds >= 0 (0: no limit)");
  options.max_time = settings.max_time;
  options.second_order_check = !settings.no_second_order_check;
  try {
    options.second_order_method = second_order_method_from_string(settings.second_order_method);
  } catch (const InputError& e) {
    require(false, "second-order-method", e.what());
  }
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

/// The K + 1 shells' coordinates must be indexable by int (Eigen's sparse
/// matrices of the path use int indices).
void check_path_size(SolveSettings& settings, int num_vertices) {
  const long long coordinates = 3LL * num_vertices * (static_cast<long long>(settings.steps) + 1);
  if (coordinates > std::numeric_limits<int>::max())
    throw InputError(describe_setting(settings, "steps") + ": " + std::to_string(settings.steps + 1LL) + " shells of " +
                     std::to_string(num_vertices) + " vertices are too many (" + std::to_string(coordinates) +
                     " coordinates; at most " + std::to_string(std::numeric_limits<int>::max()) + ")");
}

std::string describe_material(const Material& material) {
  return "lambda = " + format_number(material.lambda) + ", mu = " + format_number(material.mu) +
         ", eta = " + format_number(material.eta);
}

/// The start path (the linear interpolation, or the path of --init) must
/// have finite energy for the solver to start.
void check_start_path(const PathEnergy& energy, const Eigen::VectorXd& x, const Shells& shells,
                      const std::string& init = "") {
  std::vector<EnergyTerms> steps;
  if (std::isfinite(energy.energy(x, &steps))) return;
  if (energy.steps() == 1) checked_energy(shells, energy.material(), 0, 1);  // names the triangle
  const std::string path = !init.empty() ? "the start path (" + init + ")"
                                         : "the start path (the linear interpolation of " + shells.names[0] +
                                               " and " + shells.names[1] + " in " + std::to_string(energy.steps()) +
                                               " steps)";
  const PathEnergy unit(energy.topology(), shells.vertices[0], shells.vertices[1], energy.steps(), Material{},
                        energy.fixed_vertices());
  if (std::isfinite(unit.energy(x)))
    throw InputError(describe_material(energy.material()) + ": the energy of " + path +
                     " overflows to +inf (it is finite with lambda = mu = 1, eta = 1e-3): the parameters are too large");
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
void note_unused_settings(const SolveSettings& settings, const CLI::App& app, const std::vector<Backend>& used) {
  const std::pair<const char*, std::vector<Backend>> users[] = {
      {"kinsol-linear-solver", {Backend::kKinsol}},
      {"kinsol-jacobian", {Backend::kKinsol}},
      {"ipopt-option", {Backend::kIpopt}},
      {"memory", {Backend::kDfp, Backend::kLbfgs}},
      {"precondition-every", {Backend::kDfp, Backend::kLbfgs}},
      {"wolfe-c1", {Backend::kDfp, Backend::kLbfgs}},
      {"wolfe-c2", {Backend::kDfp, Backend::kLbfgs}},
  };
  for (const auto& [name, backends] : users) {
    const bool given = given_on_command_line(app, name) || settings.from_scene.count(name);
    if (given && std::none_of(used.begin(), used.end(), [&](Backend b) { return uses(backends, b); }))
      std::cerr << "note: " << name << " is ignored by the " << settings.backend << " backend"
                << (used.size() > 1 ? "s" : "") << "\n";
  }
}

int run_solve(SolveSettings& settings, const CLI::App& app) {
  const Clock::time_point started = Clock::now();
  if (!settings.scene.empty())
    read_scene(settings, [&app](const std::string& name) { return given_on_command_line(app, name); });
  SolverOptions options = checked_options(settings);
  const std::vector<Backend> backends = backend_list(settings.backend);
  if (!settings.quiet) note_unused_settings(settings, app, backends);
  Shells shells = read_end_shells(settings);
  const std::vector<int> fixed = read_fixed(settings, shells.topology.num_vertices);
  check_path_size(settings, shells.topology.num_vertices);
  const std::optional<std::vector<Vertices>> initial = read_initial_path(settings, shells);
  std::string levels_note;
  Hierarchy hierarchy = build_hierarchy(settings, shells, fixed, backends.back(), levels_note);
  const int level_count = hierarchy.num_levels();
  CascadeOptions cascade = cascade_options(settings, options, backends, level_count, initial);
  std::ostringstream solving_line;
  try {
    const int steps = initial ? static_cast<int>(initial->size()) - 1 : cascade.steps;
    const PathEnergy energy(shells.topology, shells.vertices[0], shells.vertices[1], steps, settings.material,
                            fixed);
    check_start_path(energy, initial ? energy.unknowns(*initial) : energy.linear_interpolation(), shells,
                     initial ? "--init " + settings.init : "");
    solving_line << "solving: " << energy.num_vertices() << " vertices, " << energy.topology().num_faces()
                 << " faces, " << fixed.size() << " fixed, K = " << (settings.auto_steps ? "auto" : std::to_string(steps))
                 << ", " << energy.num_unknowns() << " unknowns, backend " << settings.backend
                 << (level_count > 1 ? ", " + std::to_string(level_count) + " levels" : "")
                 << (initial ? ", from " + settings.init : "") << "\n";
  } catch (const std::bad_alloc&) {
    throw InputError(describe_setting(settings, "steps") + ": the path of " + std::to_string(settings.steps + 1) +
                     " shells of " + std::to_string(shells.topology.num_vertices) + " vertices does not fit in memory");
  }
  try {
    if (!settings.write_levels.empty()) prepare_output_directory(settings.write_levels);
    prepare_output_directory(settings.out);  // last: bad input leaves no directory behind
  } catch (const InputError& e) {
    throw InputError(scene_prefix(settings, settings.write_levels.empty() ? "out" : "write-levels", true) + e.what());
  }
  if (!settings.write_levels.empty()) write_levels(hierarchy, settings.write_levels);
  if (!settings.quiet) std::cerr << solving_line.str() << levels_note;
  const CascadeLevels levels = cascade_levels(std::move(hierarchy));

  const bool quiet = settings.quiet, staged = is_cascade(cascade, level_count, initial);
  auto solving = std::make_shared<bool>(true);  // iteration lines for the solves, not for the two-step problems
  cascade.base.progress = [quiet, solving](const IterationRecord& record) {
    if (!quiet && *solving) std::cerr << progress_line(record);
    return interrupt_requested == 0;
  };
  cascade.on_stage = [quiet, staged, solving](const CascadeStage& stage) {
    *solving = stage.kind != CascadeStage::Kind::kRefineInTime;
    if (!quiet && staged) std::cerr << stage_line(stage);
  };

  // Until the output is written: a Ctrl-C while writing must not leave half of it.
  InterruptHandler interrupt;
  // An internal error or an allocation failure in a level's solve still
  // leaves the best valid path held, which is written before exit status 3.
  std::string failure;
  cascade.level_solver = [&failure](PathEnergy& level, const SolverOptions& level_options, Eigen::VectorXd& y) {
    GuardedSolve solved = guarded_solve(level, level_options, y);
    if (failure.empty()) failure = solved.failure;
    return solved.summary;
  };
  const CascadeResult result = solve_cascade(levels, settings.material, cascade, initial ? &*initial : nullptr);
  const PathEnergy energy(shells.topology, shells.vertices[0], shells.vertices[1], result.steps, settings.material,
                          fixed);
  const Eigen::VectorXd x = energy.unknowns(result.shells);
  SolverSummary summary = result.summary;
  if (summary.status == Status::kInterrupted && interrupt_requested != 0)
    summary.message += interrupt_requested == SIGTERM ? " (SIGTERM)" : " (SIGINT)";
  RunDescription run;
  run.start = settings.start;
  run.end = settings.end;
  run.scene = settings.scene;
  run.fixed = settings.fixed;
  run.start_scale = settings.start_scale;
  run.end_scale = settings.end_scale;
  run.per_level = result.per_level;
  if (result.steps_auto) run.steps_auto = &*result.steps_auto;
  run.wall_seconds = seconds_since(started);
  if ((summary.status == Status::kInterrupted || summary.status == Status::kTimeLimit) && !quiet)
    std::cerr << to_string(summary.status) << ": writing the path so far\n";
  write_solve_output(settings.out, energy, summary, x, run);
  if (!failure.empty())  // exit status 3, after the path is safe
    throw InternalError(failure + "; the best valid path held is written to " + settings.out);
  if (!quiet && staged) std::cerr << cascade_lines(result);
  if (!quiet) print_summary(settings, energy, summary, run.wall_seconds);
  // A stationary end point that was not checked met the tolerance, as asked.
  return summary.converged() || summary.status == Status::kStationary ? 0 : exit_solver_stopped;
}

template <class T>
void add_setting(CLI::App& app, const Setting& setting, T* value) {
  app.add_option("--" + setting.name, *value, setting.help)->capture_default_str();
}
void add_setting(CLI::App& app, const Setting& setting, int* value) {
  if (!setting.automatic) {
    app.add_option("--" + setting.name, *value, setting.help)->capture_default_str();
    return;
  }
  const std::string flag = "--" + setting.name;
  bool* automatic = setting.automatic;
  app.add_option_function<std::string>(
         flag,
         [value, automatic, flag](const std::string& text) {
           *automatic = text == "auto";
           if (*automatic) return;
           std::size_t used = 0;
           try {
             *value = std::stoi(text, &used);
           } catch (const std::exception&) {
             used = 0;
           }
           if (used == 0 || used != text.size())
             throw CLI::ValidationError(flag, "expected an integer or auto, got '" + text + "'");
         },
         setting.help)
      ->default_str(std::to_string(*value))
      ->type_name("INT|auto");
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
      "Writes OUT/shell_000.ply ... OUT/shell_K.ply, the same shells as a ParaView series (OUT/path.pvd, "
      "OUT/shell_*.vtp) and OUT/report.json. Exit status: 0 converged (or stationary with --no-second-order-check), "
      "1 bad input, "
      "2 stopped without meeting the tolerance (the path so far is written), 3 internal error.");
  return {app, [settings, app, &exit_status] { exit_status = run_solve(*settings, *app); }};
}

}  // namespace shellnewton::cli
