// Mesh file I/O: PLY (ASCII, binary little and big endian), OBJ and OFF readers,
// a binary PLY writer, and fixed-vertex lists.
//
// Why these parsers are our own and not OpenMesh's IO (checked with OpenMesh 9.0,
// the Debian package we build against):
//  - its PLY, OBJ and OFF readers store positions in an OpenMesh::Vec3f before
//    handing them to the mesh, even for a mesh type with Vec3d points and even
//    for `property double` in binary PLY: 0.1 comes back as 0.10000000149011612.
//    Its PLY writer always declares and writes `property float x`. Shells we
//    write and read back (a path's intermediate shells) must round-trip exactly;
//  - it repairs bad connectivity silently and still returns true: a face that
//    would make an edge non-manifold or flip the orientation is added on fresh
//    copies of its vertices (the vertex count grows), and reading into a TriMesh
//    triangulates quads. We must reject such files with a precise reason
//    instead, which needs the raw face list anyway.
// The formats are small; reading them here also lets every error name the line.

#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

namespace shellnewton {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& path, const std::string& reason) { throw InputError(path + ": " + reason); }

/// A token as it may appear in a one-line message: shortened, control bytes replaced.
std::string shown(std::string_view token) {
  constexpr std::size_t kMaxLength = 40;
  std::string out = "'";
  for (char c : token.substr(0, kMaxLength)) out += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  if (token.size() > kMaxLength) out += "...";
  return out + "'";
}

/// Reads the whole file; says whether it is missing, a directory or unreadable.
std::string read_file(const std::string& path) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) fail(path, "file does not exist");
  if (!fs::is_regular_file(status)) fail(path, "not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open the file for reading");
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) fail(path, "error while reading the file");
  return std::move(content).str();
}

/// Parses the whole token as a number (from_chars: locale-independent, exact
/// rounding; accepts "nan" and "inf", which validate_shell rejects later).
template <typename T>
bool parse_number(std::string_view token, T& value) {
  if (token.size() > 1 && token[0] == '+') token.remove_prefix(1);  // from_chars rejects a '+' sign
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, value);
  return ec == std::errc() && ptr == end;
}

/// Line by line over a text, numbering lines from 1 and dropping a trailing '\r'.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}

  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = end + 1;
    ++number_;
    return true;
  }
  int number() const { return number_; }
  /// Offset of the first byte after the last line read.
  std::size_t position() const { return std::min(pos_, text_.size()); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int number_ = 0;
};

/// Whitespace-separated tokens of `line`, up to a '#' comment when `comments`.
void split_tokens(std::string_view line, bool comments, std::vector<std::string_view>& tokens) {
  tokens.clear();
  if (comments) line = line.substr(0, line.find('#'));
  std::size_t pos = 0;
  while (true) {
    while (pos < line.size() && std::isspace(static_cast<unsigned char>(line[pos]))) ++pos;
    if (pos == line.size()) return;
    const std::size_t start = pos;
    while (pos < line.size() && !std::isspace(static_cast<unsigned char>(line[pos]))) ++pos;
    tokens.push_back(line.substr(start, pos - start));
  }
}

/// Token by token across lines, remembering the line of the last token.
class TokenReader {
 public:
  TokenReader(std::string_view text, int first_line) : lines_(text), first_line_(first_line) {}

  bool next(std::string_view& token) {
    std::string_view line;
    while (index_ == tokens_.size()) {
      if (!lines_.next(line)) return false;
      split_tokens(line, false, tokens_);
      index_ = 0;
    }
    token = tokens_[index_++];
    return true;
  }
  int line() const { return first_line_ + lines_.number() - 1; }

 private:
  LineReader lines_;
  int first_line_;
  std::vector<std::string_view> tokens_;
  std::size_t index_ = 0;
};

/// The vertex index of a face, checked against the vertices the file has;
/// `what` says where the face is ("face 3 (line 12)").
int checked_index(const std::string& path, const std::string& what, std::int64_t index, std::int64_t num_vertices) {
  if (index < 0 || index >= num_vertices)
    fail(path, what + " refers to vertex " + std::to_string(index) + ", which is out of range: the file has " +
                   std::to_string(num_vertices) + " vertices");
  return static_cast<int>(index);
}

