// write_levels: every level's pair of shells and fixed vertices as files, so
// that a user can look at what a cascade solves (`shellnewton decimate`).

#include <filesystem>
#include <fstream>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/output.h>

namespace shellnewton {

void write_levels(const Hierarchy& hierarchy, const std::string& directory) {
  prepare_output_directory(directory);
  const std::filesystem::path dir(directory);
  for (int l = 0; l < hierarchy.num_levels(); ++l) {
    const Level& level = hierarchy.level(l);
    const std::string prefix = "level_" + std::to_string(l) + "_";
    write_ply((dir / (prefix + "start.ply")).string(), {level.start, level.topology.faces});
    write_ply((dir / (prefix + "end.ply")).string(), {level.end, level.topology.faces});
    const std::string fixed_path = (dir / (prefix + "fixed.txt")).string();
    std::ofstream fixed(fixed_path, std::ios::trunc);
    fixed << "# fixed vertices of level " << l << " (" << level.topology.num_vertices << " vertices)\n";
    for (int v : level.fixed_vertices) fixed << v << '\n';
    fixed.close();
    if (!fixed) throw InputError(fixed_path + ": cannot write the file");
  }
}

}  // namespace shellnewton
