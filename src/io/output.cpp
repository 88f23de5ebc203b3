#include <shellnewton/output.h>

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <shellnewton/cascade.h>
#include <shellnewton/config.h>
#include <shellnewton/errors.h>
#include <system_error>

#include "io/vtk_series.h"

namespace shellnewton {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;  // keeps the report in the order written here

constexpr const char* kReportName = "report.json";

[[noreturn]] void fail(const std::string& path, const std::string& reason) { throw InputError(path + ": " + reason); }

/// A file name as JSON: null when there is none.
Json file_or_null(const std::string& path) { return path.empty() ? Json(nullptr) : Json(path); }

/// Temporary names carry the process id, so two runs into one folder do not
/// write each other's temporaries.
std::string temporary_suffix() { return "." + std::to_string(::getpid()) + ".partial"; }

/// shell_<digits><suffix>, the name pattern of shell_file_name() (".ply") and vtk::shell_vtp_name() (".vtp").
bool is_shell_file_name(const std::string& name, const std::string& suffix) {
  const std::string prefix = "shell_";
  if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
    return false;
  return std::all_of(name.begin() + static_cast<std::ptrdiff_t>(prefix.size()),
                     name.end() - static_cast<std::ptrdiff_t>(suffix.size()),
                     [](unsigned char c) { return std::isdigit(c) != 0; });
}

/// The one level of a solve without a cascade.
LevelSummary plain_level(const PathEnergy& energy, const SolverSummary& summary) {
  LevelSummary level;
  level.vertices = energy.num_vertices();
  level.faces = energy.topology().num_faces();
  level.steps = energy.steps();
  level.backend = summary.backend;
  level.status = summary.status;
  level.iterations = summary.iterations;
  level.seconds = summary.timings.total;
  level.path_energy = summary.path_energy;
  level.gradient_norm = summary.gradient_norm;
  level.gradient_tolerance = summary.gradient_tolerance;
  level.start = "linear_interpolation";
  return level;
}

Json level_json(const LevelSummary& level) {
  Json continuation = Json::array();
  for (const ContinuationStage& stage : level.eta_continuation)
    continuation.push_back({{"eta", stage.eta},
                            {"status", to_string(stage.status)},
                            {"iterations", stage.iterations},
                            {"path_energy", stage.path_energy},
                            {"gradient_norm", stage.gradient_norm},
                            {"seconds", stage.seconds}});
  return {{"vertices", level.vertices},
          {"faces", level.faces},
          {"steps", level.steps},
          {"backend", to_string(level.backend)},
          {"status", to_string(level.status)},
          {"iterations", level.iterations},
          {"seconds", level.seconds},
          {"path_energy", level.path_energy},
          {"gradient_norm", level.gradient_norm},
          {"gradient_tolerance", level.gradient_tolerance},
          {"start", level.start},
          {"refinement_iterations", level.refinement_iterations},
          {"refinement_seconds", level.refinement_seconds},
          {"eta_continuation", continuation}};
}

Json steps_auto_json(const StepsRefinement& refinement) {
  Json samples = Json::array();
  for (const StepsSample& sample : refinement.samples)
    samples.push_back({{"steps", sample.steps},
                       {"path_energy", sample.path_energy},
                       {"iterations", sample.iterations},
                       {"seconds", sample.seconds},
                       {"status", to_string(sample.status)}});
  const StepsExtrapolation& fit = refinement.extrapolation;
  Json extrapolation = nullptr;
  if (fit.valid)
    extrapolation = {{"path_energy", fit.path_energy},
                     {"error", fit.error},
                     {"order", fit.order},
                     {"coefficient", fit.coefficient}};
  return {{"tolerance", refinement.tolerance},
          {"converged", refinement.converged},
          {"samples", samples},
          {"extrapolation", extrapolation},
          {"extrapolation_message", fit.valid ? Json(nullptr) : Json(fit.message)}};
}

Json report_json(const PathEnergy& energy, const SolverSummary& summary, const std::vector<EnergyTerms>& step_terms,
                 const RunDescription& run) {
  const Material& material = energy.material();
  const int steps = energy.steps();
  std::vector<double> totals, membrane, bending;
  for (const EnergyTerms& terms : step_terms) {
    totals.push_back(terms.total(material.eta));
    membrane.push_back(terms.membrane);
    bending.push_back(terms.bending);
  }
  std::vector<std::string> shells;
  for (int k = 0; k <= steps; ++k) shells.push_back(shell_file_name(k, steps));

  Json per_level = Json::array();
  for (const LevelSummary& level : run.per_level.empty() ? std::vector<LevelSummary>{plain_level(energy, summary)}
                                                         : run.per_level)
    per_level.push_back(level_json(level));

  Json history = Json::array();
  for (const IterationRecord& record : summary.history)
    history.push_back({{"iteration", record.iteration},
                       {"path_energy", record.path_energy},
                       {"gradient_norm", record.gradient_norm},
                       {"step_length", record.step_length},
                       {"regularization", record.regularization},
                       {"energy_evaluations", record.energy_evaluations},
                       {"gradient_evaluations", record.gradient_evaluations},
                       {"seconds", record.seconds},
                       {"saddle_escape", record.saddle_escape}});

  Json report;
  report["version"] = SHELLNEWTON_VERSION;
  report["scene"] = file_or_null(run.scene);
  report["start"] = file_or_null(run.start);
  report["end"] = file_or_null(run.end);
  report["fixed"] = file_or_null(run.fixed);
  report["start_scale"] = run.start_scale;
  report["end_scale"] = run.end_scale;
  report["backend"] = to_string(summary.backend);
  report["steps"] = steps;
  report["vertices"] = energy.num_vertices();
  report["faces"] = energy.topology().num_faces();
  report["eta"] = material.eta;
  report["lambda"] = material.lambda;
  report["mu"] = material.mu;
  report["fixed_vertices"] = energy.fixed_vertices().size();
  report["unknowns"] = energy.num_unknowns();
  report["levels"] = std::max<std::size_t>(1, run.per_level.size());
  report["status"] = to_string(summary.status);
  report["converged"] = summary.converged();
  report["message"] = summary.message;
  report["iterations"] = summary.iterations;
  report["energy_evaluations"] = summary.energy_evaluations;
  report["gradient_evaluations"] = summary.gradient_evaluations;
  report["hessian_evaluations"] = summary.hessian_evaluations;
  report["linear_solves"] = summary.linear_solves;
  report["factorizations"] = summary.factorizations;
  report["krylov_iterations"] = summary.krylov_iterations;
  report["inertia_corrections"] = summary.inertia_corrections;
  report["skipped_updates"] = summary.skipped_updates;
  report["barrier_steps"] = summary.barrier_steps;
  report["path_energy"] = summary.path_energy;
  report["gradient_norm"] = summary.gradient_norm;
  report["initial_gradient_norm"] = summary.initial_gradient_norm;
  report["gradient_tolerance"] = summary.gradient_tolerance;
  report["paper_gradient_tolerance"] = paper_gradient_tolerance(energy);
  report["paper_criterion_met"] = summary.paper_criterion_met;
  report["second_order_checked"] = summary.second_order_checked;
  report["second_order_method"] =
      summary.second_order_checked ? Json(summary.second_order_estimated ? "estimate" : "inertia") : Json();
  report["negative_eigenvalues"] = summary.negative_eigenvalues;
  report["lowest_eigenvalue"] = std::isnan(summary.lowest_eigenvalue) ? Json() : Json(summary.lowest_eigenvalue);
  report["rigid_modes"] = summary.rigid_modes;
  report["saddle_escapes"] = summary.saddle_escapes;
  report["wall_seconds"] = std::isnan(run.wall_seconds) ? summary.timings.total : run.wall_seconds;
  report["timings"] = {{"assembly", summary.timings.assembly},
                       {"factorization", summary.timings.factorization},
                       {"line_search", summary.timings.line_search},
                       {"total", summary.timings.total},
                       {"second_order_check", summary.timings.second_order_check}};
  report["step_energies"] = totals;
  report["step_membrane"] = membrane;
  report["step_bending"] = bending;
  report["shells"] = shells;
  report["per_level"] = per_level;
  report["steps_auto"] = run.steps_auto ? steps_auto_json(*run.steps_auto) : Json(nullptr);
  report["history"] = history;
  return report;
}

std::string dump(const Json& report) {
  // File names need not be UTF-8; replace bad bytes rather than throw.
  return report.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  if (!file) fail(path.string(), "cannot open the file for writing: " + std::generic_category().message(errno));
  file.write(text.data(), static_cast<std::streamsize>(text.size()));
  file.close();
  if (!file) fail(path.string(), "error while writing the file");
}

/// Replaces files of one folder all together. New files are written under
/// temporary names (add); commit() moves the files they replace and the stale
/// ones aside under backup names (report.json first), renames the new files
/// into place (report.json last), and only then removes the backups. When a
/// rename fails, what was done is undone, so the folder holds either every
/// earlier file or every new one, and a report.json always belongs to the
/// shells beside it. Temporaries that were not committed are removed.
class FileSwap {
 public:
  FileSwap() = default;
  FileSwap(const FileSwap&) = delete;
  FileSwap& operator=(const FileSwap&) = delete;
  ~FileSwap() {
    std::error_code ignored;  // cleaning up after a failure that is being reported
    for (const auto& file : files_) fs::remove(file.first, ignored);
  }
  /// The temporary name for `target`, registered for removal before anything is written to it.
  fs::path add(const fs::path& target) {
    files_.emplace_back(sibling(target, temporary_suffix()), target);
    return files_.back().first;
  }
  /// `path` is to be gone after commit().
  void remove_on_commit(const fs::path& path) { stale_.push_back(path); }

