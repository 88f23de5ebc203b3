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

/// One solve of the continuation in η (CascadeOptions::eta_from).
struct ContinuationStage {
  double eta = 0.0;
  Status status = Status::kError;
  int iterations = 0;
  double path_energy = std::numeric_limits<double>::quiet_NaN();  ///< at this η
  double gradient_norm = std::numeric_limits<double>::quiet_NaN();
  double seconds = 0.0;
};

/// One level of a multilevel solve (one entry for a plain solve).
struct LevelSummary {
  int vertices = 0;
  int iterations = 0;     ///< of the level's solves of the whole path (a level may solve several K)
  double seconds = 0.0;   ///< the level's wall time: prolongation, temporal refinement, solves
  int faces = 0;
  int steps = 0;          ///< K of the level's last solve
  Backend backend = Backend::kNewton;
  Status status = Status::kError;  ///< of the level's last solve
  double path_energy = std::numeric_limits<double>::quiet_NaN();    ///< after the level's last solve
  double gradient_norm = std::numeric_limits<double>::quiet_NaN();  ///< after the level's last solve
  double gradient_tolerance = std::numeric_limits<double>::quiet_NaN();  ///< of the level's last solve
  /// Where the level's first solve started: "linear_interpolation",
  /// "prolongation", "initial_path"; with ", temporal refinement" when K grew.
  std::string start;
  int refinement_iterations = 0;  ///< of the temporal refinement's two-step problems, summed
  double refinement_seconds = 0.0;
  /// The solves at smaller η that started the level's first solve (continuation in η), in order.
  std::vector<ContinuationStage> eta_continuation;
};

struct StepsRefinement;  // cascade.h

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
  /// `--steps auto`: the energies per K and their extrapolation (null: K was given).
  const StepsRefinement* steps_auto = nullptr;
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
/// report.json (solve_report), and the same shells as a ParaView time series:
/// shell_<k>.vtp (VTK XML PolyData, the face properties as cell data) listed
/// in path.pvd with the times k/K. All files are first written under temporary
/// names in `directory`; then the files they replace, and the shell files of
/// an earlier run that are not part of this path (shell_<digits>.ply or .vtp
/// with another name), are moved aside, the new files renamed into place (the
/// report last) and the old ones removed. A failure at any point, a failing
/// rename included, restores the earlier run's files (and leaves no
/// temporaries). Throws InputError when a file cannot be written or renamed,
/// or an earlier file moved aside cannot be removed.
void write_solve_output(const std::string& directory, const PathEnergy& energy, const SolverSummary& summary,
                        const Eigen::VectorXd& x, const RunDescription& run = {});

}  // namespace shellnewton
