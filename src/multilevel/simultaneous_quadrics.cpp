// The collapse cost and legality test of the simultaneous decimation: see
// simultaneous_quadrics.h. A halfedge collapse v0 → v1 keeps v1 where it is,
// so the candidate position is known and every test is on the faces around v0.

#include "multilevel/simultaneous_quadrics.h"

#include <Eigen/Geometry>

namespace shellnewton::multilevel {
namespace {

/// Weight of the squared edge length (in mean edge lengths²) beside the
/// quadric errors: on flat or uniformly curved parts the quadrics cannot tell
/// collapses apart, and preferring short edges keeps the level uniform.
constexpr double kEdgeLengthWeight = 1e-3;
/// cos of the largest turn of a face normal in one collapse (60°): a larger
/// turn folds the surface even when no normal reverses.
constexpr double kMaxNormalTurnCosine = 0.5;

Eigen::Vector3d row(const Vertices& positions, int v) { return positions.row(v).transpose(); }

/// true when every angle of triangle (a, b, c) is at least the angle whose
/// cosine is `min_angle_cosine` (each angle's cosine at most that).
bool angles_at_least(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                     double min_angle_cosine) {
  const std::array<Eigen::Vector3d, 3> corner = {a, b, c};
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d u = corner[(i + 1) % 3] - corner[i];
    const Eigen::Vector3d w = corner[(i + 2) % 3] - corner[i];
    const double lengths = u.norm() * w.norm();
    if (!(lengths > 0.0) || u.dot(w) > min_angle_cosine * lengths) return false;
  }
  return true;
}

double quadric_error(const Eigen::Matrix4d& quadric, const Eigen::Vector3d& p) {
  const Eigen::Vector4d h(p.x(), p.y(), p.z(), 1.0);
  return std::max(0.0, h.dot(quadric * h));  // >= 0 up to round-off
}

}  // namespace

bool SimultaneousQuadricModule::keeps_boundary_loops(const CollapseInfo& info) {
  // Collapsing an edge of a boundary loop of three edges would close the hole
  // into a non-manifold seam; longer loops only get shorter.
  for (auto h : {info.v0v1, info.v1v0}) {
    if (!mesh().is_boundary(h)) continue;
    const auto third = mesh().next_halfedge_handle(mesh().next_halfedge_handle(h));
    if (mesh().next_halfedge_handle(third) == h) return false;
  }
  return true;
}

bool SimultaneousQuadricModule::keeps_triangles_sound(const CollapseInfo& info, int shape) {
  const Vertices& x = state_->positions[static_cast<std::size_t>(shape)];
  const Vertices& normals = state_->finest_normals[static_cast<std::size_t>(shape)];
  const int v0 = info.v0.idx(), v1 = info.v1.idx();
  const Eigen::Vector3d p1 = row(x, v1);
  for (auto f : mesh().vf_range(info.v0)) {
    if (f == info.fl || f == info.fr) continue;  // these two disappear
    // The face's corners in order, v0 replaced by v1.
    std::array<int, 3> corner{};
    auto h = mesh().halfedge_handle(f);
    for (int i = 0; i < 3; ++i, h = mesh().next_halfedge_handle(h)) corner[i] = mesh().to_vertex_handle(h).idx();
    std::array<Eigen::Vector3d, 3> before{}, after{};
    for (int i = 0; i < 3; ++i) {
      before[i] = row(x, corner[i]);
      after[i] = corner[i] == v0 ? p1 : before[i];
    }
    const Eigen::Vector3d n_before = (before[1] - before[0]).cross(before[2] - before[0]);
    const Eigen::Vector3d n_after = (after[1] - after[0]).cross(after[2] - after[0]);
    if (!(n_after.dot(n_before) > kMaxNormalTurnCosine * n_after.norm() * n_before.norm())) return false;
    for (int i = 0; i < 3; ++i) {
      const int v = corner[i] == v0 ? v1 : corner[i];
      if (!(n_after.dot(row(normals, v)) > 0.0)) return false;
    }
    if (!angles_at_least(after[0], after[1], after[2], state_->min_angle_cosine)) return false;
  }
  return true;
}

float SimultaneousQuadricModule::collapse_priority(const CollapseInfo& info) {
  if (!keeps_boundary_loops(info) || !keeps_triangles_sound(info, 0) || !keeps_triangles_sound(info, 1))
    return float(ILLEGAL_COLLAPSE);
  const int v0 = info.v0.idx(), v1 = info.v1.idx();
  double cost = 0.0;
  for (std::size_t s = 0; s < 2; ++s) {
    const Eigen::Matrix4d quadric = state_->quadrics[s][static_cast<std::size_t>(v0)] +
                                    state_->quadrics[s][static_cast<std::size_t>(v1)];
    cost += quadric_error(quadric, row(state_->positions[s], v1)) / state_->error_scale[s];
  }
  const double squared_length = (row(state_->positions[0], v1) - row(state_->positions[0], v0)).squaredNorm();
  cost += kEdgeLengthWeight * squared_length / state_->squared_mean_edge;
  if (state_->deformation_weight > 0.0 && state_->mean_density > 0.0) {
    const auto i0 = static_cast<std::size_t>(v0), i1 = static_cast<std::size_t>(v1);
    const double density = (state_->energy[i0] + state_->energy[i1]) / (state_->area[i0] + state_->area[i1]);
    cost *= 1.0 + state_->deformation_weight * density / state_->mean_density;
  }
  return static_cast<float>(cost);
}

void SimultaneousQuadricModule::preprocess_collapse(const CollapseInfo& info) {
  ShapePairState::Record record{info.v0.idx(), info.v1.idx(), Faces(static_cast<int>(mesh().valence(info.v0)), 3)};
  int count = 0;
  for (auto f : mesh().vf_range(info.v0)) {
    auto h = mesh().halfedge_handle(f);
    if (count == record.faces_before.rows()) record.faces_before.conservativeResize(count + 1, 3);
    for (int i = 0; i < 3; ++i, h = mesh().next_halfedge_handle(h))
      record.faces_before(count, i) = mesh().to_vertex_handle(h).idx();
    ++count;
  }
  record.faces_before.conservativeResize(count, 3);
  state_->records.push_back(std::move(record));
}

void SimultaneousQuadricModule::postprocess_collapse(const CollapseInfo& info) {
  const auto v0 = static_cast<std::size_t>(info.v0.idx()), v1 = static_cast<std::size_t>(info.v1.idx());
  for (auto& quadrics : state_->quadrics) quadrics[v1] += quadrics[v0];
  state_->energy[v1] += state_->energy[v0];
  state_->area[v1] += state_->area[v0];
}

}  // namespace shellnewton::multilevel