  void commit() {
    std::vector<fs::path> aside;  // the new files' targets and the stale files, in the order of moving aside
    for (auto file = files_.rbegin(); file != files_.rend(); ++file) aside.push_back(file->second);
    aside.insert(aside.end(), stale_.begin(), stale_.end());
    for (const fs::path& path : aside) {
      std::error_code ec;
      const fs::file_status status = fs::symlink_status(path, ec);
      // A directory in the way is not moved: renaming the new file onto it fails below.
      if (!fs::is_regular_file(status) && !fs::is_symlink(status)) continue;
      const fs::path backup = sibling(path, ".old" + temporary_suffix());
      fs::rename(path, backup, ec);
      if (ec) roll_back(path, "cannot move the earlier file aside: " + ec.message());
      backups_.emplace_back(path, backup);
    }
    for (const auto& [temporary, target] : files_) {
      std::error_code ec;
      fs::rename(temporary, target, ec);
      if (ec) roll_back(target, "cannot replace the file: " + ec.message());
      placed_.push_back(target);
    }
    files_.clear();
    std::string unremoved;
    for (const auto& backup : backups_) {
      std::error_code ec;
      fs::remove(backup.second, ec);
      if (ec) unremoved += (unremoved.empty() ? "" : ", ") + backup.second.string() + " (" + ec.message() + ")";
    }
    if (!unremoved.empty())
      throw InputError("the output is complete, but earlier files moved aside could not be removed: " + unremoved);
  }

