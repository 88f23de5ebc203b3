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
#include <shellnewton/config.h>
#include <shellnewton/errors.h>
#include <system_error>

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

/// shell_<digits>.ply, the name pattern of shell_file_name().
bool is_shell_file_name(const std::string& name) {
  const std::string prefix = "shell_", suffix = ".ply";
  if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
    return false;
  return std::all_of(name.begin() + static_cast<std::ptrdiff_t>(prefix.size()),
                     name.end() - static_cast<std::ptrdiff_t>(suffix.size()),
                     [](unsigned char c) { return std::isdigit(c) != 0; });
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
  if (run.per_level.empty())
    per_level.push_back({{"vertices", energy.num_vertices()},
                         {"iterations", summary.iterations},
                         {"seconds", summary.timings.total}});
  for (const LevelSummary& level : run.per_level)
    per_level.push_back({{"vertices", level.vertices}, {"iterations", level.iterations}, {"seconds", level.seconds}});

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
  report["path_energy"] = summary.path_energy;
  report["gradient_norm"] = summary.gradient_norm;
  report["initial_gradient_norm"] = summary.initial_gradient_norm;
  report["gradient_tolerance"] = summary.gradient_tolerance;
  report["paper_gradient_tolerance"] = paper_gradient_tolerance(energy);
  report["paper_criterion_met"] = summary.paper_criterion_met;
  report["second_order_checked"] = summary.second_order_checked;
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

/// Files written under temporary names, removed unless they were renamed.
class PendingFiles {
 public:
  PendingFiles() = default;
  PendingFiles(const PendingFiles&) = delete;
  PendingFiles& operator=(const PendingFiles&) = delete;
  ~PendingFiles() {
    std::error_code ignored;
    for (const auto& file : files_) fs::remove(file.first, ignored);
  }
  /// The temporary name for `target`, registered for removal before anything is written to it.
  fs::path add(const fs::path& target) {
    fs::path temporary = target.parent_path() / ("." + target.filename().string() + temporary_suffix());
    files_.emplace_back(temporary, target);
    return temporary;
  }
  void rename_all() {
    for (const auto& [temporary, target] : files_) {
      std::error_code ec;
      fs::rename(temporary, target, ec);
      if (ec) fail(target.string(), "cannot replace the file: " + ec.message());
    }
    files_.clear();
  }

 private:
  std::vector<std::pair<fs::path, fs::path>> files_;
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
  PendingFiles pending;
  Mesh mesh;
  mesh.faces = energy.topology().faces;
  for (int k = 0; k <= steps; ++k) {
    names.insert(shell_file_name(k, steps));
    mesh.vertices = shells[static_cast<std::size_t>(k)];
    write_ply(pending.add(dir / shell_file_name(k, steps)).string(), mesh, properties[static_cast<std::size_t>(k)]);
  }
  write_text(pending.add(dir / kReportName), report);  // renamed last: a new report means new shells
  pending.rename_all();

  // Shells of an earlier, longer path would read as part of this one.
  std::vector<fs::path> stale;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (is_shell_file_name(name) && !names.count(name)) stale.push_back(it->path());
  }
  for (const fs::path& path : stale) fs::remove(path, ec);
}

}  // namespace shellnewton
