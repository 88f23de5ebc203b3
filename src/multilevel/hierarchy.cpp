// Hierarchy::build: one sequence of halfedge collapses, chosen by
// SimultaneousQuadricModule and applied by OpenMesh's DecimaterT, takes the
// pair of end shells down level by level; each level is read off the mesh
// after its collapses. Also undo_all() and the rule for `--levels auto`.

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <shellnewton/errors.h>
#include <shellnewton/multilevel.h>
#include <sstream>

#include "multilevel/simultaneous_quadrics.h"

namespace shellnewton {
namespace {

using multilevel::DecimationMesh;
using multilevel::ShapePairState;

constexpr double kPi = 3.14159265358979323846;

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

DecimationMesh openmesh_mesh(const Topology& topology, const Vertices& start) {
  DecimationMesh mesh;
  std::vector<DecimationMesh::VertexHandle> handles;
  handles.reserve(static_cast<std::size_t>(start.rows()));
  for (int v = 0; v < start.rows(); ++v)
    handles.push_back(mesh.add_vertex(DecimationMesh::Point(start(v, 0), start(v, 1), start(v, 2))));
  for (int f = 0; f < topology.num_faces(); ++f) {
    const auto face = mesh.add_face(handles[static_cast<std::size_t>(topology.faces(f, 0))],
                                    handles[static_cast<std::size_t>(topology.faces(f, 1))],
                                    handles[static_cast<std::size_t>(topology.faces(f, 2))]);
    if (!face.is_valid())
      throw InputError("decimation: face " + std::to_string(f) +
                       " makes a vertex non-manifold (two fans meet there); such a mesh cannot be decimated");
  }
  return mesh;
}

/// Quadrics, normals, energy density and scales of both shells at the finest level.
void initialise_state(const Topology& topology, const Vertices& start, const Vertices& end,
                      const DecimationOptions& options, ShapePairState& state) {
  const auto n = static_cast<std::size_t>(topology.num_vertices);
  state.positions = {start, end};
  state.min_angle_cosine = std::cos(options.min_angle_degrees * kPi / 180.0);
  state.deformation_weight = options.deformation_weight;
  for (std::size_t s = 0; s < 2; ++s) {
    const Vertices& x = state.positions[s];
    state.quadrics[s].assign(n, Eigen::Matrix4d::Zero());
    state.finest_normals[s] = Vertices::Zero(static_cast<int>(n), 3);
    for (int f = 0; f < topology.num_faces(); ++f) {
      const Eigen::Vector3d a = x.row(topology.faces(f, 0)), b = x.row(topology.faces(f, 1)),
                            c = x.row(topology.faces(f, 2));
      const Eigen::Vector3d doubled_normal = (b - a).cross(c - a);
      const double area = 0.5 * doubled_normal.norm();
      if (!(area > 0.0)) continue;  // validate_shell has rejected these
      const Eigen::Vector3d normal = doubled_normal.normalized();
      const Eigen::Vector4d plane(normal.x(), normal.y(), normal.z(), -normal.dot(a));
      const Eigen::Matrix4d quadric = area * plane * plane.transpose();
      for (int i = 0; i < 3; ++i) {
        state.quadrics[s][static_cast<std::size_t>(topology.faces(f, i))] += quadric;
        state.finest_normals[s].row(topology.faces(f, i)) += doubled_normal.transpose();
      }
    }
    double length = 0.0;
    for (int e = 0; e < topology.num_edges(); ++e)
      length += (x.row(topology.edges(e, 0)) - x.row(topology.edges(e, 1))).norm();
    const double mean_edge = length / std::max(1, topology.num_edges());
    state.error_scale[s] = std::pow(mean_edge, 4);
    if (s == 0) state.squared_mean_edge = mean_edge * mean_edge;
  }

  state.energy.assign(n, 0.0);
  state.area.assign(n, 0.0);
  state.mean_density = 0.0;
  if (options.deformation_weight > 0.0) {
    FaceQuantities per_face;
    deformation_energy(topology, options.material, start, end, &per_face);
    double total_energy = 0.0, total_area = 0.0;
    for (int f = 0; f < topology.num_faces(); ++f) {
      const Eigen::Vector3d a = start.row(topology.faces(f, 0)), b = start.row(topology.faces(f, 1)),
                            c = start.row(topology.faces(f, 2));
      const double area = 0.5 * (b - a).cross(c - a).norm();
      double energy = per_face.w_mem(f) + options.material.eta * per_face.w_bend(f);
      if (!std::isfinite(energy)) energy = 0.0;  // a collapsed end face: no density to weigh
      for (int i = 0; i < 3; ++i) {
        state.energy[static_cast<std::size_t>(topology.faces(f, i))] += energy / 3.0;
        state.area[static_cast<std::size_t>(topology.faces(f, i))] += area / 3.0;
      }
      total_energy += energy;
      total_area += area;
    }
    state.mean_density = total_area > 0.0 ? total_energy / total_area : 0.0;
  }
}

/// The level the mesh is at now: its live vertices renumbered compactly.
Level current_level(const DecimationMesh& mesh, const Vertices& start, const Vertices& end,
                    const std::vector<int>& fixed) {
  Level level;
  std::vector<int> compact(mesh.n_vertices(), -1);
  for (auto v : mesh.vertices()) {
    if (mesh.status(v).deleted()) continue;
    compact[static_cast<std::size_t>(v.idx())] = static_cast<int>(level.finest_vertex.size());
    level.finest_vertex.push_back(v.idx());
  }
  const int n = static_cast<int>(level.finest_vertex.size());
  level.start.resize(n, 3);
  level.end.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    level.start.row(i) = start.row(level.finest_vertex[static_cast<std::size_t>(i)]);
    level.end.row(i) = end.row(level.finest_vertex[static_cast<std::size_t>(i)]);
  }
  Faces faces(static_cast<int>(mesh.n_faces()), 3);
  int count = 0;
  for (auto f : mesh.faces()) {
    if (mesh.status(f).deleted()) continue;
    auto h = mesh.halfedge_handle(f);
    for (int i = 0; i < 3; ++i, h = mesh.next_halfedge_handle(h))
      faces(count, i) = compact[static_cast<std::size_t>(mesh.to_vertex_handle(h).idx())];
    ++count;
  }
  faces.conservativeResize(count, 3);
  level.topology = build_topology(faces, n, "decimation level with " + std::to_string(n) + " vertices");
  for (int v : fixed) level.fixed_vertices.push_back(compact[static_cast<std::size_t>(v)]);
  return level;
}

/// A face as a key that ignores where its cycle starts but keeps its orientation.
std::array<int, 3> face_key(int a, int b, int c) {
  if (b < a && b < c) return {b, c, a};
  if (c < a && c < b) return {c, a, b};
  return {a, b, c};
}

}  // namespace

