#pragma once
// The layout of the path unknowns and the fixed sparsity pattern of the
// path Hessian's upper triangle, built once so that assembly only scatters
// values into known positions (no triplets, no sorting per evaluation).

#include <Eigen/SparseCore>
#include <array>
#include <vector>

#include "energy/stencils.h"

namespace shellnewton::detail {

struct HessianLayout {
  int steps = 0;          // K
  int num_free = 0;       // free vertices per shell
  int stencil_slots = 0;  // 6 with bending, 3 for the membrane alone
  std::vector<int> free_index;  // per vertex: its free index, or -1 when fixed
  std::vector<int> degree;      // per free vertex: neighbours in the pattern (itself included)
  // rank[f][6 i + j]: position of stencil vertex i among the sorted neighbours
  // of stencil vertex j, or -1 when either is absent or fixed.
  std::vector<std::array<int, 36>> rank;
  // Faces grouped so that no two faces of a group share a stencil vertex:
  // their contributions can be scattered concurrently.
  std::vector<std::vector<int>> colors;
  Eigen::SparseMatrix<double> pattern;  // upper triangle, compressed, values zero

  // Column (and row) of coordinate c of free vertex j in shell k (1 <= k <= K-1).
  Eigen::Index index(int shell, int free_vertex, int c) const {
    return 3 * (static_cast<Eigen::Index>(shell - 1) * num_free + free_vertex) + c;
  }
  // Where the 3×3 block (row shell, row stencil slot i) × (column shell,
  // column stencil slot j) of face f lies: in column c of the column vertex,
  // at pattern.outerIndexPtr()[index(column shell, column vertex, c)] plus
  //   (same shell ? 3 · degree[column vertex] if column shell >= 2 : 0) + 3 · rank[f][6 i + j]
  // plus the row coordinate. The row shell is the column shell − 1, or the same
  // shell with the row vertex's free index <= the column vertex's.
};

/// Builds the layout for K steps; `bending` selects the two-ring (bending)
/// stencil rather than the face alone.
HessianLayout build_hessian_layout(const Topology& topology, const std::vector<FaceStencil>& stencils, bool bending,
                                   int steps, const std::vector<int>& fixed_vertices);

}  // namespace shellnewton::detail
