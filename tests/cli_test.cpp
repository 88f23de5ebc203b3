// Runs the `shellnewton` executable (SHELLNEWTON_CLI) as a user would and
// checks its output, its exit status and its one-line diagnostics.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <shellnewton/config.h>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <sstream>
#include <string>
#include <vector>

#include "cli_support.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string square = data_dir + "/simple/square4.ply";
const std::string square_bent = data_dir + "/simple/square4_bent.ply";
const std::string finger0 = data_dir + "/finger/finger0.ply";
const std::string finger1 = data_dir + "/finger/finger1.ply";
const std::string plate = data_dir + "/plate/plate121.ply";

/// Two evaluations of the same energy in different runs may add the faces in
/// another order (threads): allow round-off, but not lost digits (a value
/// printed with fewer than ~14 significant digits fails).
::testing::AssertionResult same(double actual, double expected) {
  if (std::abs(actual - expected) <= 1e-14 * std::max(std::abs(actual), std::abs(expected)))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << std::setprecision(17) << actual << " differs from " << expected;
}

using shellnewton::test_support::read_file;
using shellnewton::test_support::Result;
using shellnewton::test_support::write_file;

/// The square4 meshes as OFF text, with `center` as the position of vertex 0.
std::string square_off(const std::string& center) {
  return "OFF\n5 4 0\n" + center +
         "\n0.5 0.5 0\n-0.5 0.5 0\n-0.5 -0.5 0\n0.5 -0.5 0\n"
         "3 0 1 2\n3 0 2 3\n3 0 3 4\n3 0 4 1\n";
}

class CliTest : public shellnewton::test_support::CliFixture {
 protected:

  std::string temp(const std::string& name) const { return (dir_ / name).string(); }


  json run_json(const std::vector<std::string>& args) const {
    std::vector<std::string> with_json = args;
    with_json.push_back("--json");
    const Result result = run(with_json);
    EXPECT_EQ(result.status, 0) << result.err;
    EXPECT_EQ(result.err, "");
    try {
      return json::parse(result.out);
    } catch (const json::exception& e) {
      ADD_FAILURE() << "stdout is not one JSON object: " << e.what() << "\n" << result.out;
      return json::object();
    }
  }

  /// W[a, b] as the energy command reports it.
  double cli_energy(const std::string& a, const std::string& b, const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> args = {"energy", "--undeformed", a, "--deformed", b};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_json(args).value("total", -1.0);
  }

  /// Bad input: status 1, nothing on stdout, one line on stderr that names `mention`.
  void expect_bad_input(const std::vector<std::string>& args, const std::string& mention) const {
    check_bad_input(run(args), mention);
  }
  static void check_bad_input(const Result& result, const std::string& mention) {
    expect_bad_input_result(result, {mention});
  }

};

/// W[a, b] straight from the library, to check that the CLI passes everything on.
shellnewton::EnergyTerms library_energy(const std::string& a, const std::string& b,
                                        const shellnewton::Material& material) {
  const shellnewton::Mesh undeformed = shellnewton::read_mesh(a);
  const shellnewton::Mesh deformed = shellnewton::read_mesh(b);
  const shellnewton::Topology topology = shellnewton::build_topology(
      undeformed.faces, static_cast<int>(undeformed.vertices.rows()), a);
  return shellnewton::deformation_energy(topology, material, undeformed.vertices, deformed.vertices);
}

TEST_F(CliTest, EnergyJsonHasTheTermsAndTheTotal) {
  const json out = run_json({"energy", "--undeformed", square, "--deformed", square_bent});
  for (const char* key : {"membrane", "bending", "total", "eta", "lambda", "mu"})
    ASSERT_TRUE(out.contains(key) && out[key].is_number()) << key << " in " << out.dump();
  const double membrane = out["membrane"], bending = out["bending"], total = out["total"];
  EXPECT_EQ(out["eta"].get<double>(), 1e-3);
  EXPECT_EQ(out["lambda"].get<double>(), 1.0);
  EXPECT_EQ(out["mu"].get<double>(), 1.0);
  EXPECT_EQ(out["vertices"].get<int>(), 5);
  EXPECT_EQ(out["faces"].get<int>(), 4);
  // Lifting the centre stretches and bends the square.
  EXPECT_GT(membrane, 0.0);
  EXPECT_GT(bending, 0.0);
  EXPECT_DOUBLE_EQ(total, membrane + 1e-3 * bending);

  // Full precision: the JSON numbers are the library's doubles exactly.
  const shellnewton::EnergyTerms expected = library_energy(square, square_bent, shellnewton::Material{});
  EXPECT_TRUE(same(membrane, expected.membrane));
  EXPECT_TRUE(same(bending, expected.bending));
}

