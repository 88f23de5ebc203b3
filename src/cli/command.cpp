#include "cli/command.h"

#include <cmath>
#include <cstdio>
#include <shellnewton/errors.h>

namespace shellnewton::cli {
namespace {

/// The first index whose value satisfies `bad`, or -1.
template <class Predicate>
int first_face(const Eigen::VectorXd& values, Predicate bad) {
  for (Eigen::Index f = 0; f < values.size(); ++f)
    if (bad(values[f])) return static_cast<int>(f);
  return -1;
}

}  // namespace

void add_material_options(CLI::App& app, Material& material) {
  app.add_option("--eta", material.eta, "bending weight (~ thickness squared), >= 0")->capture_default_str();
  app.add_option("--lambda", material.lambda, "Lame constant lambda of the membrane term, > 0")
      ->capture_default_str();
  app.add_option("--mu", material.mu, "Lame constant mu of the membrane term, > 0")->capture_default_str();
}

Shells read_shells(const std::vector<std::string>& paths) {
  Shells shells;
  std::vector<Mesh> meshes;
  for (const std::string& path : paths) {
    meshes.push_back(read_mesh(path));
    const Mesh& mesh = meshes.back();
    validate_shell(mesh, path);
    // Every file's own faces first, so that a broken file is named with its own defect.
    Topology topology = build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), path);
    if (meshes.size() == 1)
      shells.topology = std::move(topology);
    else
      check_same_connectivity(meshes.front(), paths.front(), mesh, path);
  }
  shells.names = paths;
  for (Mesh& mesh : meshes) shells.vertices.push_back(std::move(mesh.vertices));
  return shells;
}

EnergyTerms checked_energy(const Shells& shells, const Material& material, std::size_t undeformed,
                           std::size_t deformed) {
  const Vertices& a = shells.vertices.at(undeformed);
  const Vertices& b = shells.vertices.at(deformed);
  const EnergyTerms terms = deformation_energy(shells.topology, material, a, b);
  const std::string pair = "W[" + shells.names[undeformed] + ", " + shells.names[deformed] + "]";
  // The library promises no NaN for finite input, so a NaN is a bug, not bad input.
  if (std::isnan(terms.membrane) || std::isnan(terms.bending))
    throw InternalError(pair + " is NaN (membrane " + format_number(terms.membrane) + ", bending " +
                        format_number(terms.bending) + ")");
  if (std::isfinite(terms.membrane) && std::isfinite(terms.bending) && std::isfinite(terms.total(material.eta)))
    return terms;

  // +inf: the parameters, when W is finite with unit ones.
  if (std::isfinite(terms.membrane) && std::isfinite(terms.bending))
    throw InputError("eta = " + format_number(material.eta) + " is too large: eta W_bend overflows to +inf in " + pair);
  const EnergyTerms unit = deformation_energy(shells.topology, Material{}, a, b);
  if (std::isfinite(unit.membrane) && std::isfinite(unit.bending))
    throw InputError("lambda = " + format_number(material.lambda) + ", mu = " + format_number(material.mu) +
                     " are too large: the energy " + pair + " overflows to +inf (it is finite with lambda = mu = 1)");
  // Only now recompute with the per-face quantities, to name the triangle.
  const std::string infinite = ": the energy " + pair + " is +inf";
  FaceQuantities own;  // W[A, A] is infinite exactly where A itself degenerates
  deformation_energy(shells.topology, material, a, a, &own);
  if (const int f = first_face(own.w_mem, [](double w) { return !std::isfinite(w); }); f >= 0)
    throw InputError("undeformed shell " + shells.names[undeformed] + ": triangle " + std::to_string(f) +
                     " is degenerate in floating point" + infinite);
  FaceQuantities pairwise;
  deformation_energy(shells.topology, material, a, b, &pairwise);
  if (const int f = first_face(pairwise.det_a, [](double d) { return !(d > 0); }); f >= 0)
    throw InputError("deformed shell " + shells.names[deformed] + ": triangle " + std::to_string(f) +
                     " collapses (det A <= 0)" + infinite);
  const Eigen::VectorXd worst = pairwise.w_mem + pairwise.w_bend;
  if (const int f = first_face(worst, [](double w) { return !std::isfinite(w); }); f >= 0)
    throw InputError("deformed shell " + shells.names[deformed] + ": triangle " + std::to_string(f) +
                     " or a neighbour is degenerate in floating point" + infinite);
  throw InputError("deformed shell " + shells.names[deformed] + ": the energy " + pair +
                   " overflows to +inf (coordinates too large?)");
}

std::string format_number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", value);
  return buffer;
}

}  // namespace shellnewton::cli
