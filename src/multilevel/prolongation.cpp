// Hierarchy::prolongate: the vertices that level l+1 has and level l lacks
// are re-inserted in the reverse order of their collapses, so that the
// one-ring each one had when it was removed is already placed; each follows
// the best affine map of that ring from the level's end shells to the
// current shell: from the start shell with weight 1 − t and from the end
// shell with weight t (shell k of K, t = k/K), so that shells near the end
// carry the end shell's detail (the finger's coarse geodesic, 955 → 2046
// vertices, K = 8: E of the prolongated path 0.049 where the start shell
// alone gave 0.20; the fine minimum is 0.046). Exact for affine, hence
// rigid, images of the start shell when the end shell is one too.

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>

namespace shellnewton {
namespace {

/// Below this ratio of singular values (smallest to largest) the ring counts
/// as flat in that direction: the least-squares map there would amplify
/// round-off by more than 1/kFlatRatio.
constexpr double kFlatRatio = 1e-3;
/// A ring whose least-squares affine image misses its points by less than
/// this (relative) moves affinely, up to round-off.
constexpr double kAffineMisfit = 1e-10;
/// Fewer points than this do not over-determine a 3-D affine map enough to
/// judge its misfit.
constexpr std::size_t kMinimumSupport = 6;

bool spans_three_dimensions(const Eigen::JacobiSVD<Eigen::MatrixX3d>& svd) {
  return svd.singularValues()(2) > kFlatRatio * svd.singularValues()(0);
}

Eigen::MatrixX3d centred(const Eigen::MatrixX3d& points) { return points.rowwise() - points.colwise().mean(); }

/// Where `x_start` goes when the points `ring_start` (m by 3) move to
/// `ring_now`. Where the ring moves by an affine map (to round-off) and spans
/// three dimensions, by that map: so affine images are exact. Otherwise (a
/// ring that bends, or a flat one) by the least-squares affine map of the
/// ring's best-fit plane, extended along the plane's normal by the image
/// normal scaled by the root of the area change, so the vertex's height
/// over the plane turns with the ring (a rotation for a rigid motion) rather
/// than follow the ill-determined normal column of a 3-D fit. A collinear
/// ring only translates.
Eigen::Vector3d follow_ring(const Eigen::MatrixX3d& ring_start, const Eigen::MatrixX3d& ring_now,
                            const Eigen::Vector3d& x_start) {
  const Eigen::Vector3d centre_start = ring_start.colwise().mean().transpose();
  const Eigen::Vector3d centre_now = ring_now.colwise().mean().transpose();
  const Eigen::MatrixX3d p_start = centred(ring_start), p_now = centred(ring_now);
  const Eigen::JacobiSVD<Eigen::MatrixX3d> svd(p_start, Eigen::ComputeThinU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  const Eigen::Vector3d offset = x_start - centre_start;
  if (!(sigma(1) > kFlatRatio * sigma(0))) return centre_now + offset;

  // A = P_nowᵀ U Σ⁻¹ Vᵀ on the plane of the two largest singular values.
  Eigen::Matrix3d plane_map = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 2; ++i)
    plane_map += (p_now.transpose() * svd.matrixU().col(i) / sigma(i)) * svd.matrixV().col(i).transpose();
  if (spans_three_dimensions(svd)) {
    const Eigen::Matrix3d map =
        plane_map + (p_now.transpose() * svd.matrixU().col(2) / sigma(2)) * svd.matrixV().col(2).transpose();
    const double misfit = (p_now - p_start * map.transpose()).norm();
    if (misfit <= kAffineMisfit * p_now.norm()) return centre_now + map * offset;
  }
  const Eigen::Vector3d v0 = svd.matrixV().col(0), v1 = svd.matrixV().col(1);
  const Eigen::Vector3d image_normal = (plane_map * v0).cross(plane_map * v1);
  const double area_change = image_normal.norm();
  if (area_change > 0.0) plane_map += (image_normal / std::sqrt(area_change)) * v0.cross(v1).transpose();
  return centre_now + plane_map * offset;
}

}  // namespace

std::vector<Vertices> Hierarchy::prolongate(int l, const std::vector<Vertices>& coarse_shells) const {
  if (l < 0 || l + 1 >= num_levels())
    throw InputError("prolongation: level " + std::to_string(l) + " has no finer level (the hierarchy has " +
                     std::to_string(num_levels()) + " levels)");
  if (coarse_shells.size() < 2)
    throw InputError("prolongation: a path needs at least 2 shells, got " + std::to_string(coarse_shells.size()));
  const Level& coarse = level(l);
  const Level& fine = level(l + 1);
  const int n_coarse = coarse.topology.num_vertices, n_fine = fine.topology.num_vertices;
  for (std::size_t k = 0; k < coarse_shells.size(); ++k)
    if (coarse_shells[k].rows() != n_coarse)
      throw InputError("prolongation: shell " + std::to_string(k) + " has " +
                       std::to_string(coarse_shells[k].rows()) + " vertices, level " + std::to_string(l) +
                       " has " + std::to_string(n_coarse));

  std::vector<int> fine_index(static_cast<std::size_t>(levels_.back().topology.num_vertices), -1);
  for (int i = 0; i < n_fine; ++i) fine_index[static_cast<std::size_t>(fine.finest_vertex[static_cast<std::size_t>(i)])] = i;
  const auto fine_of = [&](int finest) { return fine_index[static_cast<std::size_t>(finest)]; };

  // The re-inserted vertices, in order, each with the vertices its position
  // follows (fine numbering): its one-ring when it was removed, and where that
  // ring is flat (always for three neighbours) or too small to tell an affine
  // motion from a bending one (an affine map fits any four points), also the
  // ring's neighbours that are placed before it.
  std::vector<std::vector<int>> neighbours(static_cast<std::size_t>(n_fine));
  for (int e = 0; e < fine.topology.num_edges(); ++e) {
    neighbours[static_cast<std::size_t>(fine.topology.edges(e, 0))].push_back(fine.topology.edges(e, 1));
    neighbours[static_cast<std::size_t>(fine.topology.edges(e, 1))].push_back(fine.topology.edges(e, 0));
  }
  std::vector<char> placed(static_cast<std::size_t>(n_fine), 0);
  for (int v : coarse.finest_vertex) placed[static_cast<std::size_t>(fine_of(v))] = 1;
  const auto rows_of = [](const Vertices& shell, const std::vector<int>& vertices) {
    Eigen::MatrixX3d rows(static_cast<Eigen::Index>(vertices.size()), 3);
    for (std::size_t r = 0; r < vertices.size(); ++r) rows.row(static_cast<Eigen::Index>(r)) = shell.row(vertices[r]);
    return rows;
  };
  struct Insertion {
    int vertex;
    std::vector<int> support;
    Eigen::MatrixX3d support_start, support_end;
  };
  std::vector<Insertion> insertions;
  const auto first = static_cast<std::size_t>(level_collapse_end_[static_cast<std::size_t>(l + 1)]);
  for (auto j = static_cast<std::size_t>(level_collapse_end_[static_cast<std::size_t>(l)]); j-- > first;) {
    const Collapse& collapse = collapses_[j];
    Insertion insertion{fine_of(collapse.removed), {}, {}, {}};
    std::vector<int>& support = insertion.support;
    for (int f = 0; f < collapse.faces_before.rows(); ++f)
      for (int i = 0; i < 3; ++i)
        if (collapse.faces_before(f, i) != collapse.removed) support.push_back(fine_of(collapse.faces_before(f, i)));
    std::sort(support.begin(), support.end());
    support.erase(std::unique(support.begin(), support.end()), support.end());
    const Eigen::JacobiSVD<Eigen::MatrixX3d> ring_svd(centred(rows_of(fine.start, support)));
    if (!spans_three_dimensions(ring_svd) || support.size() < kMinimumSupport) {
      const std::vector<int> ring = support;
      for (int r : ring)
        for (int w : neighbours[static_cast<std::size_t>(r)])
          if (placed[static_cast<std::size_t>(w)] && w != insertion.vertex) support.push_back(w);
      std::sort(support.begin(), support.end());
      support.erase(std::unique(support.begin(), support.end()), support.end());
    }
    insertion.support_start = rows_of(fine.start, support);
    insertion.support_end = rows_of(fine.end, support);
    placed[static_cast<std::size_t>(insertion.vertex)] = 1;
    insertions.push_back(std::move(insertion));
  }

  const std::size_t last = coarse_shells.size() - 1;
  std::vector<Vertices> shells(coarse_shells.size());
  shells.front() = fine.start;
  shells.back() = fine.end;
  for (std::size_t k = 1; k < last; ++k) {
    const double t = static_cast<double>(k) / static_cast<double>(last);
    Vertices& x = shells[k];
    x.resize(n_fine, 3);
    for (int i = 0; i < n_coarse; ++i) x.row(fine_of(coarse.finest_vertex[static_cast<std::size_t>(i)])) = coarse_shells[k].row(i);
    for (const Insertion& insertion : insertions) {
      Eigen::MatrixX3d support_now(static_cast<Eigen::Index>(insertion.support.size()), 3);
      for (std::size_t r = 0; r < insertion.support.size(); ++r)
        support_now.row(static_cast<Eigen::Index>(r)) = x.row(insertion.support[r]);
      const Eigen::Vector3d from_start =
          follow_ring(insertion.support_start, support_now, fine.start.row(insertion.vertex).transpose());
      const Eigen::Vector3d from_end =
          follow_ring(insertion.support_end, support_now, fine.end.row(insertion.vertex).transpose());
      x.row(insertion.vertex) = ((1.0 - t) * from_start + t * from_end).transpose();
    }
    for (int v : fine.fixed_vertices) x.row(v) = (1.0 - t) * fine.start.row(v) + t * fine.end.row(v);
  }
  return shells;
}

}  // namespace shellnewton
