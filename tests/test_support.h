#pragma once
/// @file
/// Helpers shared by the energy tests: central finite differences, block-wise
/// comparison of derivatives (so a failure names the block), random
/// well-shaped stencils and rigid motions, and face stencils cut out of the
/// bundled meshes. Everything random takes an explicitly seeded generator.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <shellnewton/mesh.h>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "stencil.h"

#ifndef SHELLNEWTON_DATA_DIR
#error "test_support.h needs SHELLNEWTON_DATA_DIR (set by shellnewton_test in tests/CMakeLists.txt)"
#endif

namespace shellnewton::test_support {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using kernels::Mat3;
using kernels::Vec3;
using Rng = std::mt19937_64;
using ScalarFunction = std::function<double(const VectorXd&)>;
using VectorFunction = std::function<VectorXd(const VectorXd&)>;
constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------
// Index sets

inline std::vector<int> all_indices(int n) {
  std::vector<int> indices(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) indices[static_cast<std::size_t>(i)] = i;
  return indices;
}

/// `count` distinct indices of [0, n), ascending (all of them when count >= n).
inline std::vector<int> random_indices(int n, int count, Rng& rng) {
  std::vector<int> indices = all_indices(n);
  if (count >= n) return indices;
  std::shuffle(indices.begin(), indices.end(), rng);
  indices.resize(static_cast<std::size_t>(count));
  std::sort(indices.begin(), indices.end());
  return indices;
}

inline VectorXd select_rows(const VectorXd& v, const std::vector<int>& indices) {
  VectorXd out(static_cast<Eigen::Index>(indices.size()));
  for (std::size_t r = 0; r < indices.size(); ++r) out[static_cast<Eigen::Index>(r)] = v[indices[r]];
  return out;
}

inline MatrixXd select_columns(const MatrixXd& m, const std::vector<int>& indices) {
  MatrixXd out(m.rows(), static_cast<Eigen::Index>(indices.size()));
  for (std::size_t c = 0; c < indices.size(); ++c) out.col(static_cast<Eigen::Index>(c)) = m.col(indices[c]);
  return out;
}

inline MatrixXd select_columns(const Eigen::SparseMatrix<double>& m, const std::vector<int>& indices) {
  MatrixXd out = MatrixXd::Zero(m.rows(), static_cast<Eigen::Index>(indices.size()));
  for (std::size_t c = 0; c < indices.size(); ++c) {
    const Eigen::SparseMatrix<double> column = m.col(indices[c]);
    for (Eigen::SparseMatrix<double>::InnerIterator it(column, 0); it; ++it)
      out(it.row(), static_cast<Eigen::Index>(c)) = it.value();
  }
  return out;
}

// ---------------------------------------------------------------------------
// Central finite differences: error O(h²) from truncation plus O(ε|f|/h)
// from round-off, so h ≈ 1e-5 × (length scale) balances them near 1e-10.

/// Column r: (g(x + h e_i) − g(x − h e_i)) / 2h with i = indices[r].
inline MatrixXd central_jacobian(const VectorFunction& g, const VectorXd& x, double h,
                                 const std::vector<int>& indices) {
  MatrixXd out;
  VectorXd y = x;
  for (std::size_t r = 0; r < indices.size(); ++r) {
    const int i = indices[r];
    y[i] = x[i] + h;
    const VectorXd plus = g(y);
    y[i] = x[i] - h;
    const VectorXd minus = g(y);
    y[i] = x[i];
    if (r == 0) out.resize(plus.size(), static_cast<Eigen::Index>(indices.size()));
    out.col(static_cast<Eigen::Index>(r)) = (plus - minus) / (2.0 * h);
  }
  return out;
}

/// Entry r: (f(x + h e_i) − f(x − h e_i)) / 2h with i = indices[r].
inline VectorXd central_gradient(const ScalarFunction& f, const VectorXd& x, double h,
                                 const std::vector<int>& indices) {
  const auto as_vector = [&f](const VectorXd& y) { return VectorXd::Constant(1, f(y)); };
  return central_jacobian(as_vector, x, h, indices).row(0).transpose();
}

inline VectorXd central_gradient(const ScalarFunction& f, const VectorXd& x, double h) {
  return central_gradient(f, x, h, all_indices(static_cast<int>(x.size())));
}

inline MatrixXd central_jacobian(const VectorFunction& g, const VectorXd& x, double h) {
  return central_jacobian(g, x, h, all_indices(static_cast<int>(x.size())));
}

// ---------------------------------------------------------------------------
// Comparisons

inline double max_abs(const MatrixXd& m) { return m.size() == 0 ? 0.0 : m.cwiseAbs().maxCoeff(); }

/// A named rectangle of a matrix (a segment of a vector when cols == 1).
struct Block {
  std::string name;
  int row = 0, rows = 0, col = 0, cols = 0;
};

/// The blocks of a square matrix whose rows and columns are split into the
/// named consecutive parts, e.g. {{"undeformed", 9}, {"deformed", 9}} gives
/// undeformed–undeformed, undeformed–deformed, deformed–undeformed, deformed–deformed.
inline std::vector<Block> square_blocks(const std::vector<std::pair<std::string, int>>& parts) {
  std::vector<Block> blocks;
  int row = 0;
  for (const auto& [row_name, rows] : parts) {
    int col = 0;
    for (const auto& [col_name, cols] : parts) {
      blocks.push_back({row_name + "–" + col_name, row, rows, col, cols});
      col += cols;
    }
    row += rows;
  }
  return blocks;
}

/// The blocks of a matrix with `rows` rows whose columns are split into named parts.
inline std::vector<Block> column_blocks(int rows, const std::vector<std::pair<std::string, int>>& parts) {
  std::vector<Block> blocks;
  int col = 0;
  for (const auto& [name, cols] : parts) {
    blocks.push_back({name, 0, rows, col, cols});
    col += cols;
  }
  return blocks;
}

/// The segments of a vector split into named parts.
inline std::vector<Block> segment_blocks(const std::vector<std::pair<std::string, int>>& parts) {
  std::vector<Block> blocks;
  int row = 0;
  for (const auto& [name, rows] : parts) {
    blocks.push_back({name, row, rows, 0, 1});
    row += rows;
  }
  return blocks;
}

/// Passes when every block satisfies |actual − expected| <= rel_tol · scale entrywise,
/// scale = max(|actual|, |expected|) over the WHOLE matrix, and at least
/// `floor`: finite-difference error is proportional to the size of the
/// function and its derivatives, not of the block. The floor is the natural
/// size of the derivative (e.g. energy / length), for configurations where it
/// happens to vanish (at a minimum, on flat stencils). A failure lists each
/// failing block with its worst entry.
inline ::testing::AssertionResult agree_blockwise(const MatrixXd& actual, const MatrixXd& expected,
                                                  const std::vector<Block>& blocks, double rel_tol,
                                                  double floor = 0.0) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols())
    return ::testing::AssertionFailure() << "shape " << actual.rows() << "x" << actual.cols() << " vs "
                                         << expected.rows() << "x" << expected.cols();
  if (!actual.allFinite() || !expected.allFinite())
    return ::testing::AssertionFailure() << "non-finite entries";
  const double scale = std::max({max_abs(actual), max_abs(expected), floor});
  const double bound = rel_tol * scale;
  std::ostringstream failures;
  bool ok = true;
  for (const Block& b : blocks) {
    const MatrixXd diff =
        (actual.block(b.row, b.col, b.rows, b.cols) - expected.block(b.row, b.col, b.rows, b.cols)).cwiseAbs();
    Eigen::Index r = 0, c = 0;
    const double worst = diff.size() ? diff.maxCoeff(&r, &c) : 0.0;
    if (worst <= bound) continue;
    ok = false;
    failures << "\n  block " << b.name << ": max error " << worst << " at (" << b.row + r << ", " << b.col + c
             << "): got " << actual(b.row + r, b.col + c) << ", expected " << expected(b.row + r, b.col + c);
  }
  if (ok) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "bound " << bound << " = " << rel_tol << " x scale " << scale
                                       << failures.str();
}

