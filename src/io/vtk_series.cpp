// VTK XML files written by hand (the format is small, and VTK is not a
// dependency): PolyData in VTK's inline "binary" encoding, i.e. base64 of a
// UInt64 byte count followed by the raw array, which keeps the files valid
// XML at 4/3 of the binary size (ASCII with round-trip precision is ~2x that).
#include "io/vtk_series.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <shellnewton/output.h>

namespace shellnewton::vtk {
namespace {

std::string base64(const std::string& bytes) {
  static const char alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t group = 0;
    for (std::size_t j = 0; j < 3; ++j)
      group = (group << 8) | (j < n ? static_cast<unsigned char>(bytes[i + j]) : 0u);
    for (std::size_t j = 0; j < 4; ++j) out += j <= n ? alphabet[(group >> (18 - 6 * j)) & 63] : '=';
  }
  return out;
}

/// The values in the machine's byte order (declared in the file header).
template <class T>
std::string raw(const T* values, std::size_t count) {
  std::string bytes(count * sizeof(T), '\0');
  if (count > 0) std::memcpy(bytes.data(), values, bytes.size());
  return bytes;
}

std::string data_array(const std::string& type, const std::string& name, int components, const std::string& bytes) {
  const std::uint64_t size = bytes.size();
  return "        <DataArray type=\"" + type + "\" Name=\"" + name + "\" NumberOfComponents=\"" +
         std::to_string(components) + "\" format=\"binary\">" + base64(raw(&size, 1) + bytes) + "</DataArray>\n";
}

const char* byte_order() {
  return __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__ ? "LittleEndian" : "BigEndian";
}

}  // namespace

std::string shell_vtp_name(int k, int steps) {
  std::string name = shell_file_name(k, steps);
  return name.replace(name.size() - 4, 4, ".vtp");
}

std::string polydata(const Mesh& mesh, const std::vector<FaceProperty>& face_properties) {
  const auto faces = static_cast<std::size_t>(mesh.faces.rows());
  std::vector<std::int32_t> offsets(faces);
  for (std::size_t f = 0; f < faces; ++f) offsets[f] = static_cast<std::int32_t>(3 * (f + 1));
  static_assert(sizeof(int) == sizeof(std::int32_t), "face indices are written as Int32");

  std::string out = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"";
  out += byte_order();
  out += "\" header_type=\"UInt64\">\n  <PolyData>\n    <Piece NumberOfPoints=\"" +
         std::to_string(mesh.vertices.rows()) + "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" "
         "NumberOfPolys=\"" + std::to_string(faces) + "\">\n      <Points>\n";
  out += data_array("Float64", "Points", 3, raw(mesh.vertices.data(), static_cast<std::size_t>(mesh.vertices.size())));
  out += "      </Points>\n      <Polys>\n";
  out += data_array("Int32", "connectivity", 1, raw(mesh.faces.data(), static_cast<std::size_t>(mesh.faces.size())));
  out += data_array("Int32", "offsets", 1, raw(offsets.data(), offsets.size()));
  out += "      </Polys>\n      <CellData";
  if (!face_properties.empty()) out += " Scalars=\"" + face_properties.front().name + "\"";
  out += ">\n";
  for (const FaceProperty& property : face_properties)
    out += data_array("Float64", property.name, 1,
                      raw(property.values.data(), static_cast<std::size_t>(property.values.size())));
  out += "      </CellData>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
  return out;
}

std::string collection(const std::vector<std::string>& files) {
  std::string out = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"";
  out += byte_order();
  out += "\">\n  <Collection>\n";
  const std::size_t steps = files.empty() ? 1 : std::max<std::size_t>(1, files.size() - 1);
  char time[32];
  for (std::size_t k = 0; k < files.size(); ++k) {
    std::snprintf(time, sizeof time, "%.17g", static_cast<double>(k) / static_cast<double>(steps));
    out += "    <DataSet timestep=\"" + std::string(time) + "\" part=\"0\" file=\"" + files[k] + "\"/>\n";
  }
  out += "  </Collection>\n</VTKFile>\n";
  return out;
}

}  // namespace shellnewton::vtk
