// write_levels: every level's pair of shells and fixed vertices as files, so
// that a user can look at what a cascade solves (`shellnewton decimate`).

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <shellnewton/output.h>
#include <vector>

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
  // The levels of an earlier, deeper hierarchy would read as part of this one.
  std::error_code ec;
  std::vector<std::filesystem::path> stale;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    int l = -1;
    char rest[16] = {};
    if (std::sscanf(name.c_str(), "level_%d_%15s", &l, rest) == 2 && l >= hierarchy.num_levels() &&
        (std::string(rest) == "start.ply" || std::string(rest) == "end.ply" || std::string(rest) == "fixed.txt"))
      stale.push_back(it->path());
  }
  for (const auto& path : stale) std::filesystem::remove(path, ec);
}

}  // namespace shellnewton
