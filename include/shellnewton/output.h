#pragma once
/// @file
/// The output of a solve (README, "Output"): the K+1 shells of the path as binary PLY
/// files with the per-face quantities of the step that leads to each shell,
/// and a JSON report of the solve. The command line writes exactly this.

#include <limits>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <shellnewton/solver.h>
#include <string>
#include <vector>

namespace shellnewton {

/// File name of shell k of a path of `steps` steps: "shell_007.ply", the
/// index zero-padded to at least 3 digits, and to as many as `steps` has, so
/// that the names sort in path order.
std::string shell_file_name(int k, int steps);

/// The face properties w_mem, w_bend, det_a, tr_a (FaceQuantities) of every
/// shell of `shells`: those of the step W[shells k−1, shells k] for shell k,
/// zeros for shell 0.
/// @param[out] step_terms  optional: the terms of W[shells k−1, shells k], k = 1..K
std::vector<std::vector<FaceProperty>> path_face_properties(const Topology& topology, const Material& material,
                                                            const std::vector<Vertices>& shells,
                                                            std::vector<EnergyTerms>* step_terms = nullptr);

/// One level of a multilevel solve (one entry for a plain solve).
struct LevelSummary {
  int vertices = 0;
  int iterations = 0;
  double seconds = 0.0;
};

/// What the report says about a run beyond the problem and the solver summary.
struct RunDescription {
  std::string start, end;  ///< the end shells' files (empty: not from files)
  std::string scene;       ///< the scene file (empty: none)
  std::string fixed;       ///< the fixed-vertex file (empty: none)
  double start_scale = 1.0, end_scale = 1.0;  ///< scaling applied to the end shells after reading
  /// The whole run (reading, validation, solve); NaN: the solver's own total time.
  double wall_seconds = std::numeric_limits<double>::quiet_NaN();
  /// Empty: one level, taken from the summary.
  std::vector<LevelSummary> per_level;
};

/// The report (README, "Output") of the solve that ended with unknowns `x` as one JSON
/// object: the problem (backend, steps, vertices, faces, eta, lambda, mu,
/// fixed_vertices, levels), the summary (status, converged, message,
/// iterations, evaluation counts, path_energy, gradient_norm, tolerances,
/// timings, history), the step energies of the path, per_level, the files
/// and the version.
std::string solve_report(const PathEnergy& energy, const SolverSummary& summary, const Eigen::VectorXd& x,
                         const RunDescription& run = {});

/// Makes `directory` ready to receive the output: creates it (with its
/// parents) when missing, then creates and removes a file in it. Throws
/// InputError naming the directory when it is not a directory, cannot be
/// created, or cannot be written.
void prepare_output_directory(const std::string& directory);

/// Writes the path with unknowns `x` into `directory` (which must exist):
/// shell_file_name(k, K) for k = 0..K with path_face_properties, and
/// report.json (solve_report). All files are first written under temporary
/// names in `directory` and only then renamed, so a failure leaves the files
/// of an earlier run in place (and no temporaries). Shell files of an earlier
/// run that are not part of this path (shell_<digits>.ply with another name)
/// are removed once the new files are in place. Throws InputError when a file
/// cannot be written or renamed.
void write_solve_output(const std::string& directory, const PathEnergy& energy, const SolverSummary& summary,
                        const Eigen::VectorXd& x, const RunDescription& run = {});

}  // namespace shellnewton
