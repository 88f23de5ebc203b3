// `shellnewton decimate`: writes every level of the hierarchy as a pair of
// shells with one connectivity and the level's fixed vertices, coarsest
// first; bad input is one line on stderr, exit status 1, nothing written.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <shellnewton/mesh.h>
#include <string>
#include <vector>

#include "cli_support.h"

namespace {

namespace fs = std::filesystem;
using shellnewton::test_support::Result;

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string finger0 = data_dir + "/finger/finger0.ply";
const std::string finger1 = data_dir + "/finger/finger1.ply";
const std::string finger_fixed = data_dir + "/finger/finger_fixed.txt";

class DecimateCliTest : public shellnewton::test_support::CliFixture {
 protected:
  std::string out() const { return (dir_ / "levels").string(); }
  void expect_bad_input(const std::vector<std::string>& args, const std::string& mentions) const {
    expect_bad_input_result(run(args), {mentions});
    EXPECT_FALSE(fs::exists(out())) << "nothing may be written on bad input";
  }
};

TEST_F(DecimateCliTest, WritesEveryLevelAsAPairWithItsFixedVertices) {
  const Result result = run({"decimate", "--start", finger0, "--end", finger1, "--fixed", finger_fixed, "--levels",
                             "3", "--out", out()});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("levels: 3 (asked for 3)"), std::string::npos) << result.out;
  const std::vector<int> finest_fixed = shellnewton::read_vertex_indices(finger_fixed, 2046);
  int finer_vertices = 0;
  for (int l = 2; l >= 0; --l) {
    SCOPED_TRACE("level " + std::to_string(l));
    const std::string prefix = out() + "/level_" + std::to_string(l) + "_";
    const shellnewton::Mesh start = shellnewton::read_mesh(prefix + "start.ply");
    const shellnewton::Mesh end = shellnewton::read_mesh(prefix + "end.ply");
    EXPECT_NO_THROW(shellnewton::validate_shell(start, "start"));
    EXPECT_NO_THROW(shellnewton::validate_shell(end, "end"));
    EXPECT_NO_THROW(shellnewton::check_same_connectivity(start, "start", end, "end"));
    const int n = static_cast<int>(start.vertices.rows());
    const std::vector<int> fixed = shellnewton::read_vertex_indices(prefix + "fixed.txt", n);
    EXPECT_EQ(fixed.size(), finest_fixed.size());
    if (l == 2) {
      EXPECT_EQ(n, 2046);
      EXPECT_EQ(fixed, finest_fixed);
    } else {
      EXPECT_LT(n, finer_vertices);
    }
    EXPECT_NE(result.out.find("level " + std::to_string(l) + ": " + std::to_string(n) + " vertices"),
              std::string::npos)
        << result.out;
    finer_vertices = n;
  }
  EXPECT_FALSE(fs::exists(out() + "/level_3_start.ply"));
  // A shallower hierarchy into the same folder leaves no level of the deeper one.
  const Result again = run({"decimate", "--start", finger0, "--end", finger1, "--fixed", finger_fixed, "--levels",
                            "2", "--out", out()});
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_TRUE(fs::exists(out() + "/level_1_start.ply"));
  EXPECT_FALSE(fs::exists(out() + "/level_2_start.ply"));
  EXPECT_FALSE(fs::exists(out() + "/level_2_fixed.txt"));
}

TEST_F(DecimateCliTest, AutomaticLevelsAreChosenFromTheMesh) {
  const Result result = run({"decimate", "--start", finger0, "--end", finger1, "--fixed", finger_fixed, "--levels",
                             "auto", "--out", out()});
  ASSERT_EQ(result.status, 0) << result.err;
  EXPECT_NE(result.out.find("levels: 2 (asked for 2)"), std::string::npos) << result.out;  // 1559 free vertices
  EXPECT_TRUE(fs::exists(out() + "/level_1_end.ply"));
}

TEST_F(DecimateCliTest, BadInputIsOneLineAndWritesNothing) {
  const std::vector<std::string> base = {"decimate", "--start", finger0, "--end", finger1, "--out", out()};
  const auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  expect_bad_input(with({"--levels", "0"}), "--levels: expected a positive integer or auto, got '0'");
  expect_bad_input(with({"--levels", "two"}), "--levels");
  expect_bad_input(with({"--levels", "3x"}), "--levels");
  expect_bad_input(with({"--levels", "3", "--reduction", "1.5"}), "reduction");
  expect_bad_input(with({"--levels", "3", "--reduction", "nan"}), "reduction");
  expect_bad_input(with({"--levels", "3", "--min-angle", "70"}), "min_angle");
  expect_bad_input(with({"--levels", "3", "--fixed", data_dir + "/missing.txt"}), "missing.txt");
  expect_bad_input({"decimate", "--start", finger0, "--end", data_dir + "/plate/plate4SD.ply", "--levels", "2",
                    "--out", out()},
                   "plate4SD.ply");
  expect_bad_input({"decimate", "--start", finger0, "--end", finger1, "--levels", "2"}, "--out");
}

}  // namespace