std::string not_a_triangle(std::int64_t corners) {
  return " has " + std::to_string(corners) + " vertices, but only triangles are supported";
}

/// Element counts come from the file: refuse absurd ones before allocating.
/// Every instance takes at least one byte, so a count above the data size is a lie.
int checked_count(const std::string& path, std::int64_t count, std::size_t data_size, const std::string& what) {
  if (count > static_cast<std::int64_t>(data_size) || count > std::numeric_limits<int>::max())
    fail(path, "the file declares " + std::to_string(count) + " " + what + ", more than its data can hold");
  return static_cast<int>(count);
}

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

bool parse_ply_type(std::string_view name, PlyType& type) {
  static const std::pair<std::string_view, PlyType> kNames[] = {
      {"char", PlyType::Int8},      {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},    {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16},  {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},    {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32},  {"float32", PlyType::Float32}, {"double", PlyType::Float64},
      {"float64", PlyType::Float64}};
  for (const auto& [type_name, value] : kNames) {
    if (name == type_name) {
      type = value;
      return true;
    }
  }
  return false;
}

std::size_t ply_size(PlyType type) {
  switch (type) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 0;
}

bool is_integer(PlyType type) { return type != PlyType::Float32 && type != PlyType::Float64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;  ///< of the value, or of the items of a list
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct PlyHeader {
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;  ///< first byte after "end_header\n"
  int data_line = 0;            ///< line number of the first data line (ASCII)
};

PlyHeader parse_ply_header(const std::string& path, std::string_view text) {
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> tokens;
  if (!lines.next(line) || line != "ply") fail(path, "not a PLY file: the first line is not 'ply'");

  PlyHeader header;
  bool has_format = false;
  while (true) {
    if (!lines.next(line)) fail(path, "malformed PLY header: no 'end_header' line");
    const std::string at = "line " + std::to_string(lines.number()) + ": ";
    split_tokens(line, false, tokens);
    if (tokens.empty() || tokens[0] == "comment" || tokens[0] == "obj_info") continue;
    if (tokens[0] == "end_header") break;
    if (tokens[0] == "format") {
      if (tokens.size() != 3) fail(path, at + "malformed PLY format line");
      if (tokens[1] == "ascii") {
        header.format = PlyFormat::Ascii;
      } else if (tokens[1] == "binary_little_endian") {
        header.format = PlyFormat::BinaryLittleEndian;
      } else if (tokens[1] == "binary_big_endian") {
        header.format = PlyFormat::BinaryBigEndian;
      } else {
        fail(path, at + "unknown PLY format " + shown(tokens[1]));
      }
      has_format = true;
    } else if (tokens[0] == "element") {
      PlyElement element;
      if (tokens.size() != 3 || !parse_number(tokens[2], element.count) || element.count < 0)
        fail(path, at + "malformed PLY element line (expected 'element <name> <count>')");
      element.name = std::string(tokens[1]);
      for (const PlyElement& other : header.elements)
        if (other.name == element.name) fail(path, at + "second PLY element " + shown(element.name));
      header.elements.push_back(std::move(element));
    } else if (tokens[0] == "property") {
      if (header.elements.empty()) fail(path, at + "PLY property before any element");
      PlyProperty property;
      const bool list_ok = tokens.size() == 5 && tokens[1] == "list" &&
                           parse_ply_type(tokens[2], property.count_type) && is_integer(property.count_type) &&
                           parse_ply_type(tokens[3], property.type);
      const bool scalar_ok = tokens.size() == 3 && parse_ply_type(tokens[1], property.type);
      if (!list_ok && !scalar_ok) fail(path, at + "malformed or unsupported PLY property line");
      property.is_list = list_ok;
      property.name = std::string(tokens.back());
      header.elements.back().properties.push_back(std::move(property));
    } else {
      fail(path, at + "unknown PLY header keyword " + shown(tokens[0]));
    }
  }
  if (!has_format) fail(path, "malformed PLY header: no 'format' line");
  header.data_offset = lines.position();
  header.data_line = lines.number() + 1;
  return header;
}

/// Where the PLY reader is, for messages: the element and instance, and for
/// ASCII the line.
struct PlyPosition {
  const std::string* element = nullptr;
  std::int64_t index = 0;
};

/// Values of an ASCII PLY body, one token each.
class AsciiPlySource {
 public:
  AsciiPlySource(const std::string& path, std::string_view data, int first_line, const PlyPosition& position)
      : path_(path), tokens_(data, first_line), position_(position) {}

  std::string where() const {
    return *position_.element + " " + std::to_string(position_.index) + " (line " + std::to_string(tokens_.line()) +
           ")";
  }
  double real(PlyType type) {
    const std::string_view token = next();
    // `property float` values are rounded to float, as in a binary file: the
    // header declares float32 (OpenMesh rounds them the same way, so the
    // bundled ASCII-float meshes read bit-identically to OpenMesh/GOAST).
    if (type == PlyType::Float32) {
      float value = 0;
      if (!parse_number(token, value)) bad_value(token, "float");
      return value;
    }
    if (type == PlyType::Float64) {
      double value = 0;
      if (!parse_number(token, value)) bad_value(token, "double");
      return value;
    }
    return static_cast<double>(integer_token(token));
  }
  std::int64_t integer(PlyType) { return integer_token(next()); }
  void skip(PlyType) { next(); }
  void finish() {
    std::string_view token;
    if (tokens_.next(token))
      fail(path_, "line " + std::to_string(tokens_.line()) + ": unexpected data " + shown(token) +
                      " after the last element the header declares");
  }

 private:
  std::string_view next() {
    std::string_view token;
    if (!tokens_.next(token)) fail(path_, "unexpected end of file in " + where_no_line());
    return token;
  }
  std::string where_no_line() const { return *position_.element + " " + std::to_string(position_.index); }
  std::int64_t integer_token(std::string_view token) {
    std::int64_t value = 0;
    if (!parse_number(token, value)) bad_value(token, "integer");
    return value;
  }
  [[noreturn]] void bad_value(std::string_view token, const char* type) const {
    fail(path_, where() + ": " + shown(token) + " is not a valid " + type);
  }

  const std::string& path_;
  TokenReader tokens_;
  const PlyPosition& position_;
};

/// Values of a binary PLY body. Bytes are assembled into integers by
/// significance, so the host's byte order does not matter.
class BinaryPlySource {
 public:
  BinaryPlySource(const std::string& path, std::string_view data, bool big_endian, const PlyPosition& position)
      : path_(path), data_(data), big_endian_(big_endian), position_(position) {}

  std::string where() const { return *position_.element + " " + std::to_string(position_.index); }
  double real(PlyType type) {
    if (type == PlyType::Float32) return bits_to<float>(load(4));
    if (type == PlyType::Float64) return bits_to<double>(load(8));
    return static_cast<double>(integer(type));
  }
  std::int64_t integer(PlyType type) {
    const std::uint64_t bits = load(ply_size(type));
    switch (type) {
      case PlyType::Int8:
        return static_cast<std::int8_t>(bits);
      case PlyType::Int16:
        return static_cast<std::int16_t>(bits);
      case PlyType::Int32:
        return static_cast<std::int32_t>(bits);
      default:
        return static_cast<std::int64_t>(bits);  // unsigned, or a float type rejected by the caller
    }
  }
  void skip(PlyType type) { load(ply_size(type)); }
  void finish() const {
    if (pos_ != data_.size())
      fail(path_, std::to_string(data_.size() - pos_) + " bytes of unexpected data after the last element");
  }

 private:
  std::uint64_t load(std::size_t size) {
    if (data_.size() - pos_ < size) fail(path_, "unexpected end of file in " + where());
    std::uint64_t bits = 0;
    for (std::size_t i = 0; i < size; ++i) {
      const std::size_t byte = big_endian_ ? i : size - 1 - i;
      bits = (bits << 8) | static_cast<unsigned char>(data_[pos_ + byte]);
    }
    pos_ += size;
    return bits;
  }
  template <typename Float>
  static Float bits_to(std::uint64_t bits) {
    using Bits = std::conditional_t<sizeof(Float) == 4, std::uint32_t, std::uint64_t>;
    const Bits narrow = static_cast<Bits>(bits);
    Float value;
    std::memcpy(&value, &narrow, sizeof value);
    return value;
  }

  const std::string& path_;
  std::string_view data_;
  bool big_endian_;
  const PlyPosition& position_;
  std::size_t pos_ = 0;
};

/// What the reader does with a property.
enum class PlyRole { Skip, X, Y, Z, Indices };

/// Reads the body of a PLY file: x, y, z of `vertex`, the vertex_indices (or
/// vertex_index) list of `face`; every other element and property is skipped.
template <typename Source>
Mesh read_ply_body(const std::string& path, const PlyHeader& header, std::size_t data_size, Source& source,
                   PlyPosition& position) {
  std::vector<std::vector<PlyRole>> roles;  // per element, per property
  const PlyElement* vertex = nullptr;
  const PlyElement* face = nullptr;
  for (const PlyElement& element : header.elements) {
    std::vector<PlyRole>& role = roles.emplace_back(element.properties.size(), PlyRole::Skip);
    for (std::size_t p = 0; p < element.properties.size(); ++p) {
      const PlyProperty& property = element.properties[p];
      if (element.name == "vertex" && !property.is_list) {
        if (property.name == "x") role[p] = PlyRole::X;
        if (property.name == "y") role[p] = PlyRole::Y;
        if (property.name == "z") role[p] = PlyRole::Z;
      } else if (element.name == "face" && (property.name == "vertex_indices" || property.name == "vertex_index")) {
        if (!property.is_list || !is_integer(property.type))
          fail(path, "the PLY face property " + property.name + " is not a list of integers");
        role[p] = PlyRole::Indices;
      }
    }
    if (element.name == "vertex") {
      vertex = &element;
      for (PlyRole axis : {PlyRole::X, PlyRole::Y, PlyRole::Z})
        if (std::count(role.begin(), role.end(), axis) != 1)
          fail(path, std::string("the PLY vertex element needs exactly one scalar property ") +
                         "xyz"[static_cast<int>(axis) - static_cast<int>(PlyRole::X)]);
    }
    if (element.name == "face") {
      face = &element;
      if (std::count(role.begin(), role.end(), PlyRole::Indices) != 1)
        fail(path, "the PLY face element needs exactly one vertex_indices list");
    }
  }
  if (vertex == nullptr) fail(path, "the PLY header declares no 'vertex' element");
  if (face == nullptr) fail(path, "the PLY header declares no 'face' element");

  Mesh mesh;
  const int num_vertices = checked_count(path, vertex->count, data_size, "vertices");
  mesh.vertices.resize(num_vertices, 3);
  mesh.faces.resize(checked_count(path, face->count, data_size, "faces"), 3);
  for (std::size_t e = 0; e < header.elements.size(); ++e) {
    const PlyElement& element = header.elements[e];
    position.element = &element.name;
    for (std::int64_t i = 0; i < element.count; ++i) {
      position.index = i;
      for (std::size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        switch (roles[e][p]) {
          case PlyRole::X:
          case PlyRole::Y:
          case PlyRole::Z:
            mesh.vertices(i, static_cast<int>(roles[e][p]) - static_cast<int>(PlyRole::X)) = source.real(property.type);
            break;
          case PlyRole::Indices: {
            const std::int64_t corners = source.integer(property.count_type);
            if (corners != 3) fail(path, source.where() + not_a_triangle(corners));
            for (int k = 0; k < 3; ++k)
              mesh.faces(i, k) = checked_index(path, source.where(), source.integer(property.type), num_vertices);
            break;
          }
          case PlyRole::Skip:
            if (!property.is_list) {
              source.skip(property.type);
              break;
            }
            const std::int64_t count = source.integer(property.count_type);
            if (count < 0) fail(path, source.where() + ": negative list length " + std::to_string(count));
            for (std::int64_t k = 0; k < count; ++k) source.skip(property.type);
            break;
        }
      }
    }
  }
  source.finish();
  return mesh;
}

Mesh read_ply(const std::string& path, std::string_view text) {
  const PlyHeader header = parse_ply_header(path, text);
  const std::string_view data = text.substr(header.data_offset);
  PlyPosition position;
  if (header.format == PlyFormat::Ascii) {
    AsciiPlySource source(path, data, header.data_line, position);
    return read_ply_body(path, header, data.size(), source, position);
  }
  BinaryPlySource source(path, data, header.format == PlyFormat::BinaryBigEndian, position);
  return read_ply_body(path, header, data.size(), source, position);
}

// ---------------------------------------------------------------------------------------------
// OBJ and OFF (text; vertices and faces are one a line)

/// Vertices and faces collected line by line, turned into a Mesh at the end.
struct MeshBuilder {
  std::vector<double> coordinates;
  std::vector<int> corners;

  std::int64_t num_vertices() const { return static_cast<std::int64_t>(coordinates.size() / 3); }
  std::int64_t num_faces() const { return static_cast<std::int64_t>(corners.size() / 3); }

  /// Appends the first three tokens as a vertex ("vertex 4 (line 9)" in messages).
  void add_vertex(const std::string& path, const std::string& what, const std::vector<std::string_view>& tokens,
                  std::size_t first) {
    if (tokens.size() < first + 3) fail(path, what + " has fewer than three coordinates");
    for (std::size_t k = first; k < first + 3; ++k) {
      double value = 0;
      if (!parse_number(tokens[k], value)) fail(path, what + ": " + shown(tokens[k]) + " is not a number");
      coordinates.push_back(value);
    }
  }
  Mesh build() const {
    Mesh mesh;
    mesh.vertices = Eigen::Map<const Vertices>(coordinates.data(), num_vertices(), 3);
    mesh.faces = Eigen::Map<const Faces>(corners.data(), num_faces(), 3);
    return mesh;
  }
};

std::string at_line(const char* what, std::int64_t index, int line) {
  return std::string(what) + " " + std::to_string(index) + " (line " + std::to_string(line) + ")";
}

/// OBJ: `v x y z [w]` and `f a b c` with a, b, c of the form i, i/t, i//n or
/// i/t/n, 1-based or negative (relative to the last vertex so far). Every other
/// statement (vt, vn, g, usemtl, ...) is ignored.
Mesh read_obj(const std::string& path, std::string_view text) {
  MeshBuilder builder;
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> tokens;
  while (lines.next(line)) {
    split_tokens(line, true, tokens);
    if (tokens.empty()) continue;
    if (tokens[0] == "v") {
      builder.add_vertex(path, at_line("vertex", builder.num_vertices(), lines.number()), tokens, 1);
    } else if (tokens[0] == "f") {
      const std::string what = at_line("face", builder.num_faces(), lines.number());
      if (tokens.size() != 4) fail(path, what + not_a_triangle(static_cast<std::int64_t>(tokens.size()) - 1));
      for (std::size_t k = 1; k < 4; ++k) {
        std::int64_t index = 0;
        const std::string_view reference = tokens[k].substr(0, tokens[k].find('/'));
        if (!parse_number(reference, index) || index == 0)
          fail(path, what + ": " + shown(tokens[k]) + " is not a valid OBJ vertex reference");
        // OBJ indices count from 1; negative ones count back from the last vertex so far.
        const std::int64_t zero_based = index > 0 ? index - 1 : builder.num_vertices() + index;
        if (zero_based < 0 || zero_based >= builder.num_vertices())
          fail(path, what + " refers to vertex " + std::string(reference) +
                         ", which is out of range: the file defines " + std::to_string(builder.num_vertices()) +
                         " vertices before this line");
        builder.corners.push_back(static_cast<int>(zero_based));
      }
    }
  }
  return builder.build();
}

/// OFF: a header keyword (OFF, or COFF, NOFF, STOFF... whose extra per-vertex
/// values are ignored), the counts "V F E" (on the keyword line or the next),
/// V vertex lines and F face lines "n i0 ... [colour]". '#' starts a comment.
Mesh read_off(const std::string& path, std::string_view text) {
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> tokens;
  const auto next_tokens = [&](const char* what) {
    do {
      if (!lines.next(line)) fail(path, std::string("unexpected end of file: ") + what + " missing");
      split_tokens(line, true, tokens);
    } while (tokens.empty());
  };

  next_tokens("the OFF header is");
  const std::string_view keyword = tokens[0];
  const bool is_off = keyword.size() >= 3 && keyword.substr(keyword.size() - 3) == "OFF";
  if (!is_off) fail(path, "not an OFF file: the first keyword is " + shown(keyword) + ", not 'OFF'");
  if (keyword.find_first_of("4n") != std::string_view::npos)
    fail(path, "unsupported OFF variant " + shown(keyword) + " (only 3-D vertices are supported)");
  if (tokens.size() > 1 && tokens[1] == "BINARY") fail(path, "binary OFF files are not supported");
  std::vector<std::string_view> counts(tokens.begin() + 1, tokens.end());
  if (counts.empty()) {
    next_tokens("the vertex and face counts are");
    counts = tokens;
  }
  std::int64_t num_vertices = 0;
  std::int64_t num_faces = 0;
  if (counts.size() < 2 || !parse_number(counts[0], num_vertices) || !parse_number(counts[1], num_faces) ||
      num_vertices < 0 || num_faces < 0)
    fail(path, "line " + std::to_string(lines.number()) + ": malformed OFF counts (expected 'vertices faces edges')");
  checked_count(path, num_vertices, text.size(), "vertices");
  checked_count(path, num_faces, text.size(), "faces");

  MeshBuilder builder;
  builder.coordinates.reserve(3 * num_vertices);
  builder.corners.reserve(3 * num_faces);
  for (std::int64_t v = 0; v < num_vertices; ++v) {
    next_tokens("vertex lines are");
    builder.add_vertex(path, at_line("vertex", v, lines.number()), tokens, 0);
  }
  for (std::int64_t f = 0; f < num_faces; ++f) {
    next_tokens("face lines are");
    const std::string what = at_line("face", f, lines.number());
    std::int64_t corners = 0;
    if (!parse_number(tokens[0], corners)) fail(path, what + ": " + shown(tokens[0]) + " is not a vertex count");
    if (corners != 3) fail(path, what + not_a_triangle(corners));
    if (tokens.size() < 4) fail(path, what + " lists fewer than 3 vertex indices");
    for (std::size_t k = 1; k < 4; ++k) {
      std::int64_t index = 0;
      if (!parse_number(tokens[k], index)) fail(path, what + ": " + shown(tokens[k]) + " is not a vertex index");
      builder.corners.push_back(checked_index(path, what, index, num_vertices));
    }
  }
  return builder.build();
}

std::string lowercase_extension(const std::string& path) {
  std::string extension = fs::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

// ---------------------------------------------------------------------------------------------
// Binary PLY writing

/// Appends `bits` as `size` little-endian bytes.
void put_little_endian(std::string& out, std::uint64_t bits, std::size_t size) {
  for (std::size_t i = 0; i < size; ++i) out += static_cast<char>((bits >> (8 * i)) & 0xff);
}

void put_double(std::string& out, double value) {
  std::uint64_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  put_little_endian(out, bits, 8);
}

/// A PLY property name must be one token that readers can tell from a type.
bool is_valid_property_name(const std::string& name) {
  PlyType type;
  return !name.empty() && !parse_ply_type(name, type) && name != "list" &&
         std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isgraph(c); });
}

}  // namespace

