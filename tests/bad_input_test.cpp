// Broken input through every entry point of the `shellnewton` executable,
// as a table: each bad file (generated here from the square of four
// triangles, data/simple/square4.ply) is given to each entry point that reads
// a mesh, and each bad parameter to the commands that take it. Every run must
// exit with status 1, print nothing on stdout and one line on stderr
// ("shellnewton: ..." naming the file or the parameter and the problem), and
// leave the output folder of an earlier good run exactly as it was.
//
// A new entry point that reads meshes is one line in entry_points(); a new
// broken file is one line in bad_meshes().

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <shellnewton/mesh.h>
#include <tuple>

#include "cli_support.h"

namespace {

namespace fs = std::filesystem;
using shellnewton::test_support::read_file;
using shellnewton::test_support::Result;
using shellnewton::test_support::write_file;

const std::string data_dir = SHELLNEWTON_DATA_DIR;
const std::string square = data_dir + "/simple/square4.ply";
const std::string square_bent = data_dir + "/simple/square4_bent.ply";

// ---------------------------------------------------------------------------
// The square of four triangles around vertex 0, in every format, and its
// corruptions.

const char* const kVertices[] = {"0 0 0", "0.5 0.5 0", "-0.5 0.5 0", "-0.5 -0.5 0", "0.5 -0.5 0"};
const char* const kFaces[] = {"0 1 2", "0 2 3", "0 3 4", "0 4 1"};

struct MeshText {
  std::vector<std::string> vertices{std::begin(kVertices), std::end(kVertices)};
  std::vector<std::string> faces{std::begin(kFaces), std::end(kFaces)};
};

MeshText with_vertex(int v, const std::string& coordinates) {
  MeshText m;
  m.vertices[static_cast<std::size_t>(v)] = coordinates;
  return m;
}

MeshText with_face(int f, const std::string& corners) {
  MeshText m;
  m.faces[static_cast<std::size_t>(f)] = corners;
  return m;
}

MeshText with_extra_face(const std::string& corners) {
  MeshText m;
  m.faces.push_back(corners);
  return m;
}

std::string ply_ascii(const MeshText& m) {
  std::string text = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(m.vertices.size()) +
                     "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
                     std::to_string(m.faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices) text += v + "\n";
  for (const auto& f : m.faces) text += "3 " + f + "\n";
  return text;
}

std::string off(const MeshText& m) {
  std::string text = "OFF\n" + std::to_string(m.vertices.size()) + " " + std::to_string(m.faces.size()) + " 0\n";
  for (const auto& v : m.vertices) text += v + "\n";
  for (const auto& f : m.faces) text += "3 " + f + "\n";
  return text;
}

/// OBJ indices are one-based: `faces` are given as written in the file.
std::string obj(const std::vector<std::string>& vertices, const std::vector<std::string>& faces) {
  std::string text;
  for (const auto& v : vertices) text += "v " + v + "\n";
  for (const auto& f : faces) text += "f " + f + "\n";
  return text;
}

const std::vector<std::string> kObjFaces = {"1 2 3", "1 3 4", "1 4 5", "1 5 2"};

template <class T>
void append(std::string& bytes, T value) {
  char raw[sizeof value];
  std::memcpy(raw, &value, sizeof value);
  bytes.append(raw, sizeof value);
}

/// Binary little-endian PLY of the square; `vertex_count`, `face_count` and
/// the type names are what the header declares (the data is the square's).
std::string ply_binary(long vertex_count = 5, long face_count = 4, const std::string& coordinate_type = "double",
                       const std::string& list_types = "uchar int") {
  std::string bytes = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(vertex_count) +
                      "\nproperty " + coordinate_type + " x\nproperty " + coordinate_type + " y\nproperty " +
                      coordinate_type + " z\nelement face " + std::to_string(face_count) + "\nproperty list " +
                      list_types + " vertex_indices\nend_header\n";
  const double xyz[5][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {-0.5, 0.5, 0}, {-0.5, -0.5, 0}, {0.5, -0.5, 0}};
  const std::int32_t faces[4][3] = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}};
  for (const auto& v : xyz)
    for (double c : v) append(bytes, c);
  for (const auto& f : faces) {
    append(bytes, std::uint8_t{3});
    for (std::int32_t i : f) append(bytes, i);
  }
  return bytes;
}

std::string garbage(std::size_t size) {
  std::string bytes;
  std::uint32_t state = 12345u;
  for (std::size_t i = 0; i < size; ++i) {
    state = state * 1664525u + 1013904223u;  // a fixed LCG: the same bytes every run
    bytes += static_cast<char>(state >> 24);
  }
  return bytes;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  return text.replace(text.find(from), from.size(), to);
}