TEST_F(CliTest, EnergyPassesTheMaterialOn) {
  const json out = run_json({"energy", "--undeformed", square, "--deformed", square_bent, "--eta", "0.25",
                             "--lambda", "2", "--mu", "3.5"});
  shellnewton::Material material;
  material.eta = 0.25;
  material.lambda = 2;
  material.mu = 3.5;
  const shellnewton::EnergyTerms expected = library_energy(square, square_bent, material);
  EXPECT_EQ(out.value("eta", 0.0), 0.25);
  EXPECT_EQ(out.value("lambda", 0.0), 2.0);
  EXPECT_EQ(out.value("mu", 0.0), 3.5);
  EXPECT_TRUE(same(out.value("membrane", -1.0), expected.membrane));
  EXPECT_TRUE(same(out.value("bending", -1.0), expected.bending));
  EXPECT_DOUBLE_EQ(out.value("total", -1.0), expected.membrane + 0.25 * expected.bending);
  // Different Lamé constants give a different membrane energy than the defaults.
  EXPECT_NE(out.value("membrane", -1.0), library_energy(square, square_bent, shellnewton::Material{}).membrane);
}

TEST_F(CliTest, EnergyTextPrintsTheSameValuesAtFullPrecision) {
  const json expected = run_json({"energy", "--undeformed", finger0, "--deformed", finger1, "--eta", "1e-4"});
  const Result text = run({"energy", "--undeformed", finger0, "--deformed", finger1, "--eta", "1e-4"});
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_EQ(text.err, "");
  std::istringstream lines(text.out);
  std::string line;
  int found = 0;
  while (std::getline(lines, line)) {
    const auto colon = line.find(": ");
    ASSERT_NE(colon, std::string::npos) << line;
    const std::string key = line.substr(0, colon);
    const double value = std::strtod(line.c_str() + colon + 2, nullptr);
    ASSERT_TRUE(expected.contains(key)) << key;
    EXPECT_TRUE(same(value, expected[key].get<double>())) << line;
    ++found;
  }
  EXPECT_EQ(found, 4);  // membrane, bending, eta, total
}

TEST_F(CliTest, EnergyOfAShellWithItselfIsExactlyZero) {
  const json out = run_json({"energy", "--undeformed", finger0, "--deformed", finger0});
  EXPECT_EQ(out.value("membrane", -1.0), 0.0);
  EXPECT_EQ(out.value("bending", -1.0), 0.0);
  EXPECT_EQ(out.value("total", -1.0), 0.0);
  EXPECT_EQ(out.value("vertices", 0), 2046);
  EXPECT_EQ(out.value("faces", 0), 4088);
}

TEST_F(CliTest, PathEnergyOfTwoShellsIsTheirEnergy) {
  const double w = cli_energy(finger0, finger1, {"--eta", "1e-4"});
  EXPECT_GT(w, 0.0);
  const json out = run_json({"path-energy", finger0, finger1, "--eta", "1e-4"});
  EXPECT_EQ(out.value("steps", 0), 1);
  ASSERT_EQ(out["step_energies"].size(), 1u);
  EXPECT_TRUE(same(out["step_energies"][0].get<double>(), w));
  EXPECT_TRUE(same(out.value("path_energy", -1.0), w));
  EXPECT_EQ(out.value("eta", 0.0), 1e-4);
}