Mesh read_mesh(const std::string& path) {
  const std::string extension = lowercase_extension(path);
  if (extension != ".ply" && extension != ".obj" && extension != ".off")
    fail(path, "unknown mesh file extension " + shown(extension) + " (expected .ply, .obj or .off)");
  const std::string text = read_file(path);
  if (text.empty()) fail(path, "file is empty");

  const Mesh mesh = extension == ".ply"   ? read_ply(path, text)
                    : extension == ".obj" ? read_obj(path, text)
                                          : read_off(path, text);
  if (mesh.vertices.rows() == 0) fail(path, "the file contains no vertices");
  if (mesh.faces.rows() == 0) fail(path, "the file contains no faces");
  return mesh;
}

void write_ply(const std::string& path, const Mesh& mesh, const std::vector<FaceProperty>& face_properties) {
  const Eigen::Index num_faces = mesh.faces.rows();
  // A file we could not read back is not worth writing.
  if (num_faces > 0 && (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= mesh.vertices.rows()))
    fail(path, "cannot write a mesh whose faces refer to vertices out of range [0, " +
                   std::to_string(mesh.vertices.rows()) + ")");
  for (std::size_t p = 0; p < face_properties.size(); ++p) {
    const FaceProperty& property = face_properties[p];
    if (!is_valid_property_name(property.name) || property.name == "vertex_indices")
      fail(path, "invalid PLY face property name " + shown(property.name));
    for (std::size_t q = 0; q < p; ++q)
      if (face_properties[q].name == property.name)
        fail(path, "face property " + shown(property.name) + " given twice");
    if (property.values.size() != num_faces)
      fail(path, "face property " + shown(property.name) + " has " + std::to_string(property.values.size()) +
                     " values for " + std::to_string(num_faces) + " faces");
  }

  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by shellnewton\n";
  out += "element vertex " + std::to_string(mesh.vertices.rows()) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  out += "element face " + std::to_string(num_faces) + "\n";
  out += "property list uchar int vertex_indices\n";
  for (const FaceProperty& property : face_properties) out += "property double " + property.name + "\n";
  out += "end_header\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) put_double(out, mesh.vertices(v, k));
  for (Eigen::Index f = 0; f < num_faces; ++f) {
    out += static_cast<char>(3);
    for (int k = 0; k < 3; ++k) put_little_endian(out, static_cast<std::uint32_t>(mesh.faces(f, k)), 4);
    for (const FaceProperty& property : face_properties) put_double(out, property.values[f]);
  }

  // Write beside the target and rename, so that a failed write never leaves a
  // truncated file where an earlier result was.
  const std::string temporary = path + ".tmp";
  {
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    if (!file) fail(path, "cannot open " + temporary + " for writing: " + std::generic_category().message(errno));
    file.write(out.data(), static_cast<std::streamsize>(out.size()));
    file.close();
    if (!file) {
      std::error_code ignored;
      fs::remove(temporary, ignored);
      fail(path, "error while writing " + temporary);
    }
  }
  std::error_code ec;
  fs::rename(temporary, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(temporary, ignored);
    fail(path, "cannot replace the file: " + ec.message());
  }
}

std::vector<int> read_vertex_indices(const std::string& path, int num_vertices) {
  const std::string text = read_file(path);
  std::vector<int> indices;
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> tokens;
  while (lines.next(line)) {
    split_tokens(line, false, tokens);
    if (tokens.empty() || tokens[0].front() == '#') continue;
    const std::string at = "line " + std::to_string(lines.number()) + ": ";
    std::int64_t index = 0;
    if (tokens.size() != 1 || !parse_number(tokens[0], index))
      fail(path, at + shown(line) + " is not a vertex index (expected one zero-based integer a line)");
    if (index < 0 || index >= num_vertices)
      fail(path, at + "vertex index " + std::to_string(index) + " is out of range: the mesh has " +
                     std::to_string(num_vertices) + " vertices");
    indices.push_back(static_cast<int>(index));
  }
  std::sort(indices.begin(), indices.end());
  indices.erase(std::unique(indices.begin(), indices.end()), indices.end());
  return indices;
}

}  // namespace shellnewton
