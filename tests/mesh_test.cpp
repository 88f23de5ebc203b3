// Tests of the mesh layer: reading and writing, topology, validation and
// fixed-vertex files. Bad input files are generated into a temporary directory.

#include <gtest/gtest.h>
#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

namespace shellnewton {
namespace {

namespace fs = std::filesystem;

std::string data_file(const std::string& relative) { return std::string(SHELLNEWTON_DATA_DIR) + "/" + relative; }

/// Runs `action` and expects an InputError with a one-line message that starts
/// with "<name>: " and contains `keyword`. Returns the message.
std::string expect_input_error(const std::function<void()>& action, const std::string& name,
                               const std::string& keyword) {
  try {
    action();
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_EQ(message.rfind(name + ": ", 0), 0u) << "does not start with the name: " << message;
    EXPECT_NE(message.find(keyword), std::string::npos) << "no '" << keyword << "' in: " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "not one line: " << message;
    return message;
  }
  ADD_FAILURE() << "no InputError thrown (expected one about '" << keyword << "')";
  return "";
}

/// Appends `value` in the given byte order, whatever the host's.
template <typename T>
void append(std::string& out, T value, bool big_endian = false) {
  std::uint64_t bits = 0;
  if constexpr (std::is_floating_point_v<T>) {
    std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t> raw;
    std::memcpy(&raw, &value, sizeof raw);
    bits = raw;
  } else {
    bits = static_cast<std::make_unsigned_t<T>>(value);
  }
  for (std::size_t i = 0; i < sizeof(T); ++i)
    out += static_cast<char>((bits >> (8 * (big_endian ? sizeof(T) - 1 - i : i))) & 0xff);
}

/// Reads a little-endian `T` at `pos` and advances it.
template <typename T>
T take(const std::string& bytes, std::size_t& pos) {
  std::uint64_t bits = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i)
    bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes.at(pos + i))) << (8 * i);
  pos += sizeof(T);
  T value;
  if constexpr (std::is_floating_point_v<T>) {
    std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t> raw = bits;
    std::memcpy(&value, &raw, sizeof value);
  } else {
    value = static_cast<T>(bits);
  }
  return value;
}

/// Two triangles sharing edge (1, 2), with coordinates that a float or a
/// 6-digit text format would not keep.
Mesh sample_mesh() {
  Mesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << 0.1, 1.0 / 3.0, -2.5e-7,      //
      12345.678901234567, -0.2, 1e-300,          //
      -1.0 / 7.0, 2.0 / 3.0, 3.141592653589793,  //
      0.7, 0.9, -1e5;
  mesh.faces.resize(2, 3);
  mesh.faces << 0, 1, 2,  //
      2, 1, 3;
  return mesh;
}

std::string exact(double value) {
  std::ostringstream out;
  out.precision(std::numeric_limits<double>::max_digits10);
  out << value;
  return out.str();
}

/// An ASCII PLY file with the given coordinate type and body lines.
std::string ascii_ply(const std::string& type, int num_vertices, int num_faces, const std::string& body) {
  return "ply\nformat ascii 1.0\nelement vertex " + std::to_string(num_vertices) + "\nproperty " + type +
         " x\nproperty " + type + " y\nproperty " + type + " z\nelement face " + std::to_string(num_faces) +
         "\nproperty list uchar int vertex_indices\nend_header\n" + body;
}

const char* const kTetrahedronVertices = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";

/// A fresh directory per test for generated files.
class MeshFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("shellnewton_mesh_test_" + std::string(info->test_suite_name()) + "_" +
                                        info->name() + "_" + std::to_string(std::random_device{}()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& content) const {
    std::ofstream(path(name), std::ios::binary) << content;
    return path(name);
  }
  static std::string read_bytes(const std::string& file) {
    std::ifstream in(file, std::ios::binary);
    std::ostringstream content;
    content << in.rdbuf();
    return content.str();
  }

  fs::path dir_;
};

using MeshRead = MeshFiles;
using MeshWrite = MeshFiles;
using MeshReadError = MeshFiles;
using MeshTopologyError = MeshFiles;
using MeshValidate = MeshFiles;
using MeshFixedVertices = MeshFiles;