TEST_F(CliTest, PathEnergyIsKTimesTheSumOfTheStepEnergies) {
  const double w_ab = cli_energy(square, square_bent);
  const double w_ba = cli_energy(square_bent, square);
  EXPECT_NE(w_ab, w_ba);  // W is not symmetric, so the step order is checked

  const json aab = run_json({"path-energy", square, square, square_bent});
  EXPECT_EQ(aab.value("steps", 0), 2);
  ASSERT_EQ(aab["step_energies"].size(), 2u);
  EXPECT_EQ(aab["step_energies"][0].get<double>(), 0.0);
  EXPECT_TRUE(same(aab["step_energies"][1].get<double>(), w_ab));
  EXPECT_DOUBLE_EQ(aab.value("path_energy", -1.0), 2 * (0.0 + w_ab));

  const json aba = run_json({"path-energy", square, square_bent, square});
  ASSERT_EQ(aba["step_energies"].size(), 2u);
  EXPECT_TRUE(same(aba["step_energies"][0].get<double>(), w_ab));
  EXPECT_TRUE(same(aba["step_energies"][1].get<double>(), w_ba));
  EXPECT_DOUBLE_EQ(aba.value("path_energy", -1.0), 2 * (w_ab + w_ba));
  // The per-step terms add up to the step totals.
  for (std::size_t k = 0; k < 2; ++k)
    EXPECT_DOUBLE_EQ(aba["step_membrane"][k].get<double>() + 1e-3 * aba["step_bending"][k].get<double>(),
                     aba["step_energies"][k].get<double>());
}

TEST_F(CliTest, PathEnergyTextEndsWithThePathEnergy) {
  const json expected = run_json({"path-energy", square, square_bent, square});
  const Result text = run({"path-energy", square, square_bent, square});
  ASSERT_EQ(text.status, 0) << text.err;
  const auto last = text.out.rfind("path_energy: ");
  ASSERT_NE(last, std::string::npos) << text.out;
  EXPECT_TRUE(same(std::strtod(text.out.c_str() + last + 13, nullptr), expected.value("path_energy", -1.0)));
  EXPECT_NE(text.out.find("steps: 2\n"), std::string::npos) << text.out;
}

TEST_F(CliTest, ReadsOffAndObjToo) {
  // square4_bent as OFF and as OBJ gives the energy of the PLY file.
  write_file(temp("bent.off"), square_off("0 0 1"));
  write_file(temp("bent.obj"),
             "v 0 0 1\nv 0.5 0.5 0\nv -0.5 0.5 0\nv -0.5 -0.5 0\nv 0.5 -0.5 0\n"
             "f 1 2 3\nf 1 3 4\nf 1 4 5\nf 1 5 2\n");
  const double w = cli_energy(square, square_bent);
  EXPECT_TRUE(same(cli_energy(square, temp("bent.off")), w));
  EXPECT_TRUE(same(cli_energy(square, temp("bent.obj")), w));
}

