#pragma once
// Face stencils of a topology and the gathering of their coordinates.

#include <array>
#include <vector>

#include <shellnewton/mesh.h>

#include "stencil.h"

namespace shellnewton::detail {

/// The 6 vertices of one face's bending stencil (see hessians/stencil.h);
/// vertex[3 + i] is -1 where edge i is a boundary edge.
struct FaceStencil {
  std::array<int, 6> vertex;
  kernels::NeighborMask mask;
};

inline std::vector<FaceStencil> face_stencils(const Topology& topology) {
  std::vector<FaceStencil> stencils(topology.num_faces());
  for (int f = 0; f < topology.num_faces(); ++f) {
    FaceStencil& s = stencils[f];
    for (int i = 0; i < 3; ++i) {
      s.vertex[i] = topology.faces(f, i);
      s.vertex[3 + i] = topology.opposite_vertex(f, i);
      s.mask.present[i] = s.vertex[3 + i] >= 0;
    }
  }
  return stencils;
}

/// The 18 stencil coordinates; an absent slot repeats vertex 0 (it is ignored).
inline kernels::Vec<18> gather_stencil(const Vertices& V, const FaceStencil& s) {
  kernels::Vec<18> q;
  for (int slot = 0; slot < 6; ++slot) q.segment<3>(3 * slot) = V.row(s.vertex[slot] >= 0 ? s.vertex[slot] : s.vertex[0]);
  return q;
}

/// The 9 coordinates of the face's own vertices.
inline kernels::Vec<9> gather_face(const Vertices& V, const FaceStencil& s) {
  kernels::Vec<9> p;
  for (int i = 0; i < 3; ++i) p.segment<3>(3 * i) = V.row(s.vertex[i]);
  return p;
}

/// The membrane kernel's 18 coordinates: the face in the undeformed, then in the deformed shell.
inline kernels::Vec<18> gather_face_pair(const Vertices& undeformed, const Vertices& deformed, const FaceStencil& s) {
  kernels::Vec<18> x;
  for (int i = 0; i < 3; ++i) {
    x.segment<3>(3 * i) = undeformed.row(s.vertex[i]);
    x.segment<3>(9 + 3 * i) = deformed.row(s.vertex[i]);
  }
  return x;
}

}  // namespace shellnewton::detail
