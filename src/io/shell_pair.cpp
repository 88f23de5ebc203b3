// The one-call entry of shellnewton.h: loading and checking a pair of shells,
// and solving or writing a path between them, with the library's own pieces.
#include <shellnewton/shellnewton.h>

#include <utility>

namespace shellnewton {

ShellPair load_shell_pair(const std::string& start_path, const std::string& end_path,
                          const std::string& fixed_path) {
  Mesh start = read_mesh(start_path);
  Mesh end = read_mesh(end_path);
  validate_shell(start, start_path);
  validate_shell(end, end_path);
  check_same_connectivity(start, start_path, end, end_path);

  ShellPair pair;
  pair.start_name = start_path;
  pair.end_name = end_path;
  pair.fixed_name = fixed_path;
  pair.topology = build_topology(start.faces, static_cast<int>(start.vertices.rows()), start_path);
  pair.start = std::move(start.vertices);
  pair.end = std::move(end.vertices);
  if (!fixed_path.empty()) pair.fixed_vertices = read_vertex_indices(fixed_path, pair.topology.num_vertices);
  return pair;
}

EnergyTerms ShellPair::energy_terms(const Material& material) const {
  material.validate();
  return deformation_energy(topology, material, start, end);
}

double ShellPair::energy(const Material& material) const { return energy_terms(material).total(material.eta); }

PathEnergy ShellPair::path_energy(int steps, const Material& material) const {
  return PathEnergy(topology, start, end, steps, material, fixed_vertices);
}

PathSolution solve_path(const ShellPair& pair, int steps, const Material& material, const SolverOptions& options) {
  PathSolution solution{pair.path_energy(steps, material), {}, {}};
  solution.unknowns = solution.problem.linear_interpolation();
  solution.summary = solve(solution.problem, options, solution.unknowns);
  return solution;
}

void write_path(const std::string& directory, const ShellPair& pair, const PathSolution& solution) {
  RunDescription run;
  run.start = pair.start_name;
  run.end = pair.end_name;
  run.fixed = pair.fixed_name;
  prepare_output_directory(directory);
  write_solve_output(directory, solution.problem, solution.summary, solution.unknowns, run);
}

}  // namespace shellnewton