TEST_F(CliTest, HelpAndVersion) {
  const Result help = run({"--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("energy"), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("path-energy"), std::string::npos) << help.out;

  const Result energy_help = run({"energy", "--help"});
  EXPECT_EQ(energy_help.status, 0);
  EXPECT_NE(energy_help.out.find("--undeformed"), std::string::npos) << energy_help.out;
  EXPECT_NE(energy_help.out.find("--lambda"), std::string::npos) << energy_help.out;

  const Result version = run({"--version"});
  EXPECT_EQ(version.status, 0);
  EXPECT_EQ(version.out, std::string("shellnewton ") + SHELLNEWTON_VERSION + "\n");
}

TEST_F(CliTest, MissingFile) {
  const std::string missing = temp("no_such_mesh.ply");
  expect_bad_input({"energy", "--undeformed", square, "--deformed", missing}, "no_such_mesh.ply");
  expect_bad_input({"path-energy", missing, square}, "no_such_mesh.ply");
}

TEST_F(CliTest, MalformedFiles) {
  write_file(temp("truncated.ply"),
             "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
             "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n");
  expect_bad_input({"energy", "--undeformed", temp("truncated.ply"), "--deformed", square}, "truncated.ply");

  write_file(temp("garbage.off"), "this is not a mesh\n");
  expect_bad_input({"path-energy", square, temp("garbage.off")}, "garbage.off");

  write_file(temp("index.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  expect_bad_input({"path-energy", temp("index.off"), temp("index.off")}, "index.off");

  write_file(temp("nan.off"), square_off("nan 0 0.5"));
  expect_bad_input({"energy", "--undeformed", square, "--deformed", temp("nan.off")}, "nan.off");
}

TEST_F(CliTest, ConnectivityMismatch) {
  expect_bad_input({"energy", "--undeformed", finger0, "--deformed", plate}, "plate121.ply");
  expect_bad_input({"path-energy", finger0, finger1, plate}, "plate121.ply");
}

TEST_F(CliTest, InvalidMaterial) {
  const std::vector<std::string> pair = {"energy", "--undeformed", square, "--deformed", square_bent};
  auto with = [&](const std::string& option, const std::string& value) {
    std::vector<std::string> args = pair;
    args.push_back(option);
    args.push_back(value);
    return args;
  };
  expect_bad_input(with("--lambda", "0"), "lambda");
  expect_bad_input(with("--mu", "-1"), "mu");
  expect_bad_input(with("--eta", "-1"), "eta");
  expect_bad_input(with("--eta", "nan"), "eta");
  expect_bad_input(with("--mu", "inf"), "mu");
  expect_bad_input(with("--lambda", "two"), "lambda");
  expect_bad_input({"path-energy", square, square_bent, "--eta=-1"}, "eta");
}

TEST_F(CliTest, UsageErrors) {
  expect_bad_input({"energy", "--undeformed", square, "--deformed", square_bent, "--frobnicate"}, "--frobnicate");
  expect_bad_input({"path-energy", square, square_bent, "--frobnicate", "1"}, "--frobnicate");
  expect_bad_input({"energy", "--undeformed", square}, "--deformed");
  expect_bad_input({"energy", "--undeformed", square, "--deformed"}, "--deformed");
  expect_bad_input({"path-energy", square}, "square4.ply");
  expect_bad_input({"path-energy"}, "shells");
  expect_bad_input({"frobnicate"}, "frobnicate");
  expect_bad_input({}, "subcommand");
}

TEST_F(CliTest, CollapsedDeformedTriangle) {
  // Vertex 0 on the segment from vertex 4 to vertex 1: triangle 3 (0 4 1) has zero area.
  write_file(temp("collapsed.off"), square_off("0.5 0 0"));
  expect_bad_input({"energy", "--undeformed", square, "--deformed", temp("collapsed.off")}, "collapsed.off");
  expect_bad_input({"path-energy", square, square_bent, temp("collapsed.off")}, "collapsed.off");
}

TEST_F(CliTest, NearlyCollapsedTriangleHasAFiniteEnergy) {
  // Triangle 3 (0 4 1) passes validation (twice its area is 1e-11, well above
  // round-off): W is finite both ways, huge when the thin triangle is the
  // undeformed one (its inverse Gram matrix is huge), and the path
  // energy is K times the sum of the two steps.
  write_file(temp("thin.off"), square_off("0.49999999999 0 0"));
  const json forward = run_json({"energy", "--undeformed", square, "--deformed", temp("thin.off")});
  const json backward = run_json({"energy", "--undeformed", temp("thin.off"), "--deformed", square});
  const json path = run_json({"path-energy", square, temp("thin.off"), square});
  for (const json* out : {&forward, &backward}) {
    ASSERT_TRUE((*out)["total"].is_number()) << *out;
    EXPECT_TRUE(std::isfinite((*out)["total"].get<double>())) << *out;
    EXPECT_GT((*out)["total"].get<double>(), 0.0) << *out;
  }
  EXPECT_GT(backward["total"].get<double>(), 1e6 * forward["total"].get<double>());
  ASSERT_TRUE(path["path_energy"].is_number()) << path;
  EXPECT_NEAR(path["path_energy"].get<double>(),
              2.0 * (forward["total"].get<double>() + backward["total"].get<double>()),
              1e-12 * path["path_energy"].get<double>());
}

}  // namespace
