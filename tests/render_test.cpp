// `shellnewton render` and the ParaView series of `shellnewton solve`, run as
// a user would: the PNGs it writes, its one-line errors for bad folders, a
// missing matplotlib, and the .pvd/.vtp files checked by an independent
// reader (check_vtk_series.py).

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "cli_support.h"

namespace fs = std::filesystem;

namespace {

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string square = data_dir + "/simple/square4.ply";
const std::string square_bent = data_dir + "/simple/square4_bent.ply";
const std::string python = "/usr/bin/python3";

using shellnewton::test_support::read_file;
using shellnewton::test_support::Result;
using shellnewton::test_support::shell_quote;
using shellnewton::test_support::write_file;

/// Width and height of a PNG file, or (0, 0) when it is not one.
std::pair<std::uint32_t, std::uint32_t> png_size(const fs::path& path) {
  const std::string bytes = read_file(path);
  if (bytes.size() < 24 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0 || bytes.compare(12, 4, "IHDR") != 0)
    return {0, 0};
  auto big_endian = [&](std::size_t at) {
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < 4; ++i) value = (value << 8) | static_cast<unsigned char>(bytes[at + i]);
    return value;
  };
  return {big_endian(16), big_endian(20)};
}

/// Sets an environment variable for one scope.
class ScopedEnvironment {
 public:
  ScopedEnvironment(const char* name, const std::string& value) : name_(name) { ::setenv(name, value.c_str(), 1); }
  ~ScopedEnvironment() { ::unsetenv(name_); }
  ScopedEnvironment(const ScopedEnvironment&) = delete;
  ScopedEnvironment& operator=(const ScopedEnvironment&) = delete;

 private:
  const char* name_;
};

class RenderTest : public shellnewton::test_support::CliFixture {
 protected:
  /// A solved path square4 -> square4_bent of `steps` steps in `out`.
  void solve(const fs::path& out, int steps) const {
    const Result result = run({"solve", "--start", square, "--end", square_bent, "--steps", std::to_string(steps),
                               "--out", out.string(), "--quiet"});
    ASSERT_EQ(result.status, 0) << result.err;
  }

  /// Status of check_vtk_series.py on `out` (0: the series agrees with the shells).
  int check_series(const fs::path& out) const {
    const std::string command = python + " " + shell_quote(SHELLNEWTON_TEST_DIR "/check_vtk_series.py") + " " +
                                shell_quote(out.string()) + " " +
                                shell_quote(fs::path(SHELLNEWTON_TEST_DIR).parent_path() / "src/cli") +
                                " 2>" + shell_quote((dir_ / "check.err").string());
    const int raw = std::system(command.c_str());
    return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  }

  /// Exit status 1, one line "shellnewton: ..." naming every word of `mentions`, no PNG written.
  void expect_bad_input(const Result& result, const std::vector<std::string>& mentions, const fs::path& out) const {
    expect_bad_input_result(result, mentions);
    if (!fs::is_directory(out)) return;
    for (const auto& entry : fs::directory_iterator(out)) EXPECT_NE(entry.path().extension(), ".png") << entry;
  }
};

TEST_F(RenderTest, SolveWritesAParaViewSeriesThatMatchesTheShells) {
  const fs::path out = dir_ / "out";
  solve(out, 3);
  for (const char* file : {"path.pvd", "shell_000.vtp", "shell_003.vtp"}) EXPECT_TRUE(fs::exists(out / file)) << file;
  EXPECT_EQ(check_series(out), 0) << read_file(dir_ / "check.err");

  // A shorter path replaces it: shell_003.vtp is stale and goes (the checker rejects stale .vtp files).
  solve(out, 2);
  EXPECT_FALSE(fs::exists(out / "shell_003.vtp"));
  EXPECT_EQ(check_series(out), 0) << read_file(dir_ / "check.err");
}

TEST_F(RenderTest, TheSeriesCheckerRejectsADamagedSeries) {
  const fs::path out = dir_ / "out";
  solve(out, 2);
  std::string text = read_file(out / "shell_001.vtp");
  const std::size_t data = text.find("Name=\"w_mem\"");
  ASSERT_NE(data, std::string::npos);
  const std::size_t value = text.find('>', data) + 20;
  text[value] = text[value] == 'A' ? 'B' : 'A';  // one base64 digit of w_mem
  write_file(out / "shell_001.vtp", text);
  EXPECT_EQ(check_series(out), 1);
  EXPECT_NE(read_file(dir_ / "check.err").find("w_mem"), std::string::npos) << read_file(dir_ / "check.err");
}

