// `shellnewton solve` with the cascade's options (SHELLNEWTON_CLI): --init
// (a converged path starts converged; every bad input is one line, exit 1,
// nothing written), per-level --backend lists, --levels, --steps auto,
// --write-levels, --eta-from, their scene keys, and report.json's per_level.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <shellnewton/mesh.h>
#include <string>
#include <vector>

#include "cli_support.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using shellnewton::test_support::read_file;
using shellnewton::test_support::Result;
using shellnewton::test_support::write_file;

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string plate = data_dir + "/plate/plate121.ply";
const std::string plate_rolled = data_dir + "/plate/plate121_rolledA.ply";
const std::string plate_rolled_b = data_dir + "/plate/plate121_rolledB.ply";
const std::string square = data_dir + "/simple/square4.ply";

class CascadeCliTest : public shellnewton::test_support::CliFixture {
 protected:
  /// The plate rolled up, K steps, one thread, into `out`, plus `extra`.
  Result solve(int steps, const fs::path& out, const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> args = {"solve",   "--start", plate, "--end", plate_rolled, "--steps", std::to_string(steps),
                                     "--out",   out.string(), "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run(args);
  }
  static json report(const fs::path& out) { return json::parse(read_file(out / "report.json")); }

  /// Bad input: status 1, one line naming every `mention`, and `out` not created.
  static void check_bad_input(const Result& result, const fs::path& out, const std::vector<std::string>& mentions) {
    expect_bad_input_result(result, mentions);
    EXPECT_FALSE(fs::exists(out)) << "bad input wrote " << out;
  }

  /// A converged K = 4 path of the plate, written by solve.
  fs::path converged_path() const {
    const fs::path out = dir_ / "k4";
    const Result r = solve(4, out, {"--quiet"});
    EXPECT_EQ(r.status, 0) << r.err;
    return out;
  }
};

TEST_F(CascadeCliTest, InitOfAConvergedPathConvergesAtOnceAndRefinesK) {
  const fs::path init = converged_path();
  const Result same = solve(4, dir_ / "same", {"--init", init.string()});
  ASSERT_EQ(same.status, 0) << same.err;
  const json again = report(dir_ / "same");
  EXPECT_LE(again["iterations"].get<int>(), 1);
  EXPECT_EQ(again["per_level"][0]["start"], "initial_path");

  const Result finer = solve(8, dir_ / "finer", {"--init", init.string()});
  ASSERT_EQ(finer.status, 0) << finer.err;
  const json refined = report(dir_ / "finer");
  EXPECT_EQ(refined["steps"], 8);
  EXPECT_EQ(refined["per_level"][0]["start"], "initial_path, temporal refinement");
  EXPECT_GT(refined["per_level"][0]["refinement_iterations"].get<int>(), 0);
  EXPECT_NE(finer.err.find("temporal refinement to K = 8"), std::string::npos) << finer.err;
}

TEST_F(CascadeCliTest, BadInitInputsAreOneLineErrorsThatWriteNothing) {
  const fs::path init = converged_path();
  const fs::path out = dir_ / "out";
  auto copy_of_init = [&](const std::string& name) {
    const fs::path copy = dir_ / name;
    fs::copy(init, copy, fs::copy_options::recursive);
    return copy;
  };

  check_bad_input(solve(4, out, {"--init", (dir_ / "nowhere").string()}), out, {"nowhere", "not a directory"});
  const fs::path no_report = copy_of_init("no_report");
  fs::remove(no_report / "report.json");
  check_bad_input(solve(4, out, {"--init", no_report.string()}), out, {"no_report", "no report.json"});
  const fs::path missing = copy_of_init("missing");
  fs::remove(missing / "shell_002.ply");
  check_bad_input(solve(4, out, {"--init", missing.string()}), out, {"shell_002.ply", "missing"});
  const fs::path fewer = copy_of_init("fewer");
  fs::copy_file(square, fewer / "shell_002.ply", fs::copy_options::overwrite_existing);
  check_bad_input(solve(4, out, {"--init", fewer.string()}), out, {"shell_002.ply", "5 vertices instead of 121"});
  const fs::path reversed = copy_of_init("reversed");
  shellnewton::Mesh mesh = shellnewton::read_mesh((init / "shell_002.ply").string());
  mesh.faces.col(1).swap(mesh.faces.col(2));  // every face turned over: another connectivity
  shellnewton::write_ply((reversed / "shell_002.ply").string(), mesh);
  check_bad_input(solve(4, out, {"--init", reversed.string()}), out, {"shell_002.ply", "connectivity differs"});

  check_bad_input(run({"solve", "--start", plate, "--end", plate_rolled_b, "--steps", "4", "--out", out.string(),
                       "--init", init.string()}),
                  out, {"shell_004.ply", "not the end shell"});
  check_bad_input(solve(6, out, {"--init", init.string()}), out, {"--steps 6", "K = 4"});
  check_bad_input(solve(4, out, {"--init", init.string(), "--levels", "2"}), out, {"--init", "--levels 1"});
}

TEST_F(CascadeCliTest, BackendListsNeedOneNameOrOnePerLevel) {
  const fs::path out = dir_ / "out";
  check_bad_input(solve(4, out, {"--backend", "newton,newton"}), out, {"--backend newton,newton", "2 backends for 1"});
  check_bad_input(solve(4, out, {"--backend", "newton,fancy", "--levels", "2"}), out, {"unknown backend 'fancy'"});
  check_bad_input(solve(4, out, {"--backend", "lbfgs,newton", "--levels", "3"}), out, {"2 backends for 3 levels"});
  check_bad_input(solve(4, out, {"--levels", "0"}), out, {"--levels 0"});
  check_bad_input(solve(4, out, {"--reduction", "1.5"}), out, {"--reduction 1.5"});
  check_bad_input(solve(4, out, {"--steps-tol", "0"}), out, {"--steps-tol 0"});
  const Result bad_steps = run({"solve", "--start", plate, "--end", plate_rolled, "--steps", "many", "--out", out.string()});
  EXPECT_EQ(bad_steps.status, 1);
  EXPECT_NE(bad_steps.err.find("expected an integer or auto"), std::string::npos) << bad_steps.err;
}

TEST_F(CascadeCliTest, TwoLevelsReportEveryLevelAndWriteThem) {
  const fs::path out = dir_ / "out", levels = dir_ / "levels";
  const Result r = solve(4, out, {"--levels", "2", "--backend", "lbfgs,newton", "--write-levels", levels.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const json rep = report(out);
  EXPECT_EQ(rep["levels"], 2);
  ASSERT_EQ(rep["per_level"].size(), 2u);
  const json& coarse = rep["per_level"][0];
  const json& fine = rep["per_level"][1];
  for (const char* key : {"vertices", "faces", "steps", "backend", "status", "iterations", "seconds", "path_energy",
                          "gradient_norm"}) {
    EXPECT_TRUE(coarse.contains(key)) << key;
    EXPECT_TRUE(fine.contains(key)) << key;
  }
  EXPECT_LT(coarse["vertices"].get<int>(), fine["vertices"].get<int>());
  EXPECT_EQ(fine["vertices"], rep["vertices"]);
  EXPECT_EQ(coarse["backend"], "lbfgs");
  EXPECT_EQ(fine["backend"], "newton");
  EXPECT_EQ(fine["steps"], 4);
  EXPECT_EQ(fine["path_energy"], rep["path_energy"]);
  EXPECT_EQ(fine["status"], "converged");
  EXPECT_NE(r.err.find("level 2 of 2"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(levels / "level_0_start.ply"));
  EXPECT_TRUE(fs::exists(levels / "level_1_end.ply"));
}

TEST_F(CascadeCliTest, EtaContinuationReportsItsStages) {
  const fs::path out = dir_ / "out";
  const Result r = solve(2, out, {"--eta", "0.1", "--eta-from", "0.001", "--gtol", "1e-8"});
  ASSERT_EQ(r.status, 0) << r.err;
  const json rep = report(out);
  const json& stages = rep["per_level"][0]["eta_continuation"];
  ASSERT_EQ(stages.size(), 2u) << "eta = 0.001 and 0.01, below 0.1";
  EXPECT_DOUBLE_EQ(stages[0]["eta"].get<double>(), 0.001);
  EXPECT_DOUBLE_EQ(stages[1]["eta"].get<double>(), 0.01);
  for (const json& stage : stages) {
    EXPECT_EQ(stage["status"], "converged");
    EXPECT_LT(stage["path_energy"].get<double>(), rep["path_energy"].get<double>()) << "E grows with eta";
  }
  EXPECT_EQ(rep["eta"], 0.1);
  EXPECT_EQ(rep["status"], "converged");
  EXPECT_NE(r.err.find("continuation in eta: eta = 0.01"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("eta = 0.001: converged"), std::string::npos) << r.err;

  const fs::path bad = dir_ / "bad";
  check_bad_input(solve(2, bad, {"--eta", "0.1", "--eta-from", "0.1"}), bad, {"--eta-from 0.1", "below eta"});
  check_bad_input(solve(2, bad, {"--eta-from", "-1"}), bad, {"--eta-from -1"});
  check_bad_input(solve(2, bad, {"--eta-from", "nan"}), bad, {"--eta-from"});
}

TEST_F(CascadeCliTest, SceneKeysAndStepsAuto) {
  const fs::path out = dir_ / "out", scene = dir_ / "scene.toml";
  const std::string ends = "start = \"" + plate + "\"\nend = \"" + plate_rolled + "\"\nthreads = 1\nout = \"" +
                           out.string() + "\"\n";
  write_file(scene, ends + "steps = \"auto\"\nsteps-tol = 0.1\nlevels = 1\nreduction = 0.4\nbackend = \"newton\"\n");
  const Result r = run({"solve", scene.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const json rep = report(out);
  ASSERT_TRUE(rep["steps_auto"].is_object());
  EXPECT_GE(rep["steps_auto"]["samples"].size(), 3u);
  EXPECT_TRUE(rep["steps_auto"]["converged"].get<bool>());
  EXPECT_EQ(rep["steps"], rep["steps_auto"]["samples"].back()["steps"]);
  EXPECT_TRUE(rep["steps_auto"]["extrapolation"].is_object() || rep["steps_auto"]["extrapolation_message"].is_string());
  EXPECT_NE(r.err.find("steps auto:"), std::string::npos) << r.err;

  const fs::path bad = dir_ / "bad.toml";
  const std::pair<std::string, std::vector<std::string>> cases[] = {
      {"steps = \"many\"\n", {"key steps", "an integer or \"auto\""}},
      {"levels = 2.5\n", {"key levels", "an integer or \"auto\""}},
      {"reduction = 1.5\n", {"reduction = 1.5"}},
      {"steps-tol = -1\n", {"steps-tol = -1"}},
      {"backend = \"newton,newton\"\n", {"backend = \"newton,newton\"", "2 backends"}},
      {"init = \"nowhere\"\n", {"key init", "nowhere"}},
  };
  for (const auto& [text, mentions] : cases) {
    SCOPED_TRACE(text);
    write_file(bad, ends + text);
    fs::remove_all(out);
    check_bad_input(run({"solve", bad.string()}), out, mentions);
  }
}

}  // namespace
