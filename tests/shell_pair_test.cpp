// The one-call library entry (shellnewton.h): load_shell_pair checks what the
// command line checks, ShellPair::energy is W of the long way round, and
// solve_path / write_path give the path that solve() and write_solve_output give.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <shellnewton/shellnewton.h>
#include <string>

namespace fs = std::filesystem;

namespace {

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string square = data_dir + "/simple/square4.ply";
const std::string square_bent = data_dir + "/simple/square4_bent.ply";

/// The message of the InputError that `load` throws ("" when it throws none).
template <class Load>
std::string input_error(Load load) {
  try {
    load();
  } catch (const shellnewton::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ShellPairTest, EnergyIsThatOfTheLongWay) {
  const shellnewton::ShellPair pair = shellnewton::load_shell_pair(square, square_bent);
  const shellnewton::Mesh a = shellnewton::read_mesh(square), b = shellnewton::read_mesh(square_bent);
  const shellnewton::Topology topology = shellnewton::build_topology(a.faces, static_cast<int>(a.vertices.rows()), square);
  shellnewton::Material material;
  material.eta = 0.01;
  const shellnewton::EnergyTerms expected = shellnewton::deformation_energy(topology, material, a.vertices, b.vertices);
  EXPECT_GT(expected.total(material.eta), 0.0);
  EXPECT_EQ(pair.energy(material), expected.total(material.eta));
  EXPECT_EQ(pair.energy_terms(material).bending, expected.bending);
  EXPECT_EQ(pair.start, a.vertices);
  EXPECT_EQ(pair.end, b.vertices);
  EXPECT_TRUE(pair.fixed_vertices.empty());
  material.lambda = 0;
  EXPECT_NE(input_error([&] { pair.energy(material); }).find("lambda"), std::string::npos);
}

TEST(ShellPairTest, BadInputNamesTheFile) {
  const std::string other = data_dir + "/simple/double_square.ply";
  EXPECT_NE(input_error([&] { shellnewton::load_shell_pair(square, other); }).find("double_square.ply"),
            std::string::npos);
  EXPECT_NE(input_error([&] { shellnewton::load_shell_pair(square, "missing.ply"); }).find("missing.ply"),
            std::string::npos);
  const fs::path fixed = fs::temp_directory_path() / ("shell_pair_fixed_" + std::to_string(::getpid()) + ".txt");
  std::ofstream(fixed) << "0\n7\n";  // square4 has 5 vertices
  const std::string message = input_error([&] { shellnewton::load_shell_pair(square, square_bent, fixed.string()); });
  fs::remove(fixed);
  EXPECT_NE(message.find(fixed.filename().string()), std::string::npos) << message;
}

TEST(ShellPairTest, SolvePathGivesTheGeodesicAndWritesIt) {
  const fs::path fixed = fs::temp_directory_path() / ("shell_pair_fixed_ok_" + std::to_string(::getpid()) + ".txt");
  std::ofstream(fixed) << "# one corner\n1\n";
  const shellnewton::ShellPair pair = shellnewton::load_shell_pair(square, square_bent, fixed.string());
  fs::remove(fixed);
  ASSERT_EQ(pair.fixed_vertices, std::vector<int>{1});
  shellnewton::Material material;
  const shellnewton::PathSolution path = shellnewton::solve_path(pair, 3, material);
  ASSERT_TRUE(path.summary.converged()) << path.summary.message;

  // The same as the steps one by one.
  shellnewton::PathEnergy energy = pair.path_energy(3, material);
  Eigen::VectorXd x = energy.linear_interpolation();
  const shellnewton::SolverSummary summary = shellnewton::solve(energy, {}, x);
  EXPECT_EQ(path.unknowns, x);
  EXPECT_EQ(path.summary.path_energy, summary.path_energy);
  const std::vector<shellnewton::Vertices> shells = path.shells();
  ASSERT_EQ(shells.size(), 4u);
  EXPECT_EQ(shells.front(), pair.start);
  EXPECT_EQ(shells.back(), pair.end);
  EXPECT_LT(path.summary.path_energy, energy.energy(energy.linear_interpolation()));

  const fs::path out = fs::temp_directory_path() / ("shell_pair_out_" + std::to_string(::getpid()));
  fs::remove_all(out);
  shellnewton::write_path(out.string(), pair, path);
  for (const char* file : {"shell_000.ply", "shell_003.ply", "shell_003.vtp", "path.pvd", "report.json"})
    EXPECT_TRUE(fs::exists(out / file)) << file;
  std::ifstream report(out / "report.json");
  const std::string text((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("square4_bent.ply"), std::string::npos);
  fs::remove_all(out);
}

}  // namespace
