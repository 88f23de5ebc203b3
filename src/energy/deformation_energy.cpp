#include <limits>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <vector>

#include "bending.h"
#include "energy/stencils.h"
#include "membrane.h"

namespace shellnewton {
namespace {

void check_shapes(const Topology& topology, const Vertices& undeformed, const Vertices& deformed) {
  if (undeformed.rows() != topology.num_vertices || deformed.rows() != topology.num_vertices)
    throw InputError("deformation energy: the shells have " + std::to_string(undeformed.rows()) + " and " +
                     std::to_string(deformed.rows()) + " vertices, the topology " +
                     std::to_string(topology.num_vertices));
}

}  // namespace

EnergyTerms deformation_energy(const Topology& topology, const Material& material, const Vertices& undeformed,
                               const Vertices& deformed, FaceQuantities* per_face) {
  check_shapes(topology, undeformed, deformed);
  const int m = topology.num_faces();
  if (per_face) {
    per_face->w_mem.resize(m);
    per_face->w_bend.resize(m);
    per_face->det_a.resize(m);
    per_face->tr_a.resize(m);
  }
  EnergyTerms terms;
  const auto stencils = detail::face_stencils(topology);
  for (int f = 0; f < m; ++f) {
    const auto& s = stencils[f];
    const kernels::Vec<18> x = detail::gather_face_pair(undeformed, deformed, s);
    const double w_mem = kernels::membrane_energy(x, material.lambda, material.mu, nullptr, nullptr);
    const double w_bend = kernels::bending_energy(detail::gather_stencil(undeformed, s),
                                                  detail::gather_stencil(deformed, s), s.mask, nullptr, nullptr);
    terms.membrane += w_mem;
    terms.bending += w_bend;
    if (per_face) {
      const kernels::MembraneStrain strain = kernels::membrane_strain(x);
      per_face->w_mem[f] = w_mem;
      per_face->w_bend[f] = w_bend;
      per_face->det_a[f] = strain.determinant;
      per_face->tr_a[f] = strain.trace;
    }
  }
  return terms;
}

double deformation_energy_derivatives(const Topology& topology, const Material& material,
                                      const Vertices& undeformed, const Vertices& deformed, PairDerivatives& out,
                                      bool with_hessian) {
  check_shapes(topology, undeformed, deformed);
  const int n3 = 3 * topology.num_vertices;
  out.grad_undeformed.setZero(n3);
  out.grad_deformed.setZero(n3);
  std::vector<Eigen::Triplet<double>> triplets[3];  // undeformed, deformed, mixed
  double total = 0.0;

  // Adds one element's derivatives; `dofs[l]` is the (shell side, vertex) of local coordinate block l.
  auto accumulate = [&](const auto& grad, const auto& hess, const auto& sides, const auto& vertices) {
    const int blocks = static_cast<int>(vertices.size());
    for (int a = 0; a < blocks; ++a) {
      if (vertices[a] < 0) continue;
      auto& g = sides[a] == 0 ? out.grad_undeformed : out.grad_deformed;
      g.template segment<3>(3 * vertices[a]) += grad.template segment<3>(3 * a);
      if (!with_hessian) continue;
      for (int b = 0; b < blocks; ++b) {
        if (vertices[b] < 0 || sides[a] > sides[b]) continue;  // the mixed block is stored once
        auto& t = triplets[sides[a] == sides[b] ? sides[a] : 2];
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c)
            t.emplace_back(3 * vertices[a] + r, 3 * vertices[b] + c, hess(3 * a + r, 3 * b + c));
      }
    }
  };

  const auto stencils = detail::face_stencils(topology);
  for (const auto& s : stencils) {
    kernels::Vec<18> g_mem;
    kernels::Mat<18, 18> h_mem;
    const double w_mem = kernels::membrane_energy(detail::gather_face_pair(undeformed, deformed, s), material.lambda,
                                                  material.mu, &g_mem, with_hessian ? &h_mem : nullptr);
    if (!std::isfinite(w_mem)) return std::numeric_limits<double>::infinity();
    total += w_mem;
    const std::array<int, 6> mem_sides{0, 0, 0, 1, 1, 1};
    const std::array<int, 6> mem_vertices{s.vertex[0], s.vertex[1], s.vertex[2], s.vertex[0], s.vertex[1], s.vertex[2]};
    accumulate(g_mem, h_mem, mem_sides, mem_vertices);
    if (material.eta == 0.0) continue;

    kernels::Vec<36> g_bend;
    kernels::Mat<36, 36> h_bend;
    const double w_bend =
        kernels::bending_energy(detail::gather_stencil(undeformed, s), detail::gather_stencil(deformed, s), s.mask,
                                &g_bend, with_hessian ? &h_bend : nullptr);
    if (!std::isfinite(w_bend)) return std::numeric_limits<double>::infinity();
    total += material.eta * w_bend;
    std::array<int, 12> sides, vertices;
    for (int l = 0; l < 12; ++l) {
      sides[l] = l / 6;
      vertices[l] = s.vertex[l % 6];
    }
    accumulate((material.eta * g_bend).eval(), (material.eta * h_bend).eval(), sides, vertices);
  }

  if (with_hessian) {
    auto build = [n3](Eigen::SparseMatrix<double>& M, const std::vector<Eigen::Triplet<double>>& t) {
      M.resize(n3, n3);
      M.setFromTriplets(t.begin(), t.end());
    };
    build(out.hess_undeformed, triplets[0]);
    build(out.hess_deformed, triplets[1]);
    build(out.hess_mixed, triplets[2]);
  }
  return total;
}

}  // namespace shellnewton