/// max |actual − expected| / scale over the whole matrix, scale as in agree_blockwise
/// (for reporting measured errors).
inline double relative_error(const MatrixXd& actual, const MatrixXd& expected, double floor = 0.0) {
  const double scale = std::max({max_abs(actual), max_abs(expected), floor});
  return scale > 0.0 ? max_abs(actual - expected) / scale : 0.0;
}

/// The largest |entry| of a sparse matrix (never densify a big Hessian).
inline double max_abs(const Eigen::SparseMatrix<double>& m) {
  double worst = 0.0;
  for (int k = 0; k < m.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(m, k); it; ++it) worst = std::max(worst, std::abs(it.value()));
  return worst;
}

/// |H − Hᵀ| <= rel_tol · max(max|H|, floor) entrywise.
inline ::testing::AssertionResult is_symmetric(const MatrixXd& h, double rel_tol, double floor = 0.0) {
  if (h.rows() != h.cols()) return ::testing::AssertionFailure() << "not square";
  const MatrixXd asym = (h - h.transpose()).cwiseAbs();
  Eigen::Index r = 0, c = 0;
  const double worst = asym.maxCoeff(&r, &c);
  if (worst <= rel_tol * std::max(max_abs(h), floor)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "H(" << r << ", " << c << ") = " << h(r, c) << " but H(" << c << ", " << r
                                       << ") = " << h(c, r) << " (max |H| = " << max_abs(h) << ")";
}

/// Errors max|estimate(h) − exact| for h = h0, h0/2, …, h0/2^(levels−1).
inline std::vector<double> error_sequence(const std::function<MatrixXd(double)>& estimate, const MatrixXd& exact,
                                          double h0, int levels) {
  std::vector<double> errors;
  double h = h0;
  for (int l = 0; l < levels; ++l, h *= 0.5) errors.push_back(max_abs(estimate(h) - exact));
  return errors;
}

/// Passes when each halving of h divides the error by a factor in [lo, hi]
/// (4 for a central difference against the exact derivative; a wrong
/// derivative leaves an h-independent error, ratio → 1).
inline ::testing::AssertionResult decreases_quadratically(const std::vector<double>& errors, double lo = 3.5,
                                                          double hi = 4.5) {
  std::ostringstream all;
  for (double e : errors) all << " " << e;
  for (std::size_t l = 0; l + 1 < errors.size(); ++l) {
    const double ratio = errors[l] / errors[l + 1];
    if (!(ratio >= lo && ratio <= hi))
      return ::testing::AssertionFailure() << "error ratio " << ratio << " at halving " << l
                                           << " not in [" << lo << ", " << hi << "]; errors:" << all.str();
  }
  return ::testing::AssertionSuccess() << "errors:" << all.str();
}

// ---------------------------------------------------------------------------
// Random geometry

template <int N>
kernels::Vec<N> random_vector(Rng& rng, double scale) {
  std::normal_distribution<double> normal(0.0, scale);
  kernels::Vec<N> v;
  for (int i = 0; i < N; ++i) v[i] = normal(rng);
  return v;
}

inline VectorXd random_vector(Rng& rng, Eigen::Index n, double scale) {
  std::normal_distribution<double> normal(0.0, scale);
  VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = normal(rng);
  return v;
}

/// ‖(A + shift·I) x − b‖ / ‖b‖ for the symmetric A given by its upper triangle.
inline double relative_residual(const Eigen::SparseMatrix<double>& upper, double shift, const VectorXd& x,
                                const VectorXd& b) {
  return (upper.selfadjointView<Eigen::Upper>() * x + shift * x - b).norm() / b.norm();
}

/// A uniformly distributed rotation (a normalised Gaussian quaternion).
inline Mat3 random_rotation(Rng& rng) {
  const kernels::Vec<4> q = random_vector<4>(rng, 1.0).normalized();
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
}

struct RigidMotion {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();

  Vec3 operator()(const Vec3& p) const { return rotation * p + translation; }
  /// Applied to every point of a flat (x0, y0, z0, x1, ...) vector.
  VectorXd operator()(const VectorXd& points) const {
    VectorXd out(points.size());
    for (Eigen::Index v = 0; v < points.size() / 3; ++v)
      out.segment<3>(3 * v) = (*this)(Vec3(points.segment<3>(3 * v)));
    return out;
  }
  Vertices operator()(const Vertices& points) const {
    Vertices out(points.rows(), 3);
    for (Eigen::Index v = 0; v < points.rows(); ++v) out.row(v) = (*this)(Vec3(points.row(v).transpose())).transpose();
    return out;
  }
};

inline RigidMotion random_rigid_motion(Rng& rng, double translation_scale) {
  return {random_rotation(rng), random_vector<3>(rng, translation_scale)};
}

/// The component of `gradient` (3 per point) along the infinitesimal rigid
/// motions of `points`: the net force |Σ g_v| and the net torque
/// |Σ (p_v − c) × g_v| / ρ (c the centroid, ρ the RMS radius, so both are
/// forces). Returns the larger; compare with ε-multiples of Σ |g_v|.
inline double rigid_motion_component(const VectorXd& points, const VectorXd& gradient) {
  const Eigen::Index n = points.size() / 3;
  Vec3 centroid = Vec3::Zero();
  for (Eigen::Index v = 0; v < n; ++v) centroid += points.segment<3>(3 * v);
  centroid /= static_cast<double>(n);
  Vec3 force = Vec3::Zero(), torque = Vec3::Zero();
  double radius2 = 0.0;
  for (Eigen::Index v = 0; v < n; ++v) {
    const Vec3 p = points.segment<3>(3 * v) - centroid, g = gradient.segment<3>(3 * v);
    force += g;
    torque += p.cross(g);
    radius2 += p.squaredNorm();
  }
  const double radius = std::sqrt(radius2 / static_cast<double>(n));
  return std::max(force.norm(), torque.norm() / radius);
}

/// Σ_v |g_v|: the scale for rigid_motion_component.
inline double force_scale(const VectorXd& gradient) {
  double sum = 0.0;
  for (Eigen::Index v = 0; v < gradient.size() / 3; ++v) sum += gradient.segment<3>(3 * v).norm();
  return sum;
}

/// A random face stencil (stencil.h) of size ~1: a well-shaped triangle in a
/// random plane and, beyond each edge, a neighbour vertex pushed out of the
/// plane by up to ±`bend` so the stencil is curved but far from folded over.
inline kernels::Vec<18> random_stencil(Rng& rng, double bend = 0.4) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const Mat3 frame = random_rotation(rng);
  const Vec3 center = random_vector<3>(rng, 1.0);
  kernels::Vec<18> q;
  Vec3 p[3];
  for (int k = 0; k < 3; ++k) {
    const double angle = 2.0 * kPi * k / 3.0 + 0.3 * uniform(rng);
    const double radius = 1.0 + 0.2 * uniform(rng);
    p[k] = Vec3(radius * std::cos(angle), radius * std::sin(angle), 0.0);
  }
  for (int i = 0; i < 3; ++i) {
    const Vec3 a = p[(i + 1) % 3], b = p[(i + 2) % 3];
    const Vec3 mid = 0.5 * (a + b);
    const Vec3 out = (mid - (p[0] + p[1] + p[2]) / 3.0).normalized();
    const Vec3 opposite = mid + (0.8 + 0.3 * uniform(rng)) * out + 0.2 * uniform(rng) * (b - a) +
                          Vec3(0.0, 0.0, bend * uniform(rng));
    q.segment<3>(9 + 3 * i) = frame * opposite + center;
  }
  for (int k = 0; k < 3; ++k) q.segment<3>(3 * k) = frame * p[k] + center;
  return q;
}

