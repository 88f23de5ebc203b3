#include "energy/hessian_pattern.h"

#include <algorithm>
#include <limits>
#include <shellnewton/errors.h>
#include <string>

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

std::int64_t checked_hessian_nonzeros(const std::vector<int>& degree, int steps) {
  // Per free vertex b with d neighbours (itself included, d − 1 of them
  // others, half of those below b on average over the shell: the relation is
  // symmetric): its 3 columns in shell k hold 3·3d rows of shell k − 1 when
  // k >= 2, 3·3 rows per neighbour a < b and 1 + 2 + 3 of its own.
  std::int64_t sum_degree = 0;
  for (int d : degree) sum_degree += d;
  const std::int64_t free = static_cast<std::int64_t>(degree.size());
  const std::int64_t shells = std::max(steps - 1, 0), coupled = std::max(steps - 2, 0);
  const std::int64_t nonzeros = coupled * 9 * sum_degree + shells * (9 * (sum_degree - free) / 2 + 6 * free);
  if (nonzeros > std::numeric_limits<int>::max())
    throw InputError("the path Hessian would have " + std::to_string(nonzeros) +
                     " entries in its upper triangle, more than the 2^31 - 1 that its 32-bit indices address (" +
                     std::to_string(free) + " free vertices, " + std::to_string(steps) + " steps)");
  return nonzeros;
}

void HessianLayout::write_pattern(Eigen::SparseMatrix<double>& m) const {
  m.resize(size, size);
  m.resizeNonZeros(nonzeros());
  std::copy(outer.begin(), outer.end(), m.outerIndexPtr());
  int* inner = m.innerIndexPtr();
  for (int k = 1; k < steps; ++k)
    for (int b = 0; b < num_free; ++b)
      for (int c = 0; c < 3; ++c) for_each_row(k, b, c, [&inner](Eigen::Index r) { *inner++ = static_cast<int>(r); });
}

Eigen::SparseMatrix<double> HessianLayout::pattern() const {
  Eigen::SparseMatrix<double> m;
  write_pattern(m);
  std::fill(m.valuePtr(), m.valuePtr() + m.nonZeros(), 0.0);
  return m;
}

bool HessianLayout::same_pattern(const Eigen::SparseMatrix<double>& m) const {
  if (m.rows() != size || m.cols() != size || !m.isCompressed() || m.nonZeros() != nonzeros()) return false;
  if (!std::equal(outer.begin(), outer.end(), m.outerIndexPtr())) return false;
  const int* inner = m.innerIndexPtr();
  bool same = true;
  for (int k = 1; k < steps && same; ++k)
    for (int b = 0; b < num_free && same; ++b)
      for (int c = 0; c < 3; ++c) for_each_row(k, b, c, [&](Eigen::Index r) { same = same && *inner++ == r; });
  return same;
}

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

  layout.neighbour_start.assign(layout.num_free + 1, 0);
  for (int b = 0; b < layout.num_free; ++b) layout.neighbour_start[b + 1] = layout.neighbour_start[b] + layout.degree[b];
  layout.neighbours.reserve(layout.neighbour_start.back());
  for (auto& nb : neighbours) {
    layout.neighbours.insert(layout.neighbours.end(), nb.begin(), nb.end());
    std::vector<int>().swap(nb);
  }

  // The column starts; for_each_row gives each column's rows.
  checked_hessian_nonzeros(layout.degree, steps);
  layout.size = 3 * static_cast<Eigen::Index>(layout.num_free) * std::max(steps - 1, 0);
  layout.outer.assign(layout.size + 1, 0);
  for (int k = 1; k < steps; ++k)
    for (int b = 0; b < layout.num_free; ++b)
      for (int c = 0; c < 3; ++c) {
        int count = 0;
        layout.for_each_row(k, b, c, [&count](Eigen::Index) { ++count; });
        const Eigen::Index column = layout.index(k, b, c);
        layout.outer[column + 1] = layout.outer[column] + count;
      }
  return layout;
}

}  // namespace shellnewton::detail
