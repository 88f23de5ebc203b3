// libFuzzer target: the PLY, OBJ and OFF readers (each input is read as all
// three), then, for what they accept, the checks that follow reading in the
// command line (validate_shell, build_topology) and the fixed-vertex reader.
// Bad input must end in InputError; anything else (another exception, a
// sanitizer report, a hang) is a finding.

#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>

#include <exception>

#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace shellnewton;
  for (const char* extension : {".ply", ".obj", ".off"}) {
    const std::string path = fuzz::scratch_path(extension);
    fuzz::write_scratch(path, data, size);
    try {
      const Mesh mesh = read_mesh(path);
      validate_shell(mesh, path);
      build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), path);
    } catch (const InputError&) {
      // expected for most inputs
    } catch (const std::exception& e) {
      fuzz::finding(e.what());
    }
  }
  const std::string indices = fuzz::scratch_path(".txt");
  fuzz::write_scratch(indices, data, size);
  try {
    read_vertex_indices(indices, 1000);
  } catch (const InputError&) {
  } catch (const std::exception& e) {
    fuzz::finding(e.what());
  }
  return 0;
}