/// Mask with neighbour i present iff bit i of `bits` is set (bits in [0, 8)).
inline kernels::NeighborMask mask_from_bits(int bits) {
  kernels::NeighborMask mask;
  for (int i = 0; i < 3; ++i) mask.present[i] = (bits >> i) & 1;
  return mask;
}

inline std::string mask_name(const kernels::NeighborMask& mask) {
  std::string s = "neighbours present: ";
  for (int i = 0; i < 3; ++i) s += mask.present[i] ? std::to_string(i) : "-";
  return s;
}

/// The longest edge of the triangle in the first 9 coordinates.
template <typename Derived>
double longest_edge(const Eigen::MatrixBase<Derived>& triangle) {
  double longest = 0.0;
  for (int k = 0; k < 3; ++k)
    longest = std::max(longest, (triangle.template segment<3>(3 * ((k + 1) % 3)) -
                                 triangle.template segment<3>(3 * k)).norm());
  return longest;
}

// ---------------------------------------------------------------------------
// Bundled meshes

inline std::string data_path(const std::string& relative) { return std::string(SHELLNEWTON_DATA_DIR) + "/" + relative; }

inline Mesh load_mesh(const std::string& relative) { return read_mesh(data_path(relative)); }

/// The flat (x0, y0, z0, x1, ...) coordinates of `v`, and back.
inline VectorXd flatten(const Vertices& v) { return Eigen::Map<const VectorXd>(v.data(), v.size()); }
inline Vertices unflatten(const VectorXd& x) {
  return Eigen::Map<const Vertices>(x.data(), x.size() / 3, 3);
}

