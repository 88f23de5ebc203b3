// Writes the icosphere of a subdivision level at two radii, for the command
// line's large cases (bench/icosphere.h):
//
//   make_icosphere LEVEL RADIUS_START RADIUS_END OUT_START.ply OUT_END.ply

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "icosphere.h"

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: %s LEVEL RADIUS_START RADIUS_END OUT_START.ply OUT_END.ply\n", argv[0]);
    return 1;
  }
  try {
    const int level = std::stoi(argv[1]);
    if (level < 0 || level > 9) throw std::invalid_argument("level must be 0..9");
    shellnewton::Mesh mesh = shellnewton::bench::icosphere(level);
    const shellnewton::Vertices unit = mesh.vertices;
    mesh.vertices = std::stod(argv[2]) * unit;
    shellnewton::write_ply(argv[4], mesh);
    mesh.vertices = std::stod(argv[3]) * unit;
    shellnewton::write_ply(argv[5], mesh);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}