void expect_same_mesh(const Mesh& expected, const Mesh& actual) {
  ASSERT_EQ(actual.vertices.rows(), expected.vertices.rows());
  ASSERT_EQ(actual.faces.rows(), expected.faces.rows());
  for (Eigen::Index v = 0; v < expected.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(actual.vertices(v, k), expected.vertices(v, k)) << "vertex " << v;
  EXPECT_EQ(actual.faces, expected.faces);
}

// ---------------------------------------------------------------------------------------------
// Reading good files

TEST_F(MeshRead, BundledSquareIsReadExactly) {
  const Mesh mesh = read_mesh(data_file("simple/square4.ply"));
  Mesh expected;
  expected.vertices.resize(5, 3);
  expected.vertices << 0, 0, 0, 0.5, 0.5, 0, -0.5, 0.5, 0, -0.5, -0.5, 0, 0.5, -0.5, 0;
  expected.faces.resize(4, 3);
  expected.faces << 0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 1;
  expect_same_mesh(expected, mesh);
}

TEST_F(MeshRead, AsciiPlyFloatIsRoundedToFloatButDoubleIsNot) {
  const std::string body = "0.1 0.2 0.3\n1 0 0\n0 1 0\n3 0 1 2\n";
  const Mesh as_float = read_mesh(write("float.ply", ascii_ply("float", 3, 1, body)));
  const Mesh as_double = read_mesh(write("double.ply", ascii_ply("double", 3, 1, body)));
  EXPECT_EQ(as_float.vertices(0, 0), static_cast<double>(0.1f));
  EXPECT_EQ(as_float.vertices(0, 2), static_cast<double>(0.3f));
  EXPECT_EQ(as_double.vertices(0, 0), 0.1);
  EXPECT_EQ(as_double.vertices(0, 2), 0.3);
}

TEST_F(MeshRead, ObjRoundTripIsExact) {
  const Mesh mesh = sample_mesh();
  std::string text = "# sample\nmtllib none.mtl\no sample\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    text += "v " + exact(mesh.vertices(v, 0)) + " " + exact(mesh.vertices(v, 1)) + " " + exact(mesh.vertices(v, 2)) +
            "\nvt 0.5 0.5\nvn 0 0 1\n";
  text += "s off\nf 1/1/1 2/2/2 3/3/3  # first\n";
  text += "f -2//2 -3//3 -1\n";  // relative: vertices 2, 1, 3 (zero-based), i.e. the second face
  expect_same_mesh(mesh, read_mesh(write("sample.obj", text)));
}

TEST_F(MeshRead, OffRoundTripIsExact) {
  const Mesh mesh = sample_mesh();
  // Comments, the counts on their own line, CRLF line ends, colours after a face.
  std::string text = "OFF\r\n# sample\r\n4 2 5\r\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    text += exact(mesh.vertices(v, 0)) + " " + exact(mesh.vertices(v, 1)) + " " + exact(mesh.vertices(v, 2)) + "\r\n";
  text += "3 0 1 2 255 0 0\r\n\r\n3 2 1 3\r\n";
  expect_same_mesh(mesh, read_mesh(write("sample.off", text)));
  // The counts may also follow the keyword.
  expect_same_mesh(mesh, read_mesh(write("inline.OFF", "OFF 4 2 0\n" + text.substr(text.find("\r\n4 2 5\r\n") + 9))));
}

TEST_F(MeshRead, AsciiPlyRoundTripIsExactAndSkipsOtherData) {
  const Mesh mesh = sample_mesh();
  std::string text =
      "ply\nformat ascii 1.0\ncomment other data\nelement vertex 4\nproperty double x\nproperty float nx\n"
      "property double y\nproperty double z\nproperty list uchar int tags\nelement face 2\n"
      "property uchar flag\nproperty list uchar int vertex_indices\nproperty double w\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    text += exact(mesh.vertices(v, 0)) + " 0.5 " + exact(mesh.vertices(v, 1)) + " " + exact(mesh.vertices(v, 2)) +
            " 2 7 8\n";
  text += "1 3 0 1 2 0.25\n0 3 2 1 3 -1\n0 1\n";
  expect_same_mesh(mesh, read_mesh(write("sample.ply", text)));
}

TEST_F(MeshRead, BinaryBigEndianPlyIsRead) {
  // float coordinates, "vertex_index" with uint indices, an extra scalar and an extra element.
  std::string bytes =
      "ply\r\nformat binary_big_endian 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
      "property float z\r\nproperty short flags\r\nelement face 1\r\nproperty list uchar uint vertex_index\r\n"
      "element extra 1\r\nproperty double value\r\nend_header\r\n";
  const float coordinates[] = {0.1f, -2.5f, 3.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f};
  for (int v = 0; v < 3; ++v) {
    for (int k = 0; k < 3; ++k) append(bytes, coordinates[3 * v + k], true);
    append<std::int16_t>(bytes, -3, true);
  }
  append<std::uint8_t>(bytes, 3, true);
  for (std::uint32_t index : {2u, 0u, 1u}) append(bytes, index, true);
  append(bytes, 42.0, true);

  const Mesh mesh = read_mesh(write("big.ply", bytes));
  ASSERT_EQ(mesh.vertices.rows(), 3);
  for (int v = 0; v < 3; ++v)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(mesh.vertices(v, k), static_cast<double>(coordinates[3 * v + k]));
  ASSERT_EQ(mesh.faces.rows(), 1);
  EXPECT_EQ(mesh.faces.row(0), Eigen::RowVector3i(2, 0, 1));
}

// ---------------------------------------------------------------------------------------------
// Writing

TEST_F(MeshWrite, BinaryPlyRoundTripIsExact) {
  Mesh mesh = sample_mesh();
  mesh.vertices(3, 0) = std::numeric_limits<double>::denorm_min();
  mesh.vertices(3, 1) = -std::numeric_limits<double>::max();
  const std::string file = path("out.ply");
  write_ply(file, mesh);
  expect_same_mesh(mesh, read_mesh(file));
  const std::string bytes = read_bytes(file);
  EXPECT_EQ(bytes.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(bytes.find("\nproperty double x\nproperty double y\nproperty double z\n"), std::string::npos);
}

TEST_F(MeshWrite, WrittenFacePropertiesAreInTheFile) {
  const Mesh mesh = sample_mesh();
  Eigen::VectorXd w_mem(2), det_a(2);
  w_mem << 0.125, -1.0 / 3.0;
  det_a << 1e-300, 7.0;
  const std::string file = path("props.ply");
  write_ply(file, mesh, {{"w_mem", w_mem}, {"det_a", det_a}});

  // Parse the file here, independently of read_mesh.
  const std::string bytes = read_bytes(file);
  const std::size_t end = bytes.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  std::vector<std::string> header;
  std::istringstream lines(bytes.substr(0, end));
  for (std::string line; std::getline(lines, line);)
    if (line.rfind("comment", 0) != 0) header.push_back(line);
  const std::vector<std::string> expected_header = {"ply",
                                                    "format binary_little_endian 1.0",
                                                    "element vertex 4",
                                                    "property double x",
                                                    "property double y",
                                                    "property double z",
                                                    "element face 2",
                                                    "property list uchar int vertex_indices",
                                                    "property double w_mem",
                                                    "property double det_a"};
  EXPECT_EQ(header, expected_header);

  std::size_t pos = end + std::string("end_header\n").size();
  for (Eigen::Index v = 0; v < 4; ++v)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(take<double>(bytes, pos), mesh.vertices(v, k));
  for (Eigen::Index f = 0; f < 2; ++f) {
    EXPECT_EQ(take<std::uint8_t>(bytes, pos), 3);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(take<std::int32_t>(bytes, pos), mesh.faces(f, k));
    EXPECT_EQ(take<double>(bytes, pos), w_mem[f]);
    EXPECT_EQ(take<double>(bytes, pos), det_a[f]);
  }
  EXPECT_EQ(pos, bytes.size());
  expect_same_mesh(mesh, read_mesh(file));  // the reader skips the properties
}

TEST_F(MeshWrite, WritePlyReplacesTheFileAndLeavesNoTemporary) {
  const std::string file = path("twice.ply");
  write_ply(file, sample_mesh());
  Mesh second = sample_mesh();
  second.vertices *= 2.0;
  write_ply(file, second);
  expect_same_mesh(second, read_mesh(file));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(MeshWrite, WritePlyRejectsBadPropertiesAndPaths) {
  const Mesh mesh = sample_mesh();
  const std::string file = path("bad.ply");
  expect_input_error(
      [&] {
        write_ply(file, mesh, {{"w_mem", Eigen::VectorXd::Zero(3)}});
      },
      file, "3 values for 2 faces");
  expect_input_error([&] { write_ply(file, mesh, {{"two words", Eigen::VectorXd::Zero(2)}}); }, file, "name");
  expect_input_error([&] { write_ply(file, mesh, {{"float", Eigen::VectorXd::Zero(2)}}); }, file, "name");
  expect_input_error(
      [&] {
        write_ply(file, mesh, {{"a", Eigen::VectorXd::Zero(2)}, {"a", Eigen::VectorXd::Zero(2)}});
      },
      file, "twice");
  Mesh broken = mesh;
  broken.faces(1, 2) = 4;
  expect_input_error([&] { write_ply(file, broken); }, file, "out of range");
  EXPECT_FALSE(fs::exists(file));
  const std::string nowhere = path("missing_dir/out.ply");
  expect_input_error([&] { write_ply(nowhere, mesh); }, nowhere, "cannot open");
}

// ---------------------------------------------------------------------------------------------
// Reading bad files

TEST_F(MeshReadError, MissingEmptyDirectoryAndUnknownExtension) {
  expect_input_error([&] { read_mesh(path("none.ply")); }, path("none.ply"), "does not exist");
  const std::string empty = write("empty.obj", "");
  expect_input_error([&] { read_mesh(empty); }, empty, "empty");
  fs::create_directory(path("folder.ply"));
  expect_input_error([&] { read_mesh(path("folder.ply")); }, path("folder.ply"), "not a regular file");
  const std::string stl = write("mesh.stl", "solid x\nendsolid x\n");
  expect_input_error([&] { read_mesh(stl); }, stl, "extension");
  const std::string none = write("mesh", "v 0 0 0\n");
  expect_input_error([&] { read_mesh(none); }, none, "extension");
}

TEST_F(MeshReadError, MalformedPlyHeaders) {
  const std::string not_ply = write("text.ply", "hello\n");
  expect_input_error([&] { read_mesh(not_ply); }, not_ply, "not a PLY file");
  const std::string no_end = write("noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n");
  expect_input_error([&] { read_mesh(no_end); }, no_end, "end_header");
  const std::string bad_type =
      write("type.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty flot x\nend_header\n");
  expect_input_error([&] { read_mesh(bad_type); }, bad_type, "line 4");
  const std::string no_face = write("noface.ply",
                                    "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                    "property float z\nend_header\n0 0 0\n");
  expect_input_error([&] { read_mesh(no_face); }, no_face, "no 'face' element");
  const std::string no_z = write("noz.ply",
                                 "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                 "element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0\n");
  expect_input_error([&] { read_mesh(no_z); }, no_z, "property z");
}

TEST_F(MeshReadError, TruncatedAndOverlongPly) {
  const std::string truncated =
      write("short.ply", ascii_ply("float", 4, 2, std::string(kTetrahedronVertices) + "3 0 1 2\n"));
  expect_input_error([&] { read_mesh(truncated); }, truncated, "unexpected end of file in face 1");
  const std::string overlong =
      write("long.ply", ascii_ply("float", 4, 1, std::string(kTetrahedronVertices) + "3 0 1 2\n3 0 2 3\n"));
  expect_input_error([&] { read_mesh(overlong); }, overlong, "unexpected data");

  const std::string binary = path("binary.ply");
  write_ply(binary, sample_mesh());
  const std::string bytes = read_bytes(binary);
  const std::string cut = write("cut.ply", bytes.substr(0, bytes.size() - 5));
  expect_input_error([&] { read_mesh(cut); }, cut, "unexpected end of file in face 1");
  const std::string extra = write("extra.ply", bytes + "xy");
  expect_input_error([&] { read_mesh(extra); }, extra, "2 bytes of unexpected data");
  const std::string huge = write("huge.ply", ascii_ply("float", 2000000000, 1, kTetrahedronVertices));
  expect_input_error([&] { read_mesh(huge); }, huge, "more than its data can hold");
}

TEST_F(MeshReadError, NonNumericValuesNameTheLine) {
  const std::string ply = write("nan.ply", ascii_ply("float", 3, 1, "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"));
  expect_input_error([&] { read_mesh(ply); }, ply, "vertex 1 (line 11): 'zero' is not a valid float");
  const std::string obj = write("bad.obj", "v 0 0 0\nv 1 0\n");
  expect_input_error([&] { read_mesh(obj); }, obj, "vertex 1 (line 2) has fewer than three coordinates");
  const std::string off = write("bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 x 2\n");
  expect_input_error([&] { read_mesh(off); }, off, "face 0 (line 6): 'x' is not a vertex index");
}

TEST_F(MeshReadError, QuadsAreRejectedNotSplit) {
  const std::string ply =
      write("quad.ply", ascii_ply("float", 4, 1, std::string(kTetrahedronVertices) + "4 0 1 2 3\n"));
  expect_input_error([&] { read_mesh(ply); }, ply, "face 0 (line 14) has 4 vertices, but only triangles are supported");
  const std::string obj = write("quad.obj", std::string("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 2 3 4\n"));
  expect_input_error([&] { read_mesh(obj); }, obj, "face 1 (line 6) has 4 vertices");
  const std::string off = write("quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  expect_input_error([&] { read_mesh(off); }, off, "face 0 (line 7) has 4 vertices");

  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
      "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (double value : {0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0}) append(bytes, value);
  append<std::uint8_t>(bytes, 4);
  for (std::int32_t index : {0, 1, 2, 3}) append(bytes, index);
  const std::string binary = write("quad_binary.ply", bytes);
  expect_input_error([&] { read_mesh(binary); }, binary, "face 0 has 4 vertices");
  const std::string line = write("line.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n");
  expect_input_error([&] { read_mesh(line); }, line, "has 2 vertices");
}

TEST_F(MeshReadError, IndicesOutOfRange) {
  const std::string ply = write("range.ply", ascii_ply("float", 4, 1, std::string(kTetrahedronVertices) + "3 0 1 4\n"));
  expect_input_error([&] { read_mesh(ply); }, ply,
                     "refers to vertex 4, which is out of range: the file has 4 vertices");
  const std::string negative =
      write("negative.ply", ascii_ply("float", 4, 1, std::string(kTetrahedronVertices) + "3 0 -1 2\n"));
  expect_input_error([&] { read_mesh(negative); }, negative, "vertex -1, which is out of range");
  const std::string off = write("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  expect_input_error([&] { read_mesh(off); }, off, "face 0 (line 6) refers to vertex 3, which is out of range");
  const std::string obj = write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  expect_input_error([&] { read_mesh(obj); }, obj, "refers to vertex 4, which is out of range");
  const std::string relative = write("relative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
  expect_input_error([&] { read_mesh(relative); }, relative, "refers to vertex -4, which is out of range");
  const std::string zero = write("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  expect_input_error([&] { read_mesh(zero); }, zero, "'0' is not a valid OBJ vertex reference");
}

TEST_F(MeshReadError, NoVerticesOrNoFaces) {
  const std::string ply = write("nothing.ply", ascii_ply("float", 0, 0, ""));
  expect_input_error([&] { read_mesh(ply); }, ply, "no vertices");
  const std::string obj = write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expect_input_error([&] { read_mesh(obj); }, obj, "no faces");
  const std::string off = write("four.off", "4OFF\n3 1 0\n0 0 0 0\n1 0 0 0\n0 1 0 0\n3 0 1 2\n");
  expect_input_error([&] { read_mesh(off); }, off, "unsupported OFF variant");
  const std::string not_off = write("other.off", "PLY\n");
  expect_input_error([&] { read_mesh(not_off); }, not_off, "not an OFF file");
}

// OpenMesh would "repair" these files silently (duplicating vertices); we keep
// the faces as written, and build_topology names the problem.
TEST_F(MeshTopologyError, BadConnectivityIsKeptAndThenRejectedPrecisely) {
  struct Case {
    const char* faces;
    const char* keyword;
  };
  const Case cases[] = {
      {"3 0 1 2\n3 1 0 3\n3 0 1 4\n", "edge (0, 1) is non-manifold: it is shared by 3 faces (0, 1, 2)"},
      {"3 0 1 2\n3 0 1 3\n3 0 0 0\n", "repeats vertex 0"},
      {"3 0 1 2\n3 0 1 3\n3 1 2 3\n",
       "inconsistent orientation: face 0 (0 1 2) and face 1 (0 1 3) both traverse edge (0, 1) from 0 to 1"},
      {"3 0 1 2\n3 1 2 0\n3 1 3 2\n", "duplicate faces: face 0 (0 1 2) and face 1 (1 2 0)"},
      {"3 0 1 2\n3 0 2 1\n3 1 3 2\n", "duplicate faces: face 0 (0 1 2) and face 1 (0 2 1)"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.faces);
    const std::string file =
        write("bad.ply", ascii_ply("float", 5, 3, std::string(kTetrahedronVertices) + "1 1 1\n" + c.faces));
    const Mesh mesh = read_mesh(file);
    EXPECT_EQ(mesh.vertices.rows(), 5);
    EXPECT_EQ(mesh.faces.rows(), 3);
    expect_input_error([&] { build_topology(mesh.faces, 5, file); }, file, c.keyword);
  }
  Faces out_of_range(1, 3);
  out_of_range << 0, 1, 5;
  expect_input_error([&] { build_topology(out_of_range, 3, "faces"); }, "faces",
                     "face 0 (0 1 5) refers to vertex 5, which is out of range");
}

// ---------------------------------------------------------------------------------------------
// Validation

Mesh triangle(double height, double scale = 1.0) {
  Mesh mesh;
  mesh.vertices.resize(3, 3);
  mesh.vertices << 0, 0, 0, 1, 0, 0, 0.5, height, 0;
  mesh.vertices *= scale;
  mesh.faces.resize(1, 3);
  mesh.faces << 0, 1, 2;
  return mesh;
}

TEST_F(MeshValidate, NonFiniteCoordinatesAreRejected) {
  const std::string obj = write("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  const Mesh with_nan = read_mesh(obj);
  expect_input_error([&] { validate_shell(with_nan, obj); }, obj, "vertex 1 has a non-finite coordinate");
  const std::string ply = write("inf.ply", ascii_ply("double", 3, 1, "0 0 0\n1 0 0\n0 1 -inf\n3 0 1 2\n"));
  const Mesh with_inf = read_mesh(ply);
  expect_input_error([&] { validate_shell(with_inf, ply); }, ply, "vertex 2 has a non-finite coordinate");
}

TEST_F(MeshValidate, DegenerateTrianglesFollowTheRelativeRule) {
  // Twice the area is the height (the longest edge is 1): degenerate iff height <= 1e-12.
  expect_input_error([] { validate_shell(triangle(0.0), "flat"); }, "flat", "face 0 (0 1 2) is degenerate");
  expect_input_error([] { validate_shell(triangle(1e-13), "thin"); }, "thin", "degenerate");
  EXPECT_NO_THROW(validate_shell(triangle(1e-11), "thin"));
  // The rule is relative: the same shapes a million times smaller behave the same.
  expect_input_error([] { validate_shell(triangle(1e-13, 1e-6), "small"); }, "small", "degenerate");
  EXPECT_NO_THROW(validate_shell(triangle(1e-11, 1e-6), "small"));
  Mesh point = triangle(0.0);
  point.vertices.setOnes();
  expect_input_error([&] { validate_shell(point, "point"); }, "point", "degenerate");
  Mesh collinear = triangle(0.0);
  collinear.vertices.row(2) << 2, 0, 0;
  expect_input_error([&] { validate_shell(collinear, "collinear"); }, "collinear", "degenerate");
}

TEST_F(MeshValidate, BadIndicesAndEmptyMeshesAreRejected) {
  Mesh mesh = triangle(1.0);
  mesh.faces(0, 2) = 3;
  expect_input_error([&] { validate_shell(mesh, "m"); }, "m", "out of range");
  mesh.faces.resize(0, 3);
  expect_input_error([&] { validate_shell(mesh, "m"); }, "m", "no faces");
}

TEST(MeshConnectivity, NamesTheDifference) {
  const Mesh a = read_mesh(data_file("simple/square4.ply"));
  Mesh b = a;
  b.vertices *= 3.0;
  EXPECT_NO_THROW(check_same_connectivity(a, "a.ply", b, "b.ply"));
  b.faces.row(1) << 0, 3, 2;
  const std::string message = expect_input_error([&] { check_same_connectivity(a, "a.ply", b, "b.ply"); }, "b.ply",
                                                 "connectivity differs from a.ply");
  EXPECT_NE(message.find("face 1 is (0 2 3) in a.ply but (0 3 2) in b.ply"), std::string::npos) << message;

  const Mesh other = read_mesh(data_file("simple/double_square.ply"));
  expect_input_error([&] { check_same_connectivity(a, "a.ply", other, "c.ply"); }, "c.ply", "9 vertices instead of 5");
  // A cyclic rotation of a face is the same triangle; the double squares differ so in face 8.
  Mesh rotated = b;
  rotated.faces.row(1) << 2, 3, 0;
  EXPECT_NO_THROW(check_same_connectivity(a, "a.ply", rotated, "r.ply"));
  EXPECT_NO_THROW(check_same_connectivity(read_mesh(data_file("simple/double_square.ply")), "s",
                                          read_mesh(data_file("simple/double_square_bent.ply")), "t"));

  Mesh fewer_faces = a;
  fewer_faces.faces.conservativeResize(3, 3);
  expect_input_error([&] { check_same_connectivity(a, "a.ply", fewer_faces, "d.ply"); }, "d.ply",
                     "3 faces instead of 4");
}

// ---------------------------------------------------------------------------------------------
// Topology

/// The topology facts that must hold for any mesh, checked from the definitions.
void expect_consistent(const Topology& topology) {
  const Faces& faces = topology.faces;
  std::vector<int> uses(topology.num_edges(), 0);
  for (int f = 0; f < topology.num_faces(); ++f) {
    for (int i = 0; i < 3; ++i) {
      const int e = topology.face_edges(f, i);
      ASSERT_GE(e, 0);
      ASSERT_LT(e, topology.num_edges());
      ++uses[e];
      const int from = faces(f, (i + 1) % 3);
      const int to = faces(f, (i + 2) % 3);
      EXPECT_EQ(topology.edges(e, 0), std::min(from, to));
      EXPECT_EQ(topology.edges(e, 1), std::max(from, to));
      const int first = topology.edge_faces(e, 0);
      const int second = topology.edge_faces(e, 1);
      EXPECT_TRUE(first == f || second == f);
      const int neighbour = first == f ? second : first;
      if (neighbour < 0) {
        EXPECT_EQ(topology.opposite_vertex(f, i), -1);
      } else {
        const int opposite = topology.opposite_vertex(f, i);
        EXPECT_NE(opposite, from);
        EXPECT_NE(opposite, to);
        EXPECT_TRUE((faces.row(neighbour).array() == opposite).any());
      }
    }
  }
  std::vector<int> boundary;
  for (int e = 0; e < topology.num_edges(); ++e) {
    EXPECT_LT(topology.edges(e, 0), topology.edges(e, 1));
    if (e > 0) {
      EXPECT_LT(std::make_pair(topology.edges(e - 1, 0), topology.edges(e - 1, 1)),
                std::make_pair(topology.edges(e, 0), topology.edges(e, 1)));
    }
    const bool is_boundary = topology.edge_faces(e, 1) == -1;
    if (is_boundary) {
      boundary.push_back(e);
    } else {
      EXPECT_LT(topology.edge_faces(e, 0), topology.edge_faces(e, 1));
    }
    EXPECT_EQ(uses[e], is_boundary ? 1 : 2);
  }
  EXPECT_EQ(topology.boundary_edges, boundary);
  // Every face has three edge sides; interior edges have two, boundary edges one.
  EXPECT_EQ(3 * topology.num_faces(), 2 * topology.num_edges() - static_cast<int>(boundary.size()));
}

Topology read_topology(const std::string& relative) {
  const Mesh mesh = read_mesh(data_file(relative));
  return build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), relative);
}

int euler_characteristic(const Topology& topology) {
  return topology.num_vertices - topology.num_edges() + topology.num_faces();
}

std::set<int> boundary_vertices(const Topology& topology) {
  std::set<int> vertices;
  for (int e : topology.boundary_edges) vertices.insert({topology.edges(e, 0), topology.edges(e, 1)});
  return vertices;
}

TEST(MeshTopology, Square4MatchesHandDerivation) {
  // Faces (0 1 2), (0 2 3), (0 3 4), (0 4 1): a fan around vertex 0.
  const Topology topology = read_topology("simple/square4.ply");
  expect_consistent(topology);
  Eigen::Matrix<int, 8, 2, Eigen::RowMajor> edges;
  edges << 0, 1, 0, 2, 0, 3, 0, 4, 1, 2, 1, 4, 2, 3, 3, 4;
  EXPECT_EQ(topology.edges, edges);
  Eigen::Matrix<int, 8, 2, Eigen::RowMajor> edge_faces;
  edge_faces << 0, 3, 0, 1, 1, 2, 2, 3, 0, -1, 3, -1, 1, -1, 2, -1;
  EXPECT_EQ(topology.edge_faces, edge_faces);
  EXPECT_EQ(topology.boundary_edges, (std::vector<int>{4, 5, 6, 7}));
  Faces face_edges(4, 3), opposite(4, 3);
  face_edges << 4, 1, 0,  //
      6, 2, 1,            //
      7, 3, 2,            //
      5, 0, 3;
  opposite << -1, 3, 4,  //
      -1, 4, 1,          //
      -1, 1, 2,          //
      -1, 2, 3;
  EXPECT_EQ(topology.face_edges, face_edges);
  EXPECT_EQ(topology.opposite_vertex, opposite);
  EXPECT_EQ(euler_characteristic(topology), 1);
}

TEST(MeshTopology, DoubleSquareMatchesHandDerivation) {
  // square4's fan around 0 plus a fan around 5: (5 6 1), (5 1 4), (5 4 8), (5 7 6), (5 8 7).
  const Topology topology = read_topology("simple/double_square.ply");
  expect_consistent(topology);
  EXPECT_EQ(topology.num_edges(), 17);
  EXPECT_EQ(euler_characteristic(topology), 1);
  std::set<std::pair<int, int>> boundary;
  for (int e : topology.boundary_edges) boundary.insert({topology.edges(e, 0), topology.edges(e, 1)});
  const std::set<std::pair<int, int>> loop = {{1, 2}, {2, 3}, {3, 4}, {4, 8}, {7, 8}, {6, 7}, {1, 6}};
  EXPECT_EQ(boundary, loop);
  // Edge (1, 4) joins the two fans: face 3 (0 4 1), opposite 0, and face 5 (5 1 4), opposite 5.
  EXPECT_EQ(topology.opposite_vertex(3, 0), 5);
  EXPECT_EQ(topology.opposite_vertex(5, 0), 0);
  EXPECT_EQ(topology.face_edges(3, 0), topology.face_edges(5, 0));
  EXPECT_EQ(topology.opposite_vertex.row(7), Eigen::RowVector3i(-1, 1, 8));  // (5 7 6): (7,6) rim, (6,5)->1, (5,7)->8
}

TEST(MeshTopology, SphereIsClosed) {
  const Topology topology = read_topology("sphere/unitSphere1.ply");
  expect_consistent(topology);
  EXPECT_EQ(topology.num_edges(), 480);
  EXPECT_TRUE(topology.boundary_edges.empty());
  EXPECT_EQ(euler_characteristic(topology), 2);
  EXPECT_TRUE((topology.opposite_vertex.array() >= 0).all());
}

// data/README.md calls the finger an open surface, but every edge of
// finger0.ply has two faces: it is a closed genus-0 surface.
TEST(MeshTopology, FingerIsClosed) {
  const Topology topology = read_topology("finger/finger0.ply");
  expect_consistent(topology);
  EXPECT_TRUE(topology.boundary_edges.empty());
  EXPECT_EQ(euler_characteristic(topology), 2);
}

TEST(MeshTopology, BoundariesMatchTheBundledRimFiles) {
  // The fixed-vertex files of the hemisphere and the bumps list exactly their boundary vertices.
  for (const auto& [mesh, fixed, rim] :
       {std::make_tuple("hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_fixed.txt", 96),
        std::make_tuple("bumps/bumps_0.ply", "bumps/bumps_fixed.txt", 120)}) {
    SCOPED_TRACE(mesh);
    const Topology topology = read_topology(mesh);
    expect_consistent(topology);
    EXPECT_EQ(euler_characteristic(topology), 1);  // a disc
    EXPECT_EQ(static_cast<int>(topology.boundary_edges.size()), rim);
    const std::vector<int> indices = read_vertex_indices(data_file(fixed), topology.num_vertices);
    EXPECT_EQ(boundary_vertices(topology), std::set<int>(indices.begin(), indices.end()));
  }
}

// ---------------------------------------------------------------------------------------------
// The bundled meshes

struct BundledGroup {
  const char* name;
  std::vector<const char*> files;
  int vertices;
  int faces;
};

const BundledGroup kBundledGroups[] = {
    {"finger", {"finger/finger0.ply", "finger/finger1.ply", "finger/finger_var.ply"}, 2046, 4088},
    {"plate121", {"plate/plate121.ply", "plate/plate121_rolledA.ply", "plate/plate121_rolledB.ply"}, 121, 200},
    {"plate4SD", {"plate/plate4SD.ply", "plate/plate4SD_rolledA.ply", "plate/plate4SD_rolledB.ply"}, 1089, 2048},
    {"paperCrissCross", {"plate/paperCrissCross.ply"}, 1089, 2048},
    {"sphere_coarse", {"sphere/sphere_PLY_coarse0.ply", "sphere/sphere_PLY_coarse1.ply"}, 3072, 6140},
    {"unitSphere1", {"sphere/unitSphere1.ply", "sphere/unitSphere1_defX.ply"}, 162, 320},
    {"unitSphere3", {"sphere/unitSphere3.ply", "sphere/unitSphere3_defX.ply"}, 2562, 5120},
    {"defSphere", {"sphere/defSphere0.ply", "sphere/defSphere5.ply"}, 513, 1022},
    {"sphere_PLY_0", {"sphere/sphere_PLY_0.ply"}, 10242, 20480},
    {"square4", {"simple/square4.ply", "simple/square4_bent.ply"}, 5, 4},
    {"double_square", {"simple/double_square.ply", "simple/double_square_bent.ply"}, 9, 9},
    {"monkey_saddle", {"hyperbolic/monkey_saddle_1.ply", "hyperbolic/monkey_saddle_2.ply"}, 441, 800},
    {"hemisphere", {"hemisphere/hemisphere_0.ply", "hemisphere/hemisphere_1.ply"}, 817, 1536},
    {"bumps", {"bumps/bumps_0.ply", "bumps/bumps_1.ply"}, 861, 1600},
    {"cactus", {"cactus/cactus0.ply", "cactus/cactus1.ply", "cactus/cactus5.ply"}, 5261, 10518},
};

class MeshBundled : public ::testing::TestWithParam<BundledGroup> {};

TEST_P(MeshBundled, ShellsAreValidAndShareConnectivity) {
  const BundledGroup& group = GetParam();
  const Mesh first = read_mesh(data_file(group.files[0]));
  for (const char* file : group.files) {
    SCOPED_TRACE(file);
    const Mesh mesh = read_mesh(data_file(file));
    EXPECT_EQ(mesh.vertices.rows(), group.vertices);
    EXPECT_EQ(mesh.faces.rows(), group.faces);
    EXPECT_NO_THROW(validate_shell(mesh, file));
    EXPECT_NO_THROW(check_same_connectivity(first, group.files[0], mesh, file));
    expect_consistent(build_topology(mesh.faces, static_cast<int>(mesh.vertices.rows()), file));
  }
}

// data/README.md lists paperCrissCross.ply with the plate4SD pair, and it has the
// same counts, but its vertices are numbered differently: not a valid pair.
TEST(MeshConnectivity, PaperCrissCrossIsNotAPlate4SDShell) {
  expect_input_error(
      [] {
        check_same_connectivity(read_mesh(data_file("plate/plate4SD.ply")), "plate4SD.ply",
                                read_mesh(data_file("plate/paperCrissCross.ply")), "paperCrissCross.ply");
      },
      "paperCrissCross.ply", "face 0 is (289 290 291) in plate4SD.ply but (33 0 1) in paperCrissCross.ply");
}

INSTANTIATE_TEST_SUITE_P(Meshes, MeshBundled, ::testing::ValuesIn(kBundledGroups),
                         [](const ::testing::TestParamInfo<BundledGroup>& group) { return group.param.name; });

// ---------------------------------------------------------------------------------------------
// Fixed-vertex files

TEST_F(MeshFixedVertices, BundledFingerList) {
  const std::vector<int> indices = read_vertex_indices(data_file("finger/finger_fixed.txt"), 2046);
  EXPECT_EQ(indices.size(), 487u);
  EXPECT_TRUE(std::is_sorted(indices.begin(), indices.end()));
  EXPECT_EQ(std::adjacent_find(indices.begin(), indices.end()), indices.end());
  EXPECT_EQ(indices.front(), 0);
  EXPECT_LT(indices.back(), 2046);
}

TEST_F(MeshFixedVertices, VertexIndicesAreSortedAndUnique) {
  const std::string file = write("fixed.txt", "# base\n\n5\n  3 \r\n5\n\t# more\n0\n");
  EXPECT_EQ(read_vertex_indices(file, 6), (std::vector<int>{0, 3, 5}));
}

TEST_F(MeshFixedVertices, BadVertexIndexFiles) {
  const std::string letters = write("letters.txt", "1\n2\nx7\n");
  expect_input_error([&] { read_vertex_indices(letters, 10); }, letters, "line 3: 'x7' is not a vertex index");
  const std::string two = write("two.txt", "1 2\n");
  expect_input_error([&] { read_vertex_indices(two, 10); }, two, "line 1");
  const std::string fraction = write("fraction.txt", "1.5\n");
  expect_input_error([&] { read_vertex_indices(fraction, 10); }, fraction, "not a vertex index");
  const std::string high = write("high.txt", "0\n2046\n");
  expect_input_error([&] { read_vertex_indices(high, 2046); }, high,
                     "line 2: vertex index 2046 is out of range: the mesh has 2046 vertices");
  const std::string negative = write("negative.txt", "-1\n");
  expect_input_error([&] { read_vertex_indices(negative, 10); }, negative, "out of range");
  expect_input_error([&] { read_vertex_indices(path("none.txt"), 10); }, path("none.txt"), "does not exist");
}

}  // namespace
}  // namespace shellnewton