struct BadMesh {
  std::string file;                  // its name in the test folder (the extension picks the reader)
  std::string contents;
  std::vector<std::string> problem;  // words the one-line message must contain, besides the file name
};

std::vector<BadMesh> bad_meshes() {
  const std::string good_binary = ply_binary();
  const std::string header_end = "end_header\n";
  const std::size_t data_start = good_binary.find(header_end) + header_end.size();
  return {
      // Empty, truncated, garbage.
      {"empty.ply", "", {"file is empty"}},
      {"empty.obj", "", {"file is empty"}},
      {"empty.off", "", {"file is empty"}},
      {"whitespace.obj", "\n\n  \n", {"no vertices"}},
      {"truncated_header.ply", "ply\nformat ascii 1.0\nelement vertex 5\n", {"no 'end_header'"}},
      {"truncated_ascii.ply", ply_ascii(MeshText{}).substr(0, ply_ascii(MeshText{}).size() - 12), {"end of file"}},
      {"truncated_binary.ply", good_binary.substr(0, good_binary.size() - 7), {"end of file"}},
      {"header_only_binary.ply", good_binary.substr(0, data_start), {"more than its data can hold"}},
      {"truncated.off", off(MeshText{}).substr(0, off(MeshText{}).size() - 8), {"end of file"}},
      {"truncated.obj", obj({kVertices[0], kVertices[1], kVertices[2]}, kObjFaces), {"out of range"}},
      {"garbage.ply", garbage(300), {"not a PLY file"}},
      {"garbage.obj", garbage(300), {"no vertices"}},
      {"garbage.off", garbage(300), {"not an OFF file"}},
      {"garbage_after_header.ply", good_binary.substr(0, data_start) + garbage(200), {"face"}},
      {"not_a_mesh.stl", "solid x\nendsolid x\n", {"unknown mesh file extension"}},
      // Binary PLY whose header does not fit its data.
      {"binary_more_vertices.ply", ply_binary(6, 4), {"face 0 has 0 vertices", "only triangles"}},
      {"binary_fewer_vertices.ply", ply_binary(4, 4), {"only triangles"}},
      {"binary_more_faces.ply", ply_binary(5, 5), {"end of file"}},
      {"binary_fewer_faces.ply", ply_binary(5, 3), {"unexpected data after the last element"}},
      {"binary_huge_count.ply", ply_binary(4000000000L, 4), {"more than its data can hold"}},
      {"binary_negative_count.ply", ply_binary(-5, 4), {"element"}},
      {"binary_float_coordinates.ply", ply_binary(5, 4, "float"), {"only triangles"}},
      {"binary_unknown_type.ply", ply_binary(5, 4, "quadruple"), {"unsupported PLY property"}},
      {"binary_float_indices.ply", ply_binary(5, 4, "double", "uchar float"), {"not a list of integers"}},
      {"unknown_format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", {"unknown PLY format"}},
      {"no_faces_element.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\n"
       "end_header\n0 0 0\n",
       {"no 'face' element"}},
      // Faces.
      {"index_too_large.ply", ply_ascii(with_face(2, "0 3 7")), {"vertex 7", "out of range"}},
      {"index_negative.off", off(with_face(1, "0 -1 3")), {"-1"}},
      {"index_zero.obj", obj({std::begin(kVertices), std::end(kVertices)}, {"0 2 3", "1 3 4", "1 4 5", "1 5 2"}),
       {"vertex reference"}},
      {"index_too_large.obj", obj({std::begin(kVertices), std::end(kVertices)}, {"1 2 9", "1 3 4", "1 4 5", "1 5 2"}),
       {"out of range"}},
      {"quad.off", replaced(off(MeshText{}), "3 0 1 2\n", "4 0 1 2 3\n"), {"has 4 vertices", "only triangles"}},
      {"quad.ply", replaced(ply_ascii(MeshText{}), "3 0 1 2\n", "4 0 1 2 3\n"), {"has 4 vertices", "only triangles"}},
      {"quad.obj", replaced(obj({std::begin(kVertices), std::end(kVertices)}, kObjFaces), "f 1 2 3", "f 1 2 3 4"),
       {"has 4 vertices", "only triangles"}},
      {"repeated_corner.ply", ply_ascii(with_face(0, "0 1 1")), {"face 0"}},
      {"non_manifold.ply",
       ply_ascii([] {  // edge 0-1 in a third face, out of the plane
         MeshText m = with_extra_face("1 0 5");
         m.vertices.push_back("0.2 0.3 1");
         return m;
       }()),
       {"non-manifold"}},
      {"flipped_face.off", off(with_face(1, "0 3 2")), {"inconsistent orientation"}},
      {"duplicate_face.ply", ply_ascii(with_extra_face("1 2 0")), {"duplicate faces"}},
      {"isolated_vertex.ply",
       [] {
         MeshText m;
         m.vertices.push_back("3 3 3");
         return ply_ascii(m);
       }(),
       {"vertex 5 belongs to no face"}},
      // Coordinates.
      {"nan.ply", ply_ascii(with_vertex(2, "-0.5 nan 0")), {"vertex 2", "non-finite"}},
      {"inf.off", off(with_vertex(3, "-0.5 -0.5 inf")), {"vertex 3", "non-finite"}},
      {"overflowing_number.obj",
       obj({kVertices[0], "1e999 0.5 0", kVertices[2], kVertices[3], kVertices[4]}, kObjFaces), {"1e999"}},
      {"huge.ply", ply_ascii(with_vertex(1, "0.5e200 0.5 0")), {"coordinates too large"}},
      {"tiny.ply",
       ply_ascii([] {
         MeshText m;
         m.vertices = {"0 0 0", "0.5e-60 0.5e-60 0", "-0.5e-60 0.5e-60 0", "-0.5e-60 -0.5e-60 0", "0.5e-60 -0.5e-60 0"};
         return m;
       }()),
       {"too small"}},
      {"zero_area.off", off(with_vertex(0, "0.5 0 0")), {"face 3", "degenerate"}},
      {"all_on_a_line.ply",
       ply_ascii([] {
         MeshText m;
         m.vertices = {"0 0 0", "1 0 0", "2 0 0", "3 0 0", "4 0 0"};
         return m;
       }()),
       {"degenerate"}},
      {"not_a_number.ply", ply_ascii(with_vertex(4, "0.5 -0.5 zero")), {"'zero' is not a valid"}},
      // Valid alone, but not the square's connectivity.
      {"other_size.ply", read_file(data_dir + "/plate/plate121.ply"), {"connectivity differs", "vertices instead of"}},
      {"other_faces.ply",
       ply_ascii([] {
         MeshText m;
         m.faces = {"0 2 3", "0 3 4", "0 4 1", "0 1 2"};
         return m;
       }()),
       {"connectivity differs", "face 0"}},
  };
}

