#pragma once
// Running the `shellnewton` executable (SHELLNEWTON_CLI) from a test: its exit
// status, standard output and standard error, in a temporary folder per test.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace shellnewton::test_support {

namespace fs = std::filesystem;

struct Result {
  int status = -1;
  std::string out;
  std::string err;
};

inline std::string shell_quote(const std::string& word) {
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

inline std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

inline void write_file(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

/// Bad input as the command line reports it: exit status 1, nothing on
/// stdout, and on stderr exactly one line "shellnewton: <reason>" naming
/// every entry of `mentions`.
inline void expect_bad_input_result(const Result& result, const std::vector<std::string>& mentions) {
  EXPECT_EQ(result.status, 1) << result.err;
  EXPECT_EQ(result.out, "");
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_TRUE(!result.err.empty() && result.err.back() == '\n') << result.err;
  EXPECT_EQ(result.err.rfind("shellnewton: ", 0), 0u) << result.err;
  for (const std::string& mention : mentions)
    EXPECT_NE(result.err.find(mention), std::string::npos) << "'" << mention << "' not in: " << result.err;
}

/// A fixture with a fresh folder per test (unique per process too: CTest runs
/// the cases in parallel) and run(), which runs the executable on `args`.
class CliFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("shellnewton_" + std::string(info->test_suite_name()) + "_" +
                                        std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  Result run(const std::vector<std::string>& args) const {
    std::string command = shell_quote(SHELLNEWTON_CLI);
    for (const auto& arg : args) command += " " + shell_quote(arg);
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    command += " >" + shell_quote(out.string()) + " 2>" + shell_quote(err.string()) + " </dev/null";
    const int raw = std::system(command.c_str());
    Result result;
    result.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    result.out = read_file(out);
    result.err = read_file(err);
    return result;
  }

  fs::path dir_;
};

}  // namespace shellnewton::test_support