TEST_F(RenderTest, RendersTheStripAndTheSuperimposedView) {
  const fs::path out = dir_ / "out";
  solve(out, 2);
  const Result result = run({"render", out.string()});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_EQ(result.out, (out / "path_w_mem.png").string() + "\n" + (out / "path_superimposed.png").string() + "\n");
  for (const char* file : {"path_w_mem.png", "path_superimposed.png"}) {
    const auto [width, height] = png_size(out / file);
    EXPECT_GT(width, 300u) << file;
    EXPECT_GT(height, 200u) << file;
  }
  // The strip of 3 shells is wider than high.
  EXPECT_GT(png_size(out / "path_w_mem.png").first, png_size(out / "path_w_mem.png").second);

  const fs::path file = dir_ / "pictures" / "bend.png";  // --out FILE.png, in a folder created for it
  const Result named = run({"render", out.string(), "--color", "det_a", "--out", file.string()});
  ASSERT_EQ(named.status, 0) << named.err;
  EXPECT_GT(png_size(file).first, 0u);
  EXPECT_GT(png_size(dir_ / "pictures" / "bend_superimposed.png").first, 0u);
  const Result prefix = run({"render", out.string(), "--color", "tr_a", "--out", (dir_ / "p").string()});
  ASSERT_EQ(prefix.status, 0) << prefix.err;
  EXPECT_GT(png_size(dir_ / "p_tr_a.png").first, 0u);
}

TEST_F(RenderTest, BadFoldersGetOneLineAndStatusOne) {
  const fs::path out = dir_ / "out";
  solve(out, 2);
  expect_bad_input(run({"render", (dir_ / "missing").string()}), {"missing", "no such folder"}, out);
  expect_bad_input(run({"render", square}), {"square4.ply", "not a folder"}, out);
  expect_bad_input(run({"render", out.string(), "--color", "w_total"}), {"--color w_total", "w_mem"}, out);
  expect_bad_input(run({"render", data_dir + "/simple"}), {"report.json", "missing"}, out);

  const std::string report = read_file(out / "report.json");
  write_file(out / "report.json", report.substr(0, report.size() / 2));
  expect_bad_input(run({"render", out.string()}), {"report.json", "not valid JSON"}, out);
  write_file(out / "report.json", "{\"path_energy\": 1, \"eta\": 0.001, \"status\": \"converged\", \"steps\": 2}");
  expect_bad_input(run({"render", out.string()}), {"report.json", "key shells"}, out);
  write_file(out / "report.json", report);

  const std::string shell = read_file(out / "shell_001.ply");
  fs::remove(out / "shell_001.ply");
  expect_bad_input(run({"render", out.string()}), {"shell_001.ply"}, out);
  write_file(out / "shell_001.ply", shell.substr(0, shell.size() - 10));  // truncated
  expect_bad_input(run({"render", out.string()}), {"shell_001.ply"}, out);
  fs::copy_file(data_dir + "/simple/double_square.ply", out / "shell_001.ply", fs::copy_options::overwrite_existing);
  expect_bad_input(run({"render", out.string()}), {"shell_001.ply", "shell_000.ply"}, out);  // other connectivity
  fs::copy_file(square_bent, out / "shell_001.ply", fs::copy_options::overwrite_existing);  // no face properties
  expect_bad_input(run({"render", out.string()}), {"shell_001.ply", "not written by shellnewton solve"}, out);
  write_file(out / "shell_001.ply", shell);
  EXPECT_EQ(run({"render", out.string()}).status, 0);  // the restored folder draws
}

TEST_F(RenderTest, AMissingMatplotlibIsOneLine) {
  const fs::path out = dir_ / "out";
  solve(out, 2);
  const fs::path fake = dir_ / "fake" / "matplotlib";  // an import of matplotlib that fails
  fs::create_directories(fake);
  write_file(fake / "__init__.py", "raise ImportError('no matplotlib here')\n");
  {
    ScopedEnvironment path("PYTHONPATH", (dir_ / "fake").string());
    expect_bad_input(run({"render", out.string()}), {"matplotlib", "python3-matplotlib"}, out);
  }
  ScopedEnvironment interpreter("SHELLNEWTON_PYTHON", (dir_ / "no-python").string());
  expect_bad_input(run({"render", out.string()}), {"no-python", "SHELLNEWTON_PYTHON"}, out);
}

}  // namespace