// ---------------------------------------------------------------------------
// The entry points.

class BadInputTest : public shellnewton::test_support::CliFixture {
 public:
  fs::path temp(const std::string& name) const { return dir_ / name; }
  std::string out() const { return temp("out").string(); }

  /// A scene in the test folder with these lines.
  std::string scene(const std::string& name, const std::string& lines) const {
    write_file(temp(name), lines);
    return temp(name).string();
  }

 protected:
  /// The folder of a good run, to check that bad runs leave it alone.
  void write_earlier_output() {
    const Result good =
        run({"solve", "--start", square, "--end", square_bent, "--steps", "2", "--quiet", "--out", out()});
    ASSERT_EQ(good.status, 0) << good.err;
    earlier_ = snapshot();
    ASSERT_EQ(earlier_.size(), 8u);  // 3 shells as .ply and .vtp, path.pvd, report.json
  }

  std::map<std::string, std::string> snapshot() const {
    std::map<std::string, std::string> files;
    if (fs::exists(out()))
      for (const auto& entry : fs::directory_iterator(out())) files[entry.path().filename().string()] = read_file(entry);
    return files;
  }

  /// Bad input: status 1, nothing on stdout, one line naming every `mention`,
  /// the earlier output untouched.
  void expect_bad_input(const std::vector<std::string>& args, const std::vector<std::string>& mentions) {
    SCOPED_TRACE(::testing::PrintToString(args));
    expect_bad_input_result(run(args), mentions);
    EXPECT_EQ(snapshot(), earlier_);
    ++cases_;
  }

  void print_count(const std::string& what) const { std::printf("%s: %d cases\n", what.c_str(), cases_); }

  std::map<std::string, std::string> earlier_;
  int cases_ = 0;
};

using Args = std::vector<std::string>;

/// An entry point that reads a mesh: the arguments that give it `bad`, with good partners.
struct EntryPoint {
  std::string name;
  std::function<Args(const BadInputTest&, const std::string& bad)> args;
};

