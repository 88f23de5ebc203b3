#include "cli/scene.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <shellnewton/errors.h>
#include <sstream>
#include <toml++/toml.h>

namespace shellnewton::cli {
namespace {

namespace fs = std::filesystem;

/// The shortest of %.15g and %.17g that reads back as `value`.
std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.15g", value);
  if (std::strtod(text, nullptr) != value) std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

/// A value as the user wrote it: TOML syntax in a scene, shell syntax on the command line.
std::string value_text(const Setting& setting, bool in_scene) {
  if (setting.automatic && *setting.automatic) return in_scene ? "\"auto\"" : "auto";
  return std::visit(
      [in_scene](const auto* value) -> std::string {
        using T = std::decay_t<decltype(*value)>;
        if constexpr (std::is_same_v<T, std::string>)
          return in_scene || value->empty()
                     ? nlohmann::json(*value).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                     : *value;
        else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          if (in_scene) return nlohmann::json(*value).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
          std::string joined;
          for (const std::string& v : *value) joined += (joined.empty() ? "" : " ") + v;
          return joined;
        }
        else if constexpr (std::is_same_v<T, bool>)
          return *value ? "true" : "false";
        else if constexpr (std::is_same_v<T, double>)
          return number_text(*value);
        else
          return std::to_string(*value);
      },
      setting.value);
}

const char* type_name(toml::node_type type) {
  switch (type) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

// The value of `node` as T, or nullopt (with `expected` set) when it has another type.
std::optional<std::string> convert(const toml::node& node, const std::string*, std::string& expected) {
  expected = "a string";
  if (const auto* value = node.as_string()) return value->get();
  return std::nullopt;
}
std::optional<std::vector<std::string>> convert(const toml::node& node, const std::vector<std::string>*,
                                                std::string& expected) {
  expected = "an array of strings";
  const auto* array = node.as_array();
  if (!array) return std::nullopt;
  std::vector<std::string> values;
  for (const toml::node& element : *array) {
    const auto* value = element.as_string();
    if (!value) return std::nullopt;
    values.push_back(value->get());
  }
  return values;
}
std::optional<bool> convert(const toml::node& node, const bool*, std::string& expected) {
  expected = "a boolean (true or false)";
  if (const auto* value = node.as_boolean()) return value->get();
  return std::nullopt;
}
std::optional<double> convert(const toml::node& node, const double*, std::string& expected) {
  expected = "a number";
  if (const auto* value = node.as_floating_point()) return value->get();
  if (const auto* value = node.as_integer()) return static_cast<double>(value->get());
  return std::nullopt;
}
std::optional<int> convert(const toml::node& node, const int*, std::string& expected) {
  expected = "an integer";
  const auto* value = node.as_integer();
  if (!value) return std::nullopt;
  const std::int64_t v = value->get();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    expected = "an integer in the range of int";
    return std::nullopt;
  }
  return static_cast<int>(v);
}

std::string read_text(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": the scene file does not exist");
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": the scene file is not a regular file");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in || in.bad()) throw InputError(path + ": cannot read the scene file");
  return text.str();
}

}  // namespace