 private:
  static fs::path sibling(const fs::path& path, const std::string& suffix) {
    return path.parent_path() / ("." + path.filename().string() + suffix);
  }

  /// Undoes commit() so far and fails with `path` and `reason` (and whatever could not be undone).
  [[noreturn]] void roll_back(const fs::path& path, const std::string& reason) {
    std::string unrestored;
    for (const fs::path& target : placed_) {
      std::error_code ec;
      fs::remove(target, ec);
      if (ec) unrestored += "; cannot remove the new " + target.string() + ": " + ec.message();
    }
    for (const auto& [original, backup] : backups_) {
      std::error_code ec;
      fs::rename(backup, original, ec);
      if (ec) unrestored += "; cannot restore " + original.string() + " (kept as " + backup.string() + "): " + ec.message();
    }
    placed_.clear();
    backups_.clear();
    fail(path.string(), reason + (unrestored.empty() ? " (the earlier files are left as they were)" : unrestored));
  }

  std::vector<std::pair<fs::path, fs::path>> files_;    // (temporary, target)
  std::vector<fs::path> stale_;
  std::vector<std::pair<fs::path, fs::path>> backups_;  // (original, backup)
  std::vector<fs::path> placed_;
};

}  // namespace

std::string shell_file_name(int k, int steps) {
  if (k < 0 || k > steps)
    throw InputError("shell_file_name: shell " + std::to_string(k) + " of a path of " + std::to_string(steps) +
                     " steps");
  const std::size_t width = std::max<std::size_t>(3, std::to_string(steps).size());
  std::string index = std::to_string(k);
  index.insert(0, width - index.size(), '0');
  return "shell_" + index + ".ply";
}