std::vector<EntryPoint> entry_points() {
  return {
      {"energy --undeformed",
       [](const BadInputTest&, const std::string& bad) -> Args {
         return {"energy", "--undeformed", bad, "--deformed", square};
       }},
      {"energy --deformed",
       [](const BadInputTest&, const std::string& bad) -> Args {
         return {"energy", "--undeformed", square, "--deformed", bad};
       }},
      {"path-energy",
       [](const BadInputTest&, const std::string& bad) -> Args { return {"path-energy", square, bad, square_bent}; }},
      {"solve --start",
       [](const BadInputTest& t, const std::string& bad) -> Args {
         return {"solve", "--start", bad, "--end", square_bent, "--out", t.out()};
       }},
      {"solve --end",
       [](const BadInputTest& t, const std::string& bad) -> Args {
         return {"solve", "--start", square, "--end", bad, "--quiet", "--out", t.out()};
       }},
      {"scene start",
       [](const BadInputTest& t, const std::string& bad) -> Args {
         return {t.scene("start.toml", "start = \"" + bad + "\"\nend = \"" + square_bent + "\"\nout = \"" + t.out() +
                                           "\"\n")};
       }},
  };
}

/// A bad parameter or argument: the arguments and the words of the message.
struct BadArguments {
  Args args;
  std::vector<std::string> mentions;
};

std::vector<BadArguments> bad_arguments(const BadInputTest& t) {
  const Args energy = {"energy", "--undeformed", square, "--deformed", square_bent};
  const Args path = {"path-energy", square, square_bent};
  const Args solve = {"solve", "--start", square, "--end", square_bent, "--out", t.out()};
  auto with = [](Args args, const Args& extra) {
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  const std::string ends = "start = \"" + square + "\"\nend = \"" + square_bent + "\"\nout = \"" + t.out() + "\"\n";
  std::vector<BadArguments> cases;
  for (const Args& command : {energy, path, solve}) {
    cases.push_back({with(command, {"--lambda", "0"}), {"lambda"}});
    cases.push_back({with(command, {"--lambda", "-1"}), {"lambda"}});
    cases.push_back({with(command, {"--mu", "nan"}), {"mu"}});
    cases.push_back({with(command, {"--mu", "inf"}), {"mu"}});
    cases.push_back({with(command, {"--eta", "-1e-3"}), {"eta"}});
    cases.push_back({with(command, {"--eta", "1e400"}), {"eta"}});
    cases.push_back({with(command, {"--eta", "ten"}), {"--eta"}});
    cases.push_back({with(command, {"--lambda", "1e308", "--mu", "1e308"}), {"lambda = 1e+308", "too large"}});
    cases.push_back({with(command, {"--frobnicate"}), {"--frobnicate"}});
  }
  cases.push_back({{"energy", "--undeformed", square}, {"--deformed"}});
  cases.push_back({{"path-energy", square}, {"square4.ply"}});
  cases.push_back({{"path-energy", square, t.temp("missing.ply").string()}, {"missing.ply", "does not exist"}});
  cases.push_back({{"path-energy", square, data_dir}, {"unknown mesh file extension"}});
  cases.push_back({{"frobnicate"}, {"frobnicate"}});
  // (option, value, what the message must say besides "--option value" unless that is given)
  for (const auto& [option, value, words] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"--steps", "0", "must be >= 1"},
           {"--steps", "-3", "must be >= 1"},
           {"--steps", "2000000000", "too many"},
           {"--steps", "99999999999", "--steps: expected an integer or auto, got '99999999999'"},
           {"--steps", "2.5", "--steps: expected an integer or auto, got '2.5'"},
           {"--max-iter", "-1", "max-iter"},
           {"--threads", "-2", "threads"},
           {"--threads", "100000", "at most 1024"},
           {"--gtol", "nan", "gtol"},
           {"--gtol", "inf", "must be finite"},
           {"--start-scale", "0", "start-scale"},
           {"--end-scale", "-1", "end-scale"},
           {"--end-scale", "inf", "end-scale"},
           {"--start-scale", "1e-60", "scaled by 9.9999999999999997e-61: the mesh is too small"},
           {"--start-scale", "1e60", "scaled by 9.9999999999999995e+59: coordinates too large"},
           {"--backend", "simplex", "unknown backend"},
           {"--kinsol-linear-solver", "lu", "unknown kinsol linear solver"},
           {"--kinsol-jacobian", "projected", "unknown kinsol jacobian"},
           {"--second-order-method", "lanczos", "unknown second-order method"},
           {"--ipopt-option", "tol", "NAME=VALUE"},
           {"--memory", "-1", "memory"},
           {"--precondition-every", "-1", "precondition-every"},
           {"--wolfe-c1", "0", "wolfe-c1"},
           {"--wolfe-c2", "1.5", "wolfe-c2"},
           {"--levels", "0", "levels"},
           {"--fixed", "/nonexistent/fixed.txt", "fixed.txt"},
       })
    cases.push_back({with(solve, {option, value}), {words.find(option) != std::string::npos || words.find("scaled") == 0
                                                        ? words
                                                        : option == "--fixed" ? value : option + " " + value,
                                                    words}});
  // The output folder: under a regular file, in /proc, a file itself.
  cases.push_back({{"solve", "--start", square, "--end", square_bent, "--out", "/proc/shellnewton-bad-input"},
                   {"/proc/shellnewton-bad-input"}});
  cases.push_back({{"solve", "--start", square, "--end", square_bent, "--out", square + "/out"}, {"square4.ply/out"}});
  cases.push_back({{"solve", "--start", square, "--end", square_bent, "--out", square}, {"not a directory"}});
  // Scenes.
  const std::vector<std::pair<std::string, std::string>> scenes = {
      {ends + "frobnicate = 1\n", "unknown key 'frobnicate'"},
      {ends + "[solve]\nsteps = 2\n", "unknown key 'solve'"},
      {ends + "steps = \"two\"\n", "steps"},
      {ends + "steps = 0\n", "must be >= 1"},
      {ends + "eta = nan\n", "eta"},
      {ends + "threads = 100000\n", "at most 1024"},
      {ends + "gtol = inf\n", "must be finite"},
      {ends + "steps = \n", "line 4"},
      {ends + "quiet = \"yes\"\n", "quiet"},
      {ends + garbage(100), "scene"},
      {"", "start"},
      {"start = \"" + square + "\"\n", "end"},
      {"start = \"missing.ply\"\nend = \"" + square_bent + "\"\n", "missing.ply"},
      {"start = \"" + square + "\"\nend = \"" + square_bent + "\"\nout = \"/proc/shellnewton-bad-input\"\n", "/proc"},
  };
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const std::string name = "bad_scene_" + std::to_string(i) + ".toml";
    cases.push_back({{t.scene(name, scenes[i].first)}, {name, scenes[i].second}});
  }
  return cases;
}

}  // namespace