std::vector<Setting> solve_settings(SolveSettings& s) {
  return {
      {"start", &s.start, "start shell M_0 (PLY, OBJ or OFF)", true},
      {"end", &s.end, "end shell M_K, with the connectivity of the start", true},
      {"steps", &s.steps, "number of steps K >= 1 (K+1 shells), or auto: refine K until E settles (see steps-tol)",
       false, &s.auto_steps},
      {"eta", &s.material.eta, ""},
      {"eta-from", &s.eta_from,
       "stiff bending: first solve at eta-from, 10 eta-from, ... below eta, each from the one before (0: none)"},
      {"lambda", &s.material.lambda, ""},
      {"mu", &s.material.mu, ""},
      {"fixed", &s.fixed, "fixed vertices: zero-based indices, one a line (they keep the interpolation of start and end)",
       true},
      {"backend", &s.backend,
       "solver: newton, newton-cg, kinsol, ipopt, dfp, lbfgs (only those built are accepted); or one per level, "
       "coarsest first: lbfgs,lbfgs,newton-cg"},
      {"levels", &s.levels, "levels of the multilevel cascade, the input included (1: none), or auto", false,
       &s.auto_levels},
      {"gtol", &s.gtol, "stop when |grad E| over the free unknowns <= gtol; negative: the paper's 1e-4 sqrt(K n)"},
      {"max-iter", &s.max_iter, "iteration limit"},
      {"threads", &s.threads, "threads (0: OpenMP's default)"},
      {"out", &s.out, "output directory (created if missing; relative to the current directory, also in a scene)"},
      {"quiet", &s.quiet, "no progress and no summary on stderr (errors are still reported)"},
      {"start-scale", &s.start_scale, "uniform scaling of the start shell about the origin, > 0"},
      {"end-scale", &s.end_scale, "uniform scaling of the end shell about the origin, > 0"},
      {"kinsol-linear-solver", &s.kinsol_linear_solver,
       "kinsol: direct (sparse factorisation) or krylov (Newton-Krylov, preconditioned)"},
      {"kinsol-jacobian", &s.kinsol_jacobian,
       "kinsol: phased (projected Hessian far from the root, exact near it) or exact (Newton on grad E = 0, finds "
       "saddles too)"},
      {"ipopt-option", &s.ipopt_options, "ipopt: NAME=VALUE passed to Ipopt (repeatable; in a scene an array)"},
      {"memory", &s.memory, "dfp, lbfgs: correction pairs kept (0: the backend's default)"},
      {"precondition-every", &s.precondition_every,
       "dfp, lbfgs: H0 from the projected Hessian's shell blocks (newton-cg's preconditioner), rebuilt every N "
       "iterations (0: H0 = gamma I, the paper's)"},
      {"wolfe-c1", &s.wolfe_c1, "dfp, lbfgs: sufficient-decrease constant of the strong Wolfe line search"},
      {"wolfe-c2", &s.wolfe_c2, "dfp, lbfgs: curvature constant of the strong Wolfe line search (c1 < c2 < 1)"},
      {"reduction", &s.reduction, "cascade: node factor between consecutive levels, 0 < F < 1"},
      {"steps-tol", &s.steps_tol, "steps auto: stop refining K when E changes by less than this (relative)"},
      {"init", &s.init, "start from the path that solve wrote into this folder (same meshes; K, or K·2^m by refinement)",
       true},
      {"write-levels", &s.write_levels,
       "write every level of the cascade (level_<l>_start.ply, _end.ply, _fixed.txt, coarsest first) into this folder"},
      {"max-time", &s.max_time,
       "stop after the iteration that passes this many seconds of the whole run, every level and stage (0: no "
       "limit); exit status 2"},
      {"no-second-order-check", &s.no_second_order_check,
       "skip the check that the end point is a minimum (huge problems): the status is then stationary, not converged"},
      {"second-order-method", &s.second_order_method,
       "how the end point is checked: inertia (a Cholesky factor of the whole path's Hessian, exact), estimate "
       "(Lanczos preconditioned by the shell blocks: no factor of the whole path) or auto (inertia where its factor "
       "fits)"},
  };
}

void read_scene(SolveSettings& settings, const std::function<bool(const std::string&)>& on_command_line) {
  const std::string& scene = settings.scene;
  const std::string text = read_text(scene);
  toml::table table;
  try {
    table = toml::parse(text, scene);
  } catch (const toml::parse_error& e) {
    const auto& at = e.source().begin;
    throw InputError(scene + ": line " + std::to_string(at.line) + ", column " + std::to_string(at.column) +
                     ": " + std::string(e.description()));
  }

  const fs::path folder = fs::path(scene).parent_path();
  std::vector<Setting> known = solve_settings(settings);
  for (auto&& [key, node] : table) {
    const std::string name(key.str());
    const auto setting = std::find_if(known.begin(), known.end(), [&](const Setting& s) { return s.name == name; });
    if (setting == known.end()) {
      std::string names;
      for (const Setting& s : known) names += (names.empty() ? "" : ", ") + s.name;
      throw InputError(scene + ": unknown key '" + name + "' (known: " + names + ")");
    }
    if (setting->automatic && node.is_string()) {  // "auto" for an integer setting that takes it
      if (node.as_string()->get() != "auto")
        throw InputError(scene + ": key " + name + ": expected an integer or \"auto\", got a string (\"" +
                         node.as_string()->get() + "\")");
      if (!on_command_line(name)) {
        *setting->automatic = true;
        settings.from_scene.insert(name);
      }
      continue;
    }
    std::visit(
        [&, &node = node](auto* target) {
          std::string expected;
          auto value = convert(node, target, expected);
          if (!value)
            throw InputError(scene + ": key " + name + ": expected " + expected +
                             (setting->automatic ? " or \"auto\"" : "") + ", got " + type_name(node.type()));
          if (on_command_line(name)) return;
          if constexpr (std::is_same_v<std::decay_t<decltype(*target)>, std::string>) {
            if (setting->scene_relative) {
              if (value->empty()) throw InputError(scene + ": key " + name + ": the file name is empty");
              if (fs::path(*value).is_relative()) *value = (folder / *value).string();
              std::error_code ec;
              if (!fs::exists(*value, ec))
                throw InputError(scene + ": key " + name + ": file " + *value + " does not exist");
            }
          }
          *target = *value;
          settings.from_scene.insert(name);
        },
        setting->value);
  }
  for (const char* name : {"start", "end"})
    if (!settings.from_scene.count(name) && !on_command_line(name))
      throw InputError(scene + ": the key " + name + " is missing (the " + name + " shell, a file name)");
}

std::string describe_setting(SolveSettings& settings, const std::string& name) {
  for (const Setting& setting : solve_settings(settings)) {
    if (setting.name != name) continue;
    if (settings.from_scene.count(name)) return settings.scene + ": " + name + " = " + value_text(setting, true);
    return "--" + name + " " + value_text(setting, false);
  }
  throw InternalError("describe_setting: unknown setting " + name);
}

}  // namespace shellnewton::cli