std::string DecimationOptions::validate() const {
  if (levels < 1) return "levels must be at least 1, got " + std::to_string(levels);
  if (!(reduction > 0.0 && reduction < 1.0))
    return "reduction (the node factor between levels) must be in (0, 1), got " + number(reduction);
  if (!(min_angle_degrees >= 0.0 && min_angle_degrees < 60.0))
    return "min_angle_degrees must be in [0, 60), got " + number(min_angle_degrees);
  if (!(deformation_weight >= 0.0) || !std::isfinite(deformation_weight))
    return "deformation_weight must be finite and >= 0, got " + number(deformation_weight);
  return {};
}

Hierarchy Hierarchy::build(const Topology& topology, const Vertices& start, const Vertices& end,
                           const std::vector<int>& fixed, const DecimationOptions& options) {
  if (const std::string problem = options.validate(); !problem.empty()) throw InputError("decimation: " + problem);
  if (options.deformation_weight > 0.0) options.material.validate();
  const int n = topology.num_vertices;
  if (start.rows() != n || end.rows() != n)
    throw InputError("decimation: the shells have " + std::to_string(start.rows()) + " and " +
                     std::to_string(end.rows()) + " vertices, the topology " + std::to_string(n));
  for (int v : fixed)
    if (v < 0 || v >= n)
      throw InputError("decimation: fixed vertex " + std::to_string(v) + " is out of range [0, " +
                       std::to_string(n) + ")");
  std::vector<int> sorted_fixed = fixed;
  std::sort(sorted_fixed.begin(), sorted_fixed.end());
  sorted_fixed.erase(std::unique(sorted_fixed.begin(), sorted_fixed.end()), sorted_fixed.end());

  Hierarchy hierarchy;
  Level finest;
  finest.topology = topology;
  finest.start = start;
  finest.end = end;
  finest.finest_vertex.resize(static_cast<std::size_t>(n));
  for (int v = 0; v < n; ++v) finest.finest_vertex[static_cast<std::size_t>(v)] = v;
  finest.fixed_vertices = sorted_fixed;
  std::vector<Level> fine_to_coarse = {std::move(finest)};
  std::vector<int> collapse_ends = {0};

  if (options.levels > 1) {
    DecimationMesh mesh = openmesh_mesh(topology, start);
    for (int v : sorted_fixed) mesh.status(mesh.vertex_handle(static_cast<unsigned>(v))).set_locked(true);
    ShapePairState state;
    initialise_state(topology, start, end, options, state);
    OpenMesh::Decimater::DecimaterT<DecimationMesh> decimater(mesh);
    multilevel::SimultaneousQuadricModule::Handle module;
    decimater.add(module);
    decimater.module(module).set_state(&state);
    SHELLNEWTON_CHECK(decimater.initialize());

    // The node factor applies to the free vertices: fixed ones are never removed.
    const double num_fixed = static_cast<double>(sorted_fixed.size());
    int current = n;
    double free_target = n - num_fixed;
    for (int l = 1; l < options.levels; ++l) {
      free_target *= options.reduction;
      const int wanted = static_cast<int>(std::max(1.0, std::round(num_fixed + free_target)));
      if (wanted >= current) break;
      decimater.decimate(static_cast<std::size_t>(current - wanted));
      const int reached =
          current - static_cast<int>(state.records.size() - static_cast<std::size_t>(collapse_ends.back()));
      // A level that got less than half of the way to its size is not worth
      // a level: the hierarchy stops at the previous one.
      if (2.0 * (current - reached) < current - wanted) break;
      fine_to_coarse.push_back(current_level(mesh, start, end, sorted_fixed));
      collapse_ends.push_back(static_cast<int>(state.records.size()));
      const bool stuck = reached > wanted + (current - wanted) / 10;
      current = reached;
      if (stuck) break;  // no legal collapse left: coarser levels would not shrink
    }
    for (std::size_t j = 0; j < static_cast<std::size_t>(collapse_ends.back()); ++j) {
      auto& record = state.records[j];
      hierarchy.collapses_.push_back({record.removed, record.kept, std::move(record.faces_before)});
    }
  }
  hierarchy.levels_.assign(std::make_move_iterator(fine_to_coarse.rbegin()),
                           std::make_move_iterator(fine_to_coarse.rend()));
  hierarchy.level_collapse_end_.assign(collapse_ends.rbegin(), collapse_ends.rend());
  return hierarchy;
}