std::vector<std::vector<FaceProperty>> path_face_properties(const Topology& topology, const Material& material,
                                                            const std::vector<Vertices>& shells,
                                                            std::vector<EnergyTerms>* step_terms) {
  auto named = [](FaceQuantities q) {
    return std::vector<FaceProperty>{{"w_mem", std::move(q.w_mem)},
                                     {"w_bend", std::move(q.w_bend)},
                                     {"det_a", std::move(q.det_a)},
                                     {"tr_a", std::move(q.tr_a)}};
  };
  std::vector<std::vector<FaceProperty>> properties;
  if (step_terms) step_terms->clear();
  if (shells.empty()) return properties;
  const Eigen::VectorXd zeros = Eigen::VectorXd::Zero(topology.num_faces());
  properties.push_back(named({zeros, zeros, zeros, zeros}));  // shell 0 ends no step
  for (std::size_t k = 1; k < shells.size(); ++k) {
    FaceQuantities quantities;
    const EnergyTerms terms = deformation_energy(topology, material, shells[k - 1], shells[k], &quantities);
    if (step_terms) step_terms->push_back(terms);
    properties.push_back(named(std::move(quantities)));
  }
  return properties;
}

std::string solve_report(const PathEnergy& energy, const SolverSummary& summary, const Eigen::VectorXd& x,
                         const RunDescription& run) {
  std::vector<EnergyTerms> step_terms;
  path_face_properties(energy.topology(), energy.material(), energy.shells(x), &step_terms);
  return dump(report_json(energy, summary, step_terms, run));
}

void prepare_output_directory(const std::string& directory) {
  if (directory.empty()) throw InputError("output directory: the name is empty");
  const fs::path dir(directory);
  std::error_code ec;
  bool created = false;
  if (fs::is_directory(dir, ec)) {
    // ready as it is
  } else if (fs::exists(fs::symlink_status(dir, ec))) {
    fail(directory, "the output directory is not a directory");
  } else {
    created = fs::create_directories(dir, ec);
    if (ec) fail(directory, "cannot create the output directory: " + ec.message());
  }
  const fs::path probe = dir / (".shellnewton-write-test" + temporary_suffix());
  std::ofstream file(probe, std::ios::binary | std::ios::trunc);
  const int error = errno;
  if (file) file << "shellnewton\n";
  file.close();
  const bool written = !file.fail();
  std::error_code ignored;
  fs::remove(probe, ignored);
  if (!written) {
    if (created) fs::remove(dir, ignored);  // leave nothing behind
    fail(directory, "cannot write into the output directory: " + std::generic_category().message(error));
  }
}

void write_solve_output(const std::string& directory, const PathEnergy& energy, const SolverSummary& summary,
                        const Eigen::VectorXd& x, const RunDescription& run) {
  const std::vector<Vertices> shells = energy.shells(x);
  std::vector<EnergyTerms> step_terms;
  std::vector<std::vector<FaceProperty>> properties =
      path_face_properties(energy.topology(), energy.material(), shells, &step_terms);
  const std::string report = dump(report_json(energy, summary, step_terms, run));

  // Everything is written first; only complete outputs replace an earlier run's.
  const fs::path dir(directory);
  const int steps = energy.steps();
  std::set<std::string> names;
  FileSwap swap;
  Mesh mesh;
  mesh.faces = energy.topology().faces;
  for (int k = 0; k <= steps; ++k) {
    names.insert(shell_file_name(k, steps));
    mesh.vertices = shells[static_cast<std::size_t>(k)];
    write_ply(swap.add(dir / shell_file_name(k, steps)).string(), mesh, properties[static_cast<std::size_t>(k)]);
  }
  // The ParaView time series of the same shells.
  std::vector<std::string> vtk_files;
  for (int k = 0; k <= steps; ++k) {
    vtk_files.push_back(vtk::shell_vtp_name(k, steps));
    mesh.vertices = shells[static_cast<std::size_t>(k)];
    write_text(swap.add(dir / vtk_files.back()), vtk::polydata(mesh, properties[static_cast<std::size_t>(k)]));
  }
  names.insert(vtk_files.begin(), vtk_files.end());
  write_text(swap.add(dir / vtk::kSeriesName), vtk::collection(vtk_files));
  write_text(swap.add(dir / kReportName), report);  // renamed last: a new report means new shells

  // Shells (.ply, .vtp) of an earlier, longer path would read as part of this one.
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const bool shell = is_shell_file_name(name, ".ply") || is_shell_file_name(name, ".vtp");
    if (shell && !names.count(name)) swap.remove_on_commit(it->path());
  }
  if (ec) fail(directory, "cannot list the output directory: " + ec.message());
  swap.commit();
}

}  // namespace shellnewton
