// Edge topology of a triangle mesh, by sorting the 3F half-edges by their
// undirected edge: O(F log F), and every check falls out of the sorted runs.

#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <sstream>
#include <tuple>

namespace shellnewton {
namespace {

[[noreturn]] void fail(const std::string& name, const std::string& reason) { throw InputError(name + ": " + reason); }

/// Local edge i of a face, from corner i+1 to corner i+2 (docs/model.md), as a key of
/// its undirected edge.
struct HalfEdge {
  std::int64_t key;  ///< low * num_vertices + high
  int face;
  int local;
  bool forward;  ///< traversed from the low to the high vertex

  bool operator<(const HalfEdge& other) const { return std::tie(key, face) < std::tie(other.key, other.face); }
};

std::string face_string(const Faces& faces, int f) {
  std::ostringstream out;
  out << "face " << f << " (" << faces(f, 0) << " " << faces(f, 1) << " " << faces(f, 2) << ")";
  return out.str();
}

void check_faces(const Faces& faces, int num_vertices, const std::string& name) {
  if (num_vertices < 0) fail(name, "negative vertex count " + std::to_string(num_vertices));
  for (int f = 0; f < faces.rows(); ++f) {
    for (int i = 0; i < 3; ++i) {
      const int v = faces(f, i);
      if (v < 0 || v >= num_vertices)
        fail(name, face_string(faces, f) + " refers to vertex " + std::to_string(v) +
                       ", which is out of range: the mesh has " + std::to_string(num_vertices) + " vertices");
      if (v == faces(f, (i + 1) % 3)) fail(name, face_string(faces, f) + " repeats vertex " + std::to_string(v));
    }
  }
  // Same vertex set, whatever the order or orientation.
  std::vector<std::pair<std::array<int, 3>, int>> sorted(faces.rows());
  for (int f = 0; f < faces.rows(); ++f) {
    sorted[f] = {{faces(f, 0), faces(f, 1), faces(f, 2)}, f};
    std::sort(sorted[f].first.begin(), sorted[f].first.end());
  }
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 1; k < sorted.size(); ++k)
    if (sorted[k].first == sorted[k - 1].first)
      fail(name, "duplicate faces: " + face_string(faces, sorted[k - 1].second) + " and " +
                     face_string(faces, sorted[k].second) + " have the same vertices");
}

}  // namespace

Topology build_topology(const Faces& faces, int num_vertices, const std::string& name) {
  check_faces(faces, num_vertices, name);
  const int num_faces = static_cast<int>(faces.rows());

  std::vector<HalfEdge> half_edges;
  half_edges.reserve(3 * static_cast<std::size_t>(num_faces));
  for (int f = 0; f < num_faces; ++f) {
    for (int i = 0; i < 3; ++i) {
      const int from = faces(f, (i + 1) % 3);
      const int to = faces(f, (i + 2) % 3);
      const std::int64_t low = std::min(from, to);
      const std::int64_t high = std::max(from, to);
      half_edges.push_back({low * num_vertices + high, f, i, from < to});
    }
  }
  std::sort(half_edges.begin(), half_edges.end());

  Topology topology;
  topology.num_vertices = num_vertices;
  topology.faces = faces;
  topology.face_edges.resize(num_faces, 3);
  topology.opposite_vertex.resize(num_faces, 3);
  std::vector<std::array<int, 4>> edges;  // low, high, first face, second face
  for (std::size_t begin = 0; begin < half_edges.size();) {
    std::size_t end = begin + 1;
    while (end < half_edges.size() && half_edges[end].key == half_edges[begin].key) ++end;
    const HalfEdge& a = half_edges[begin];
    const int low = static_cast<int>(a.key / num_vertices);
    const int high = static_cast<int>(a.key % num_vertices);
    const std::string edge = "edge (" + std::to_string(low) + ", " + std::to_string(high) + ")";
    if (end - begin > 2) {
      std::string list;
      for (std::size_t k = begin; k < end; ++k) list += (k == begin ? "" : ", ") + std::to_string(half_edges[k].face);
      fail(name, edge + " is non-manifold: it is shared by " + std::to_string(end - begin) + " faces (" + list + ")");
    }
    const int e = static_cast<int>(edges.size());
    topology.face_edges(a.face, a.local) = e;
    if (end - begin == 1) {
      topology.opposite_vertex(a.face, a.local) = -1;
      topology.boundary_edges.push_back(e);
      edges.push_back({low, high, a.face, -1});
    } else {
      const HalfEdge& b = half_edges[begin + 1];
      if (a.forward == b.forward) {
        const int from = a.forward ? low : high;
        const int to = a.forward ? high : low;
        fail(name, "inconsistent orientation: " + face_string(faces, a.face) + " and " + face_string(faces, b.face) +
                       " both traverse " + edge + " from " + std::to_string(from) + " to " + std::to_string(to));
      }
      topology.face_edges(b.face, b.local) = e;
      topology.opposite_vertex(a.face, a.local) = faces(b.face, b.local);
      topology.opposite_vertex(b.face, b.local) = faces(a.face, a.local);
      edges.push_back({low, high, a.face, b.face});
    }
    begin = end;
  }

  topology.edges.resize(static_cast<Eigen::Index>(edges.size()), 2);
  topology.edge_faces.resize(static_cast<Eigen::Index>(edges.size()), 2);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    topology.edges.row(e) << edges[e][0], edges[e][1];
    topology.edge_faces.row(e) << edges[e][2], edges[e][3];
  }
  return topology;
}

}  // namespace shellnewton