Faces Hierarchy::undo_all() const {
  std::set<std::array<int, 3>> faces;
  const Level& coarsest = levels_.front();
  for (int f = 0; f < coarsest.topology.num_faces(); ++f) {
    std::array<int, 3> corner{};
    for (int i = 0; i < 3; ++i)
      corner[static_cast<std::size_t>(i)] =
          coarsest.finest_vertex[static_cast<std::size_t>(coarsest.topology.faces(f, i))];
    faces.insert(face_key(corner[0], corner[1], corner[2]));
  }
  for (auto collapse = collapses_.rbegin(); collapse != collapses_.rend(); ++collapse) {
    for (int f = 0; f < collapse->faces_before.rows(); ++f) {
      std::array<int, 3> corner = {collapse->faces_before(f, 0), collapse->faces_before(f, 1),
                                   collapse->faces_before(f, 2)};
      const bool survived = std::find(corner.begin(), corner.end(), collapse->kept) == corner.end();
      if (survived) {  // it became the face with `removed` replaced by `kept`
        std::array<int, 3> merged = corner;
        std::replace(merged.begin(), merged.end(), collapse->removed, collapse->kept);
        SHELLNEWTON_CHECK(faces.erase(face_key(merged[0], merged[1], merged[2])) == 1);
      }
      SHELLNEWTON_CHECK(faces.insert(face_key(corner[0], corner[1], corner[2])).second);
    }
  }
  Faces out(static_cast<int>(faces.size()), 3);
  int f = 0;
  for (const auto& face : faces) {
    for (int i = 0; i < 3; ++i) out(f, i) = face[static_cast<std::size_t>(i)];
    ++f;
  }
  return out;
}

