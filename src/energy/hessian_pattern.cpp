#include "energy/hessian_pattern.h"

#include <algorithm>

namespace shellnewton::detail {
namespace {

// Greedy colouring of the faces: two faces conflict when their stencils share a vertex.
std::vector<std::vector<int>> color_faces(const std::vector<FaceStencil>& stencils, int slots, int num_vertices) {
  std::vector<std::vector<int>> faces_of_vertex(num_vertices);
  for (int f = 0; f < static_cast<int>(stencils.size()); ++f)
    for (int i = 0; i < slots; ++i)
      if (stencils[f].vertex[i] >= 0) faces_of_vertex[stencils[f].vertex[i]].push_back(f);

  std::vector<int> color(stencils.size(), -1);
  std::vector<int> used_by;  // used_by[c] == f: colour c is taken by a neighbour of f
  std::vector<std::vector<int>> colors;
  for (int f = 0; f < static_cast<int>(stencils.size()); ++f) {
    for (int i = 0; i < slots; ++i) {
      const int v = stencils[f].vertex[i];
      if (v < 0) continue;
      for (int g : faces_of_vertex[v])
        if (color[g] >= 0) used_by[color[g]] = f;
    }
    int c = 0;
    while (c < static_cast<int>(colors.size()) && used_by[c] == f) ++c;
    if (c == static_cast<int>(colors.size())) {
      colors.emplace_back();
      used_by.push_back(-1);
    }
    color[f] = c;
    colors[c].push_back(f);
  }
  return colors;
}

}  // namespace

HessianLayout build_hessian_layout(const Topology& topology, const std::vector<FaceStencil>& stencils, bool bending,
                                   int steps, const std::vector<int>& fixed_vertices) {
  HessianLayout layout;
  layout.steps = steps;
  layout.stencil_slots = bending ? 6 : 3;
  const int slots = layout.stencil_slots;
  const int n = topology.num_vertices;
  layout.free_index.assign(n, 0);
  for (int v : fixed_vertices) layout.free_index[v] = -1;
  for (int v = 0; v < n; ++v)
    if (layout.free_index[v] == 0) layout.free_index[v] = layout.num_free++;
  const auto free_of = [&](const FaceStencil& s, int slot) { return s.vertex[slot] < 0 ? -1 : layout.free_index[s.vertex[slot]]; };

  // Neighbours of each free vertex: the free vertices it shares a stencil with.
  std::vector<std::vector<int>> neighbours(layout.num_free);
  for (const auto& s : stencils)
    for (int j = 0; j < slots; ++j) {
      const int b = free_of(s, j);
      if (b < 0) continue;
      for (int i = 0; i < slots; ++i)
        if (free_of(s, i) >= 0) neighbours[b].push_back(free_of(s, i));
    }
  layout.degree.resize(layout.num_free);
  for (int b = 0; b < layout.num_free; ++b) {
    auto& nb = neighbours[b];
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
    layout.degree[b] = static_cast<int>(nb.size());
  }
  layout.rank.resize(stencils.size());
  for (std::size_t f = 0; f < stencils.size(); ++f) {
    layout.rank[f].fill(-1);
    for (int i = 0; i < slots; ++i)
      for (int j = 0; j < slots; ++j) {
        const int a = free_of(stencils[f], i), b = free_of(stencils[f], j);
        if (a < 0 || b < 0) continue;
        const auto& nb = neighbours[b];
        layout.rank[f][6 * i + j] = static_cast<int>(std::lower_bound(nb.begin(), nb.end(), a) - nb.begin());
      }
  }
  layout.colors = color_faces(stencils, slots, n);

  // Column of (shell k, free vertex b, coordinate c): the neighbours of b in
  // shell k−1 (3 rows each), then its neighbours a < b in shell k, then rows
  // 0..c of b itself. Neighbour lists are sorted, so b comes last.
  const Eigen::Index size = 3 * static_cast<Eigen::Index>(layout.num_free) * std::max(steps - 1, 0);
  std::vector<int> outer(size + 1, 0), inner;
  for (int k = 1; k < steps; ++k)
    for (int b = 0; b < layout.num_free; ++b)
      for (int c = 0; c < 3; ++c) {
        if (k >= 2)
          for (int a : neighbours[b])
            for (int r = 0; r < 3; ++r) inner.push_back(static_cast<int>(layout.index(k - 1, a, r)));
        for (int a : neighbours[b]) {
          const int rows = a < b ? 3 : c + 1;
          if (a > b) break;
          for (int r = 0; r < rows; ++r) inner.push_back(static_cast<int>(layout.index(k, a, r)));
        }
        outer[layout.index(k, b, c) + 1] = static_cast<int>(inner.size());
      }
  std::vector<double> zeros(inner.size(), 0.0);
  layout.pattern = Eigen::Map<const Eigen::SparseMatrix<double>>(size, size, static_cast<Eigen::Index>(inner.size()),
                                                                  outer.data(), inner.data(), zeros.data());
  return layout;
}

}  // namespace shellnewton::detail
