#include "cli/energy_commands.h"

#include <cmath>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <shellnewton/errors.h>

namespace shellnewton::cli {
namespace {

struct EnergyOptions {
  std::string undeformed;
  std::string deformed;
  Material material;
  bool json = false;
};

struct PathEnergyOptions {
  std::vector<std::string> files;
  Material material;
  bool json = false;
};

void add_json_flag(CLI::App& app, bool& json) {
  app.add_flag("--json", json, "print one JSON object instead of text");
}

nlohmann::json describe(const Material& material, const Shells& shells) {
  return {{"eta", material.eta},
          {"lambda", material.lambda},
          {"mu", material.mu},
          {"vertices", shells.topology.num_vertices},
          {"faces", shells.topology.num_faces()}};
}

void print_text(const std::string& name, double value) {
  std::cout << name << ": " << format_number(value) << '\n';
}

void print_json(const nlohmann::json& out) {
  // File names need not be UTF-8; replace bad bytes rather than throw.
  std::cout << out.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << '\n';
}

void run_energy(const EnergyOptions& options) {
  options.material.validate();
  const Shells shells = read_shells({options.undeformed, options.deformed});
  const EnergyTerms terms = checked_energy(shells, options.material, 0, 1);
  const double total = terms.total(options.material.eta);
  if (options.json) {
    nlohmann::json out = describe(options.material, shells);
    out["undeformed"] = options.undeformed;
    out["deformed"] = options.deformed;
    out["membrane"] = terms.membrane;
    out["bending"] = terms.bending;
    out["total"] = total;
    print_json(out);
  } else {
    print_text("membrane", terms.membrane);
    print_text("bending", terms.bending);
    print_text("eta", options.material.eta);
    print_text("total", total);
  }
}

void run_path_energy(const PathEnergyOptions& options) {
  if (options.files.size() < 2)
    throw InputError("path-energy needs at least 2 shells S0 ... SK, got only " + options.files.front());
  options.material.validate();
  const Shells shells = read_shells(options.files);
  const std::size_t steps = shells.vertices.size() - 1;

  std::vector<double> membrane, bending, totals;
  double sum = 0.0;
  for (std::size_t k = 1; k <= steps; ++k) {
    const EnergyTerms terms = checked_energy(shells, options.material, k - 1, k);
    membrane.push_back(terms.membrane);
    bending.push_back(terms.bending);
    totals.push_back(terms.total(options.material.eta));
    sum += totals.back();
  }
  const double path_energy = static_cast<double>(steps) * sum;
  if (!std::isfinite(path_energy))
    throw InputError("path-energy: the sum of the step energies overflows to +inf (coordinates too large?)");

  if (options.json) {
    nlohmann::json out = describe(options.material, shells);
    out["files"] = options.files;
    out["steps"] = steps;
    out["path_energy"] = path_energy;
    out["step_energies"] = totals;
    out["step_membrane"] = membrane;
    out["step_bending"] = bending;
    print_json(out);
  } else {
    std::cout << "steps: " << steps << '\n';
    for (std::size_t k = 0; k < steps; ++k) {
      const std::string step = "step " + std::to_string(k + 1) + " ";
      print_text(step + "membrane", membrane[k]);
      print_text(step + "bending", bending[k]);
      print_text(step + "total", totals[k]);
    }
    print_text("path_energy", path_energy);
  }
}

}  // namespace

Command add_energy_command(CLI::App& parent) {
  auto options = std::make_shared<EnergyOptions>();
  CLI::App* app = parent.add_subcommand(
      "energy", "Deformation energy W[A, B] = W_mem + eta W_bend of one pair of shells");
  app->add_option("--undeformed", options->undeformed, "undeformed shell A (PLY, OBJ or OFF)")->required();
  app->add_option("--deformed", options->deformed, "deformed shell B, with the connectivity of A")->required();
  add_material_options(*app, options->material);
  add_json_flag(*app, options->json);
  return {app, [options] { run_energy(*options); }};
}

Command add_path_energy_command(CLI::App& parent) {
  auto options = std::make_shared<PathEnergyOptions>();
  CLI::App* app = parent.add_subcommand(
      "path-energy", "Path energy K sum_k W[S_(k-1), S_k] of the discrete path S0, ..., SK");
  app->add_option("shells", options->files, "the K+1 shells of the path, same connectivity (at least 2)")
      ->required();
  add_material_options(*app, options->material);
  add_json_flag(*app, options->json);
  return {app, [options] { run_path_energy(*options); }};
}

}  // namespace shellnewton::cli