double face_turn_degrees(const Topology& topology, const Vertices& start, const Vertices& end) {
  std::vector<double> angles;
  angles.reserve(static_cast<std::size_t>(topology.num_faces()));
  const auto normal = [&topology](const Vertices& v, int f) {
    const Eigen::Vector3d a = v.row(topology.faces(f, 0)), b = v.row(topology.faces(f, 1)),
                          c = v.row(topology.faces(f, 2));
    return (b - a).cross(c - a).normalized().eval();
  };
  for (int f = 0; f < topology.num_faces(); ++f) {
    const Eigen::Vector3d n0 = normal(start, f), n1 = normal(end, f);
    angles.push_back(std::atan2(n0.cross(n1).norm(), n0.dot(n1)) * 180.0 / kPi);
  }
  if (angles.empty()) return 0.0;
  const auto at = angles.begin() + static_cast<std::ptrdiff_t>(0.9 * static_cast<double>(angles.size() - 1));
  std::nth_element(angles.begin(), at, angles.end());
  return *at;
}

int automatic_levels(const Topology& topology, const std::vector<int>& fixed, double turn_degrees,
                     const AutomaticLevelsRule& rule, double reduction) {
  if (turn_degrees >= kAutomaticMinTurnDegrees)
    return levels_for_size(topology, fixed, reduction, rule.coarsest_free_vertices);
  return rule.cascade_when_mild ? levels_for_size(topology, fixed, reduction) : 1;
}

bool cascade_when_mild(Backend backend, int precondition_every) {
  return backend == Backend::kNewton || (backend == Backend::kLbfgs && precondition_every == 0);
}

AutomaticLevelsRule automatic_levels_rule(Backend backend, int precondition_every) {
  const bool gradient_only = (backend == Backend::kDfp || backend == Backend::kLbfgs) && precondition_every == 0;
  return {cascade_when_mild(backend, precondition_every),
          gradient_only ? kAutomaticCoarsestFreeVerticesGradientOnly : kAutomaticCoarsestFreeVertices};
}

int levels_for_size(const Topology& topology, const std::vector<int>& fixed, double reduction,
                    int coarsest_free_vertices) {
  if (!(reduction > 0.0 && reduction < 1.0))
    throw InputError("automatic levels: reduction must be in (0, 1), got " + number(reduction));
  const std::set<int> distinct_fixed(fixed.begin(), fixed.end());
  const double free_vertices = topology.num_vertices - static_cast<double>(distinct_fixed.size());
  if (free_vertices <= coarsest_free_vertices) return 1;
  return 1 + static_cast<int>(std::floor(std::log(free_vertices / coarsest_free_vertices) /
                                         std::log(1.0 / reduction)));
}

}  // namespace shellnewton