/// A face stencil cut out of a mesh; absent neighbour slots hold zeros.
struct FaceStencil {
  kernels::Vec<18> q;
  kernels::NeighborMask mask;
};

inline FaceStencil face_stencil(const Topology& topology, const Vertices& vertices, int face) {
  FaceStencil s;
  s.q.setZero();
  for (int k = 0; k < 3; ++k) s.q.segment<3>(3 * k) = vertices.row(topology.faces(face, k)).transpose();
  for (int i = 0; i < 3; ++i) {
    const int opposite = topology.opposite_vertex(face, i);
    s.mask.present[i] = opposite >= 0;
    if (opposite >= 0) s.q.segment<3>(9 + 3 * i) = vertices.row(opposite).transpose();
  }
  return s;
}

/// Faces with at least one boundary edge, ascending.
inline std::vector<int> boundary_faces(const Topology& topology) {
  std::vector<int> faces;
  for (int f = 0; f < topology.num_faces(); ++f)
    if ((topology.opposite_vertex.row(f).array() < 0).any()) faces.push_back(f);
  return faces;
}

/// The mean edge length: the length scale for finite-difference steps.
inline double mean_edge_length(const Topology& topology, const Vertices& vertices) {
  double sum = 0.0;
  for (int e = 0; e < topology.num_edges(); ++e)
    sum += (vertices.row(topology.edges(e, 0)) - vertices.row(topology.edges(e, 1))).norm();
  return sum / topology.num_edges();
}

