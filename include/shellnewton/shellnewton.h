#pragma once
/// @file
/// The short way in: load a validated pair of end shells (and the fixed
/// vertices) in one call, then evaluate W or solve for the discrete geodesic.
/// Everything here is built from the other public headers, which it includes.

#include <Eigen/Core>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>
#include <shellnewton/output.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

namespace shellnewton {

/// Two shells with one connectivity, both valid (validate_shell), and the
/// fixed vertices of a path between them.
struct ShellPair {
  std::string start_name, end_name, fixed_name;  ///< the files (fixed_name empty: none)
  Topology topology;                             ///< of both shells
  Vertices start, end;
  std::vector<int> fixed_vertices;  ///< sorted, unique, in range

  /// W[start, end] by terms (`material` is validated first).
  EnergyTerms energy_terms(const Material& material) const;
  /// W[start, end] = W_mem + η W_bend.
  double energy(const Material& material) const;
  /// The path energy of the K-step paths from start to end, with the fixed vertices.
  PathEnergy path_energy(int steps, const Material& material) const;
};

/// Reads `start_path` and `end_path` (PLY, OBJ or OFF) and, unless
/// `fixed_path` is empty, the fixed-vertex file (read_vertex_indices), and
/// checks them as `shellnewton solve` does: each shell valid, the same
/// connectivity, an edge-manifold, consistently oriented mesh, fixed indices
/// in range. Throws InputError naming the first bad file.
ShellPair load_shell_pair(const std::string& start_path, const std::string& end_path,
                          const std::string& fixed_path = "");

/// A solved path: its path energy (problem), the unknowns and the summary.
struct PathSolution {
  PathEnergy problem;
  Eigen::VectorXd unknowns;
  SolverSummary summary;

  std::vector<Vertices> shells() const { return problem.shells(unknowns); }  ///< M_0, …, M_K
};

/// Minimises the path energy of the `steps`-step path from pair.start to
/// pair.end from the linear interpolation, with solve() and `options`.
/// Throws as PathEnergy's constructor and solve() do.
PathSolution solve_path(const ShellPair& pair, int steps, const Material& material,
                        const SolverOptions& options = {});

/// Writes `solution` into `directory` (created if missing) as
/// `shellnewton solve` does (write_solve_output), naming the pair's files in the report.
void write_path(const std::string& directory, const ShellPair& pair, const PathSolution& solution);

}  // namespace shellnewton
