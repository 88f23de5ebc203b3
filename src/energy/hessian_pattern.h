#pragma once
// The layout of the path unknowns and the fixed sparsity pattern of the
// path Hessian's upper triangle, built once so that assembly only scatters
// values into known positions (no triplets, no sorting per evaluation). Only
// the column starts are stored; the rows follow from the neighbour lists.

#include <Eigen/SparseCore>
#include <array>
#include <cstdint>
#include <vector>

#include "energy/stencils.h"

namespace shellnewton::detail {

struct HessianLayout {
  int steps = 0;          // K
  int num_free = 0;       // free vertices per shell
  int stencil_slots = 0;  // 6 with bending, 3 for the membrane alone
  Eigen::Index size = 0;  // unknowns: 3 · num_free · (K − 1)
  std::vector<int> free_index;  // per vertex: its free index, or -1 when fixed
  std::vector<int> degree;      // per free vertex: neighbours in the pattern (itself included)
  // The sorted neighbours of free vertex b: neighbours[neighbour_start[b] ..
  // neighbour_start[b + 1]). The pattern's rows are generated from them, so
  // that only the column starts are stored (4 bytes per column, not per entry).
  std::vector<int> neighbour_start, neighbours;
  // rank[f][6 i + j]: position of stencil vertex i among the sorted neighbours
  // of stencil vertex j, or -1 when either is absent or fixed.
  std::vector<std::array<int, 36>> rank;
  // Faces grouped so that no two faces of a group share a stencil vertex:
  // their contributions can be scattered concurrently.
  std::vector<std::vector<int>> colors;
  // The pattern's column starts (size + 1), as in the compressed matrix.
  std::vector<int> outer;

  Eigen::Index nonzeros() const { return outer.empty() ? 0 : outer.back(); }

  // Column (and row) of coordinate c of free vertex j in shell k (1 <= k <= K-1).
  Eigen::Index index(int shell, int free_vertex, int c) const {
    return 3 * (static_cast<Eigen::Index>(shell - 1) * num_free + free_vertex) + c;
  }
  // Calls row(r) for the rows r of column (shell k, free vertex b, coordinate
  // c) in ascending order: the neighbours of b in shell k−1 (3 rows each),
  // then its neighbours a < b in shell k, then rows 0..c of b itself.
  template <class Row>
  void for_each_row(int shell, int b, int c, const Row& row) const {
    const int* first = neighbours.data() + neighbour_start[b];
    const int* last = neighbours.data() + neighbour_start[b + 1];
    if (shell >= 2)
      for (const int* a = first; a != last; ++a)
        for (int r = 0; r < 3; ++r) row(index(shell - 1, *a, r));
    for (const int* a = first; a != last && *a <= b; ++a) {
      const int rows = *a < b ? 3 : c + 1;
      for (int r = 0; r < rows; ++r) row(index(shell, *a, r));
    }
  }
  // The upper-triangular pattern as a compressed matrix, values zero.
  Eigen::SparseMatrix<double> pattern() const;
  // Gives m this pattern in place, its values left unset: a Hessian's
  // storage is allocated once, not built and then copied (Eigen's sparse
  // assignment copies).
  void write_pattern(Eigen::SparseMatrix<double>& m) const;
  // Whether m has exactly this pattern (compressed, same rows in every column).
  bool same_pattern(const Eigen::SparseMatrix<double>& m) const;
  // Where the 3×3 block (row shell, row stencil slot i) × (column shell,
  // column stencil slot j) of face f lies: in column c of the column vertex,
  // at outer[index(column shell, column vertex, c)] plus
  //   (same shell ? 3 · degree[column vertex] if column shell >= 2 : 0) + 3 · rank[f][6 i + j]
  // plus the row coordinate. The row shell is the column shell − 1, or the same
  // shell with the row vertex's free index <= the column vertex's.
};

/// The number of entries of the path Hessian's upper triangle for K steps and
/// free vertices of the given pattern degrees, in 64 bits. Throws InputError
/// when it passes 2³¹ − 1, the most that the 32-bit indices of the compressed
/// matrix (Eigen's default StorageIndex, CHOLMOD's int interface) address.
std::int64_t checked_hessian_nonzeros(const std::vector<int>& degree, int steps);

/// Builds the layout for K steps; `bending` selects the two-ring (bending)
/// stencil rather than the face alone.
HessianLayout build_hessian_layout(const Topology& topology, const std::vector<FaceStencil>& stencils, bool bending,
                                   int steps, const std::vector<int>& fixed_vertices);

}  // namespace shellnewton::detail