/// Two shells with one connectivity, as the energies take them.
struct ShellPair {
  std::string name;
  Topology topology;
  Vertices undeformed, deformed;
};

/// Two bundled meshes with the same connectivity (checked).
inline ShellPair load_pair(const std::string& undeformed, const std::string& deformed) {
  const Mesh a = load_mesh(undeformed), b = load_mesh(deformed);
  check_same_connectivity(a, undeformed, b, deformed);
  return {undeformed + " -> " + deformed, build_topology(a.faces, static_cast<int>(a.vertices.rows()), undeformed),
          a.vertices, b.vertices};
}

/// A bundled mesh against itself with every coordinate moved by a Gaussian
/// of standard deviation `scale` × the mean edge length.
inline ShellPair perturbed_pair(const std::string& mesh, double scale, Rng& rng) {
  const Mesh a = load_mesh(mesh);
  ShellPair pair{mesh + " -> perturbed", build_topology(a.faces, static_cast<int>(a.vertices.rows()), mesh),
                 a.vertices, a.vertices};
  const double step = scale * mean_edge_length(pair.topology, a.vertices);
  pair.deformed += unflatten(random_vector(rng, a.vertices.size(), step));
  return pair;
}

/// `count` random faces and `boundary` random faces with a boundary edge
/// (fewer if the mesh has fewer), ascending and distinct.
inline std::vector<int> sample_faces(const Topology& topology, int count, int boundary, Rng& rng) {
  std::vector<int> faces = random_indices(topology.num_faces(), count, rng);
  const std::vector<int> on_boundary = boundary_faces(topology);
  for (int k : random_indices(static_cast<int>(on_boundary.size()), boundary, rng))
    faces.push_back(on_boundary[static_cast<std::size_t>(k)]);
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

}  // namespace shellnewton::test_support
