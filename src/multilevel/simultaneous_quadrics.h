#pragma once
// The OpenMesh decimation module behind Hierarchy::build: it scores a
// halfedge collapse by Garland–Heckbert quadrics of both end shells at once
// (optionally weighted by the local deformation energy density between them)
// and rejects one that would flip, fold or nearly degenerate a triangle of
// either shell, so that one collapse sequence decimates the pair.

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>

#include <Eigen/Core>
#include <array>
#include <shellnewton/mesh.h>
#include <vector>

namespace shellnewton::multilevel {

/// Double-precision points (OpenMesh's default is float) and the status
/// flags the decimater needs.
struct DecimationTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
};
using DecimationMesh = OpenMesh::TriMesh_ArrayKernelT<DecimationTraits>;

/// The collapse module's data, indexed by vertex handle (OpenMesh keeps the
/// handles of the finest level until garbage collection, which never runs).
struct ShapePairState {
  /// The two shells: shape 0 is the mesh's own points, shape 1 the end shell.
  std::array<Vertices, 2> positions;
  /// Accumulated plane quadric of each vertex, per shape.
  std::array<std::vector<Eigen::Matrix4d>, 2> quadrics;
  /// Area-weighted vertex normals of the finest level, per shape: no face may
  /// turn away from the original orientation at any of its corners.
  std::array<Vertices, 2> finest_normals;
  /// Divides a quadric error (length⁴) into a scale-free number: h_s⁴ with
  /// h_s the mean edge length of shape s.
  std::array<double, 2> error_scale{1.0, 1.0};
  double squared_mean_edge = 1.0;  ///< of shape 0, for the edge-length term
  /// Deformation energy and undeformed area carried by each vertex (a third of
  /// each incident face's, accumulated through collapses), and the mean density.
  std::vector<double> energy, area;
  double mean_density = 0.0;
  double deformation_weight = 0.0;
  double min_angle_cosine = 1.0;  ///< cos of the smallest allowed angle
  /// Filled by preprocess_collapse: the collapses in order, with the faces
  /// (vertex handles' indices) around the removed vertex before each.
  struct Record {
    int removed, kept;
    Faces faces_before;
  };
  std::vector<Record> records;
};

/// Priority module for OpenMesh's DecimaterT (one priority module per
/// decimater: this one is both the cost and the legality test).
class SimultaneousQuadricModule : public OpenMesh::Decimater::ModBaseT<DecimationMesh> {
 public:
  using Base = OpenMesh::Decimater::ModBaseT<DecimationMesh>;
  using Handle = OpenMesh::Decimater::ModHandleT<SimultaneousQuadricModule>;
  using CollapseInfo = Base::CollapseInfo;

  explicit SimultaneousQuadricModule(DecimationMesh& mesh) : Base(mesh, false) {}
  const std::string& name() const override {
    static const std::string module_name("SimultaneousQuadric");
    return module_name;
  }
  void set_state(ShapePairState* state) { state_ = state; }

  float collapse_priority(const CollapseInfo& info) override;
  void preprocess_collapse(const CollapseInfo& info) override;
  void postprocess_collapse(const CollapseInfo& info) override;

 private:
  bool keeps_boundary_loops(const CollapseInfo& info);
  bool keeps_triangles_sound(const CollapseInfo& info, int shape);

  ShapePairState* state_ = nullptr;
};

}  // namespace shellnewton::multilevel
