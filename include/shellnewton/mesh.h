#pragma once
/// @file
/// Triangle meshes: a plain Eigen representation, file I/O (shellnewton's own
/// PLY, OBJ and OFF readers and PLY writer, src/mesh/io.cpp), the topology the
/// energies need, and input validation.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace shellnewton {

/// #V by 3 vertex positions. Row-major, so that the data is the flat vector
/// (x0, y0, z0, x1, ...) the solvers work on.
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #F by 3 zero-based vertex indices of the triangles, counter-clockwise.
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct Mesh {
  Vertices vertices;
  Faces faces;
};

/// Reads a triangle mesh from PLY (ASCII or binary, either byte order), OBJ or
/// OFF; the format is chosen by the file extension (.ply, .obj, .off, any case).
/// Positions are read in double precision, except that PLY values declared
/// `float` are float values (ASCII ones are rounded to float, as in a binary
/// file). Faces are returned exactly as the file lists them: polygons are
/// rejected, never split, and bad connectivity is never repaired.
/// Throws InputError ("<path>: <reason>", one line naming the element and, for
/// text formats, the line) for a missing, empty, unreadable or malformed file,
/// an unknown extension, no vertices or no faces, a face that is not a
/// triangle, or an out-of-range index. The geometry and the connectivity are
/// not validated here: see validate_shell() and build_topology().
Mesh read_mesh(const std::string& path);

/// A named scalar per face, written as a PLY face property.
struct FaceProperty {
  std::string name;
  Eigen::VectorXd values;  ///< #F values
};

/// Writes `mesh` as binary little-endian PLY (double positions, `uchar int`
/// vertex_indices), with one `double` face property per entry of
/// `face_properties`, in that order after vertex_indices. The file is written
/// beside `path` and renamed over it, so a failure leaves an existing file intact.
/// Throws InputError when the file cannot be written, a property does not have
/// #F values, its name is not a valid PLY name or is repeated, or a face refers
/// to a vertex out of range.
void write_ply(const std::string& path, const Mesh& mesh,
               const std::vector<FaceProperty>& face_properties = {});

/// Edge-based connectivity of a consistently oriented, edge-manifold triangle mesh.
/// Local convention (docs/model.md): edge i of a face is opposite its vertex i, from
/// vertex i+1 to vertex i+2 (mod 3).
struct Topology {
  int num_vertices = 0;
  Faces faces;
  /// #E by 2 endpoints of each undirected edge (first < second), edges in
  /// ascending (first, second) order.
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> edges;
  /// #E by 2 faces of each edge, the lower index first; the second is -1 on a
  /// boundary edge.
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> edge_faces;
  /// #F by 3: face_edges(f, i) is the edge opposite vertex i of face f.
  Faces face_edges;
  /// #F by 3: opposite_vertex(f, i) is the vertex of the neighbour across edge i
  /// of face f that is not on that edge, or -1 when edge i is a boundary edge.
  Faces opposite_vertex;
  /// Indices (into edges) of the boundary edges, ascending.
  std::vector<int> boundary_edges;

  int num_faces() const { return static_cast<int>(faces.rows()); }
  int num_edges() const { return static_cast<int>(edges.rows()); }
};

/// Builds the topology of `faces` over `num_vertices` vertices in O(F log F).
/// Throws InputError ("<name>: <reason>") for an index out of range, a face with
/// a repeated vertex, a duplicated face (same three vertices, in any order), an
/// edge shared by more than two faces, or two faces that traverse a shared edge
/// in the same direction (inconsistent orientation). Vertices without faces, and
/// vertices where two fans meet, are allowed.
Topology build_topology(const Faces& faces, int num_vertices, const std::string& name);

/// Throws InputError ("<name>: <reason>") when the mesh has no faces, a
/// coordinate is NaN or infinite, a face refers to a vertex out of range, or a
/// triangle is degenerate (zero area up to round-off: twice its area is at most
/// 1e-12 times its longest edge squared), or a vertex belongs to no face (it
/// would carry no energy and make the Hessian singular), naming the first bad
/// vertex or face. Every shell of a path is the undeformed shell of some step (or of the
/// reversed path), so every input shell must pass.
void validate_shell(const Mesh& mesh, const std::string& name);

/// Throws InputError when `b` does not have the connectivity of `a` (vertex
/// count, face count, or a face whose vertex list differs; the message names
/// the first such face and both files). A face listed with its vertices
/// rotated cyclically ((1 2 0) for (0 1 2)) is the same oriented triangle and
/// passes; a reversed one does not. Use the faces of `a` for both meshes.
void check_same_connectivity(const Mesh& a, const std::string& name_a, const Mesh& b,
                             const std::string& name_b);

/// Reads a fixed-vertex file: zero-based vertex indices, one a line (blank
/// lines and lines starting with '#' ignored). Returns the sorted, unique
/// indices. Throws InputError for a missing file, a malformed line, or an index
/// outside [0, num_vertices).
std::vector<int> read_vertex_indices(const std::string& path, int num_vertices);

}  // namespace shellnewton
