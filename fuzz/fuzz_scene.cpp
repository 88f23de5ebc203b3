// libFuzzer target: the scene-file parser (TOML, then the keys, their types
// and the files they name). Bad input must end in InputError; anything else
// is a finding.

#include <shellnewton/errors.h>

#include <exception>
#include <filesystem>

#include "cli/scene.h"
#include "fuzz_support.h"

namespace {

/// The scratch scene lies in DIR/scenes/ beside DIR/data, a link to the
/// bundled meshes, so that the bundled scenes' files ("../data/...") exist
/// and inputs mutated from them get past the file checks.
std::string scene_path() {
  namespace fs = std::filesystem;
  static const std::string path = [] {
    const fs::path dir = shellnewton::fuzz::scratch_path("-scene");
    fs::create_directories(dir / "scenes");
    std::error_code ec;
    fs::create_directory_symlink(SHELLNEWTON_DATA_DIR, dir / "data", ec);  // already there on a rerun
    return (dir / "scenes" / "scene.toml").string();
  }();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace shellnewton;
  cli::SolveSettings settings;
  settings.scene = scene_path();
  fuzz::write_scratch(settings.scene, data, size);
  try {
    cli::read_scene(settings, [](const std::string&) { return false; });
    for (const char* name : {"steps", "eta", "backend", "out", "ipopt-option"}) cli::describe_setting(settings, name);
  } catch (const InputError&) {
  } catch (const std::exception& e) {
    fuzz::finding(e.what());
  }
  return 0;
}
