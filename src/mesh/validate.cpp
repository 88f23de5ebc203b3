// Checks on the geometry of an input shell and on the connectivity of a pair.

#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>

#include <Eigen/Geometry>
#include <sstream>
#include <vector>

namespace shellnewton {
namespace {

[[noreturn]] void fail(const std::string& name, const std::string& reason) { throw InputError(name + ": " + reason); }

/// "(a b c)", as the row is stored.
template <typename Row>
std::string row_string(const Row& row) {
  std::ostringstream out;
  out << "(" << row(0) << " " << row(1) << " " << row(2) << ")";
  return out.str();
}

}  // namespace

void validate_shell(const Mesh& mesh, const std::string& name) {
  const Eigen::Index num_vertices = mesh.vertices.rows();
  if (mesh.faces.rows() == 0) fail(name, "the mesh has no faces");
  for (Eigen::Index v = 0; v < num_vertices; ++v)
    if (!mesh.vertices.row(v).allFinite())
      fail(name, "vertex " + std::to_string(v) + " has a non-finite coordinate " + row_string(mesh.vertices.row(v)));

  // The kernels take fourth powers of lengths (Gram determinants): far from
  // unit size they overflow or underflow, and W would be +inf or NaN.
  constexpr double kLargest = 1e50, kSmallestExtent = 1e-50;
  const double largest = mesh.vertices.cwiseAbs().maxCoeff();
  if (largest > kLargest) {
    std::ostringstream reason;
    reason << "coordinates too large: |x| up to " << largest << " (at most 1e50)";
    fail(name, reason.str());
  }

  // Relative to the longest edge, so that the rule does not depend on the scale.
  constexpr double kDegenerate = 1e-12;
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const std::string face = "face " + std::to_string(f) + " " + row_string(mesh.faces.row(f));
    if (mesh.faces.row(f).minCoeff() < 0 || mesh.faces.row(f).maxCoeff() >= num_vertices)
      fail(name, face + " refers to a vertex out of range: the mesh has " + std::to_string(num_vertices) + " vertices");
    Eigen::Vector3d p[3];
    for (int i = 0; i < 3; ++i) p[i] = mesh.vertices.row(mesh.faces(f, i)).transpose();
    Eigen::Vector3d edge[3];  // edge i is opposite corner i
    for (int i = 0; i < 3; ++i) edge[i] = p[(i + 2) % 3] - p[(i + 1) % 3];
    int longest = 0;
    for (int i = 1; i < 3; ++i)
      if (edge[i].squaredNorm() > edge[longest].squaredNorm()) longest = i;
    // The cross product of the two shorter edges loses the least to round-off.
    const double twice_area = edge[(longest + 1) % 3].cross(edge[(longest + 2) % 3]).norm();
    const double longest_squared = edge[longest].squaredNorm();
    if (twice_area <= kDegenerate * longest_squared) {
      std::ostringstream reason;
      reason << face << " is degenerate: twice its area, " << twice_area
             << ", is at most 1e-12 times its longest edge squared, " << longest_squared;
      fail(name, reason.str());
    }
  }
  // After the faces: a mesh shrunk to a point has degenerate faces, named above.
  const double extent = (mesh.vertices.colwise().maxCoeff() - mesh.vertices.colwise().minCoeff()).maxCoeff();
  if (extent < kSmallestExtent) {
    std::ostringstream reason;
    reason << "the mesh is too small: it spans " << extent << " (at least 1e-50)";
    fail(name, reason.str());
  }
  // A vertex in no face has no energy: its unknowns would make the Hessian singular.
  std::vector<bool> used(num_vertices, false);
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f)
    for (int i = 0; i < 3; ++i) used[mesh.faces(f, i)] = true;
  for (Eigen::Index v = 0; v < num_vertices; ++v)
    if (!used[v]) fail(name, "vertex " + std::to_string(v) + " belongs to no face");
}

void check_same_connectivity(const Mesh& a, const std::string& name_a, const Mesh& b, const std::string& name_b) {
  const std::string differs = "connectivity differs from " + name_a + ": ";
  if (b.vertices.rows() != a.vertices.rows())
    fail(name_b,
         differs + std::to_string(b.vertices.rows()) + " vertices instead of " + std::to_string(a.vertices.rows()));
  if (b.faces.rows() != a.faces.rows())
    fail(name_b, differs + std::to_string(b.faces.rows()) + " faces instead of " + std::to_string(a.faces.rows()));
  // A cyclic rotation lists the same oriented triangle (double_square_bent.ply
  // has one); a reversed face does not.
  const auto same_triangle = [](const auto& x, const auto& y) {
    for (int shift = 0; shift < 3; ++shift)
      if (x(0) == y(shift) && x(1) == y((shift + 1) % 3) && x(2) == y((shift + 2) % 3)) return true;
    return false;
  };
  for (Eigen::Index f = 0; f < a.faces.rows(); ++f)
    if (!same_triangle(a.faces.row(f), b.faces.row(f)))
      fail(name_b, differs + "face " + std::to_string(f) + " is " + row_string(a.faces.row(f)) + " in " + name_a +
                       " but " + row_string(b.faces.row(f)) + " in " + name_b);
}

}  // namespace shellnewton
