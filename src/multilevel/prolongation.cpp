// Hierarchy::prolongate: the vertices that level l+1 has and level l lacks
// are re-inserted in the reverse order of their collapses, so that the
// one-ring each one had when it was removed is already placed; each follows
// the best map of that ring from a reference shell (the level's start shell,
// the linear interpolation, or its end shell) to the current shell: exact for
// affine, hence rigid, images of the start shell.

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <iterator>
#include <limits>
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
/// How many rings beyond the one-ring a support may reach out to.
constexpr int kMaximumWidening = 3;

bool spans_three_dimensions(const Eigen::Vector3d& singular_values) {
  return singular_values(2) > kFlatRatio * singular_values(0);
}

Eigen::MatrixX3d centred(const Eigen::MatrixX3d& points) { return points.rowwise() - points.colwise().mean(); }

/// Where a vertex goes, and how well the map that takes it there fits its support.
struct Placement {
  Eigen::Vector3d position;
  double misfit;  ///< ‖support now − map(support in the reference)‖, relative to the support's extent
};

/// Where `x_reference` goes when the points `ring_reference` (m by 3) move
/// to `ring_now`. Where the ring moves by an affine map (to round-off) and
/// spans three dimensions, by that map: so affine images are exact.
/// Otherwise (a ring that bends, or a flat one) by the least-squares affine
/// map of the ring's best-fit plane, extended along the plane's normal by the
/// image normal scaled by the root of the area change, so the vertex's height
/// over the plane turns with the ring (a rotation for a rigid motion) rather
/// than follow the ill-determined normal column of a 3-D fit. A collinear
/// ring only translates.
Placement follow_ring(const Eigen::MatrixX3d& ring_reference, const Eigen::MatrixX3d& ring_now,
                      const Eigen::Vector3d& x_reference) {
  const Eigen::Vector3d centre_reference = ring_reference.colwise().mean().transpose();
  const Eigen::Vector3d centre_now = ring_now.colwise().mean().transpose();
  const Eigen::MatrixX3d p_reference = centred(ring_reference), p_now = centred(ring_now);
  const double extent = std::max(p_now.norm(), std::numeric_limits<double>::min());
  const auto placed_by = [&](const Eigen::Matrix3d& map) {
    return Placement{centre_now + map * (x_reference - centre_reference),
                     (p_now - p_reference * map.transpose()).norm() / extent};
  };
  // Dynamic columns: Eigen computes a thin U only for those.
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(p_reference), Eigen::ComputeThinU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  if (!(sigma(1) > kFlatRatio * sigma(0))) return placed_by(Eigen::Matrix3d::Identity());

  // A = P_nowᵀ U Σ⁻¹ Vᵀ on the plane of the two largest singular values.
  Eigen::Matrix3d plane_map = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 2; ++i)
    plane_map += (p_now.transpose() * svd.matrixU().col(i) / sigma(i)) * svd.matrixV().col(i).transpose();
  if (spans_three_dimensions(sigma)) {
    const Placement affine = placed_by(
        plane_map + (p_now.transpose() * svd.matrixU().col(2) / sigma(2)) * svd.matrixV().col(2).transpose());
    if (affine.misfit <= kAffineMisfit) return affine;
  }
  const Eigen::Vector3d v0 = svd.matrixV().col(0), v1 = svd.matrixV().col(1);
  const Eigen::Vector3d image_normal = (plane_map * v0).cross(plane_map * v1);
  const double area_change = image_normal.norm();
  if (area_change > 0.0) plane_map += (image_normal / std::sqrt(area_change)) * v0.cross(v1).transpose();
  return placed_by(plane_map);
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
  // vertices of the next rings on level l+1 that are placed before it.
  std::vector<std::vector<int>> neighbours(static_cast<std::size_t>(n_fine));
  for (int e = 0; e < fine.topology.num_edges(); ++e) {
    neighbours[static_cast<std::size_t>(fine.topology.edges(e, 0))].push_back(fine.topology.edges(e, 1));
    neighbours[static_cast<std::size_t>(fine.topology.edges(e, 1))].push_back(fine.topology.edges(e, 0));
  }
  std::vector<char> placed(static_cast<std::size_t>(n_fine), 0);
  for (int v : coarse.finest_vertex) placed[static_cast<std::size_t>(fine_of(v))] = 1;
  const auto rows_of = [](const Vertices& x, const std::vector<int>& vertices) {
    Eigen::MatrixX3d rows(static_cast<Eigen::Index>(vertices.size()), 3);
    for (std::size_t r = 0; r < vertices.size(); ++r) rows.row(static_cast<Eigen::Index>(r)) = x.row(vertices[r]);
    return rows;
  };
  struct Insertion {
    int vertex;
    std::vector<int> support;
  };
  std::vector<Insertion> insertions;
  const auto first = static_cast<std::size_t>(level_collapse_end_[static_cast<std::size_t>(l + 1)]);
  for (auto j = static_cast<std::size_t>(level_collapse_end_[static_cast<std::size_t>(l)]); j-- > first;) {
    const Collapse& collapse = collapses_[j];
    Insertion insertion{fine_of(collapse.removed), {}};
    std::vector<int>& support = insertion.support;
    for (int f = 0; f < collapse.faces_before.rows(); ++f)
      for (int i = 0; i < 3; ++i)
        if (collapse.faces_before(f, i) != collapse.removed) support.push_back(fine_of(collapse.faces_before(f, i)));
    std::sort(support.begin(), support.end());
    support.erase(std::unique(support.begin(), support.end()), support.end());
    // Widen ring by ring (through placed and unplaced vertices alike, taking
    // the placed ones) until the support will do, at most kMaximumWidening rings.
    std::vector<int> frontier = support;
    std::vector<int> visited = support;
    visited.push_back(insertion.vertex);
    std::sort(visited.begin(), visited.end());
    for (int widening = 0; widening < kMaximumWidening && !frontier.empty(); ++widening) {
      const Eigen::JacobiSVD<Eigen::MatrixX3d> svd(centred(rows_of(fine.start, support)));
      if (spans_three_dimensions(svd.singularValues()) && support.size() >= kMinimumSupport) break;
      std::vector<int> next;
      for (int r : frontier)
        for (int w : neighbours[static_cast<std::size_t>(r)])
          if (!std::binary_search(visited.begin(), visited.end(), w)) next.push_back(w);
      std::sort(next.begin(), next.end());
      next.erase(std::unique(next.begin(), next.end()), next.end());
      for (int w : next)
        if (placed[static_cast<std::size_t>(w)]) support.push_back(w);
      std::vector<int> merged;
      std::merge(visited.begin(), visited.end(), next.begin(), next.end(), std::back_inserter(merged));
      visited = std::move(merged);
      frontier = std::move(next);
    }
    placed[static_cast<std::size_t>(insertion.vertex)] = 1;
    insertions.push_back(std::move(insertion));
  }

  const std::size_t last = coarse_shells.size() - 1;
  std::vector<Vertices> shells(coarse_shells.size());
  shells.front() = fine.start;
  shells.back() = fine.end;
  for (std::size_t k = 1; k < last; ++k) {
    const double t = static_cast<double>(k) / static_cast<double>(last);
    // The references a support's motion is measured from: the start shell
    // (so rigid and affine images of it are exact), the linear interpolation
    // at t (so a path near it stays near it), the end shell. Each vertex
    // follows the one whose map fits its support best.
    const std::array<Vertices, 3> references = {fine.start, (1.0 - t) * fine.start + t * fine.end, fine.end};
    Vertices& x = shells[k];
    x.resize(n_fine, 3);
    for (int i = 0; i < n_coarse; ++i) x.row(fine_of(coarse.finest_vertex[static_cast<std::size_t>(i)])) = coarse_shells[k].row(i);
    for (const Insertion& insertion : insertions) {
      const Eigen::MatrixX3d support_now = rows_of(x, insertion.support);
      Placement best{Eigen::Vector3d::Zero(), std::numeric_limits<double>::infinity()};
      for (const Vertices& reference : references) {
        const Placement placement = follow_ring(rows_of(reference, insertion.support), support_now,
                                                reference.row(insertion.vertex).transpose());
        // Exact fits are equal: the first reference (the start shell) wins.
        const double misfit = placement.misfit <= kAffineMisfit ? 0.0 : placement.misfit;
        if (misfit < best.misfit) best = {placement.position, misfit};
      }
      x.row(insertion.vertex) = best.position.transpose();
    }
    for (int v : fine.fixed_vertices) x.row(v) = references[1].row(v);
  }
  return shells;
}

}  // namespace shellnewton