TEST_F(BadInputTest, EveryBadMeshThroughEveryEntryPoint) {
  write_earlier_output();
  const std::vector<BadMesh> meshes = bad_meshes();
  const std::vector<EntryPoint> entries = entry_points();
  for (const BadMesh& mesh : meshes) {
    const fs::path file = temp(mesh.file);
    write_file(file, mesh.contents);
    for (const EntryPoint& entry : entries) {
      SCOPED_TRACE(mesh.file + " through " + entry.name);
      std::vector<std::string> mentions = mesh.problem;
      mentions.push_back(mesh.file);
      expect_bad_input(entry.args(*this, file.string()), mentions);
    }
  }
  print_count(std::to_string(meshes.size()) + " bad meshes through " + std::to_string(entries.size()) +
              " entry points");
  EXPECT_EQ(cases_, static_cast<int>(meshes.size() * entries.size()));
}

TEST_F(BadInputTest, EveryBadParameter) {
  write_earlier_output();
  const std::vector<BadArguments> cases = bad_arguments(*this);
  for (const BadArguments& c : cases) expect_bad_input(c.args, c.mentions);
  print_count("bad parameters, arguments and scenes");
  EXPECT_EQ(cases_, static_cast<int>(cases.size()));
}

// Not bad input: a start shell equal to the end shell is the constant path,
// a minimum of E = 0 that every backend reports converged at once.
TEST_F(BadInputTest, StartEqualToEndIsAConvergedZeroEnergyPath) {
  for (const char* backend : {"newton", "newton-cg", "kinsol", "ipopt", "dfp", "lbfgs"}) {
    SCOPED_TRACE(backend);
    const fs::path folder = temp(backend);
    const Result result = run({"solve", "--start", square_bent, "--end", square_bent, "--steps", "3", "--backend",
                               backend, "--gtol", "0", "--quiet", "--out", folder.string()});
    EXPECT_EQ(result.status, 0) << result.err;
    EXPECT_EQ(result.err, "");
    const std::string report = read_file(folder / "report.json");
    EXPECT_NE(report.find("\"status\": \"converged\""), std::string::npos) << report;
    EXPECT_NE(report.find("\"iterations\": 0,"), std::string::npos) << report;
    EXPECT_NE(report.find("\"path_energy\": 0.0,"), std::string::npos) << report;
    const shellnewton::Vertices expected = shellnewton::read_mesh(square_bent).vertices;
    for (int k = 0; k <= 3; ++k) {
      const fs::path shell = folder / ("shell_00" + std::to_string(k) + ".ply");
      EXPECT_EQ(shellnewton::read_mesh(shell.string()).vertices, expected) << shell;
    }
  }
}
