#include <shellnewton/path_energy.h>

#include <omp.h>

#include <algorithm>
#include <limits>
#include <utility>
#include <shellnewton/errors.h>

#include "bending.h"
#include "energy/hessian_pattern.h"
#include "energy/stencils.h"
#include "gram.h"
#include "membrane.h"
#include "second_fundamental_form.h"

namespace shellnewton {

using kernels::Mat;
using kernels::Vec;
using kernels::Mat3;
using kernels::Vec3;

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();
enum class Order { kValue, kGradient, kHessian };
}  // namespace

struct PathEnergy::Impl {
  Topology topology;
  Vertices start, end;
  int steps;
  Material material;
  std::vector<int> fixed;
  int threads = omp_get_max_threads();
  std::vector<detail::FaceStencil> stencils;
  detail::HessianLayout layout;
  bool bending;  // η > 0: the bending term and its two-ring stencil are needed
  // The bending values of this evaluation are needed: η > 0, or the caller
  // asked for the terms of each step (reported even when η = 0).
  mutable bool bending_values = false;

  // Workspace of one evaluation, per (shell or step, face).
  mutable std::vector<Vertices> shells;
  mutable std::vector<Vec3> ii;              // II of shell s, face f at s m + f
  mutable std::vector<Mat<3, 18>> ii_jacobian;
  mutable std::vector<Vec3> alpha;           // ∂W_bend/∂Δ of step k at (k−1) m + f
  mutable std::vector<double> w_mem, w_bend;  // per step and face

  int num_faces() const { return topology.num_faces(); }
  bool is_free_shell(int s) const { return s >= 1 && s < steps; }

  // Whether `m` already has the Hessian's pattern (then only its values are overwritten).
  bool has_pattern(const Eigen::SparseMatrix<double>& m) const {
    const auto& p = layout.pattern;
    if (m.rows() != p.rows() || m.cols() != p.cols() || !m.isCompressed() || m.nonZeros() != p.nonZeros()) return false;
    return std::equal(p.outerIndexPtr(), p.outerIndexPtr() + p.cols() + 1, m.outerIndexPtr()) &&
           std::equal(p.innerIndexPtr(), p.innerIndexPtr() + p.nonZeros(), m.innerIndexPtr());
  }

  void build_shells(const Eigen::VectorXd& x) const {
    shells.resize(steps + 1);
    for (int k = 0; k <= steps; ++k) {
      const double t = static_cast<double>(k) / steps;
      shells[k] = (1.0 - t) * start + t * end;  // fixed vertices keep the interpolation
      if (!is_free_shell(k)) continue;
      for (int v = 0; v < topology.num_vertices; ++v) {
        const int j = layout.free_index[v];
        if (j >= 0) shells[k].row(v) = x.segment<3>(layout.index(k, j, 0));
      }
    }
  }

  double evaluate(const Eigen::VectorXd& x, Order order, Eigen::VectorXd* grad, Eigen::SparseMatrix<double>* hess,
                  std::vector<EnergyTerms>* step_terms) const;
  void second_fundamental_forms(bool jacobians) const;
  void element(int k, int f, Order order, Eigen::VectorXd* grad, double* hess) const;
  void curvature_hessian(int s, int f, double* hess) const;
  template <class Element, class Curvature>
  void for_each_element(const Element& element, const Curvature& curvature) const;
  template <int Sides, class Block>
  void scatter_blocks(int f, int first_shell, double factor, double* hess, const Block& block) const;
  void scatter_gradient(const Vec<36>& local, int f, int first_shell, Eigen::VectorXd& grad) const;
};

void PathEnergy::Impl::second_fundamental_forms(bool jacobians) const {
  const int m = num_faces();
  ii.resize(static_cast<std::size_t>(steps + 1) * m);
  if (jacobians) ii_jacobian.resize(ii.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int e = 0; e < (steps + 1) * m; ++e) {
    const int s = e / m, f = e % m;
    const bool jac = jacobians && is_free_shell(s);
    ii[e] = kernels::second_fundamental_form(detail::gather_stencil(shells[s], stencils[f]), stencils[f].mask,
                                             jac ? &ii_jacobian[e] : nullptr);
  }
}

// One step k (shells k−1 → k), one face f: value, and with `order` its gradient
// and Hessian (all but the curvature of II, see curvature_hessian), scattered.
void PathEnergy::Impl::element(int k, int f, Order order, Eigen::VectorXd* grad, double* hess) const {
  const int m = num_faces();
  const int e = (k - 1) * m + f;
  const detail::FaceStencil& s = stencils[f];
  const bool derivatives = order != Order::kValue, second = order == Order::kHessian;
  Vec<18> g_mem;
  Mat<18, 18> h_mem;
  w_mem[e] = kernels::membrane_energy(detail::gather_face_pair(shells[k - 1], shells[k], s), material.lambda,
                                      material.mu, derivatives ? &g_mem : nullptr, second ? &h_mem : nullptr);
  w_bend[e] = 0.0;
  if (!std::isfinite(w_mem[e])) return;
  if (!derivatives) {
    if (bending_values) {
      const kernels::Gram gram(detail::gather_stencil(shells[k - 1], s).head<9>());
      const double W = kernels::bending_density_value(gram, ii[k * m + f] - ii[(k - 1) * m + f]);
      w_bend[e] = std::isfinite(W) ? W : kInfinity;
    }
    return;
  }

  // Local unknowns: undeformed stencil (0..17), deformed stencil (18..35); E = K Σ W.
  const double scale = steps;
  Vec<36> g = Vec<36>::Zero();
  for (int a = 0; a < 3; ++a) {
    g.segment<3>(3 * a) = g_mem.segment<3>(3 * a);
    g.segment<3>(18 + 3 * a) = g_mem.segment<3>(9 + 3 * a);
  }
  if (!bending) {
    scatter_gradient(scale * g, f, k - 1, *grad);
    if (second)
      scatter_blocks<2>(f, k - 1, scale, hess, [&](int sa, int a, int sb, int b) -> Mat3 {
        return h_mem.block<3, 3>(9 * sa + 3 * a, 9 * sb + 3 * b);
      });
    return;
  }

  const kernels::Gram gram(detail::gather_stencil(shells[k - 1], s).head<9>());
  const Vec3 difference = ii[k * m + f] - ii[(k - 1) * m + f];
  const kernels::Density W = kernels::bending_density(gram, difference, second);
  w_bend[e] = std::isfinite(W.value) ? W.value : kInfinity;
  if (!std::isfinite(W.value)) return;
  alpha[e] = W.gradient.tail<3>();

  // Invariants z = (ḡ, Δ): ḡ on the undeformed face, Δ = II(deformed) − II(undeformed).
  const double eta = material.eta;
  static const Mat<3, 18> kZero = Mat<3, 18>::Zero();  // a fixed shell's II has no derivative
  const auto& jacobian = std::as_const(ii_jacobian);
  const Mat<3, 18>& jac_u = is_free_shell(k - 1) ? jacobian[(k - 1) * m + f] : kZero;
  const Mat<3, 18>& jac_d = is_free_shell(k) ? jacobian[k * m + f] : kZero;
  g.head<9>().noalias() += eta * (gram.jacobian.transpose() * W.gradient.head<3>());
  g.head<18>().noalias() -= eta * (jac_u.transpose() * W.gradient.tail<3>());
  g.tail<18>().noalias() += eta * (jac_d.transpose() * W.gradient.tail<3>());
  scatter_gradient(scale * g, f, k - 1, *grad);
  if (!second) return;

  // Block (a, b) of Jᵀ W'' J is D_aᵀ Y_b + G_aᵀ Z_b with D_a = ∂Δ/∂q_a,
  // G_a = ∂ḡ/∂q_a (undeformed face only), Y_b = W_ΔΔ D_b + W_Δḡ G_b and
  // Z_b = W_ḡΔ D_b + W_ḡḡ G_b; built per vertex so no 36×36 matrix is formed.
  const Mat3 Hgg = eta * W.hessian.topLeftCorner<3, 3>(), Hgd = eta * W.hessian.topRightCorner<3, 3>();
  const Mat3 Hdd = eta * W.hessian.bottomRightCorner<3, 3>();
  std::array<std::array<Mat3, 6>, 2> D, Y, Z;
  for (int b = 0; b < 6; ++b) {
    D[0][b] = -jac_u.block<3, 3>(0, 3 * b);
    D[1][b] = jac_d.block<3, 3>(0, 3 * b);
    for (int side = 0; side < 2; ++side) {
      Y[side][b].noalias() = Hdd * D[side][b];
      Z[side][b].noalias() = Hgd * D[side][b];
    }
    if (b < 3) {
      const Mat3 Gb = gram.jacobian.block<3, 3>(0, 3 * b);
      Y[0][b].noalias() += Hgd.transpose() * Gb;
      Z[0][b].noalias() += Hgg * Gb;
    }
  }
  const Mat3 gram_curvature = kernels::Gram::vertex_weights(eta * W.gradient.head<3>());
  scatter_blocks<2>(f, k - 1, scale, hess, [&](int sa, int a, int sb, int b) -> Mat3 {
    Mat3 block = D[sa][a].transpose() * Y[sb][b];
    if (sa == 0 && a < 3) {
      block.noalias() += gram.jacobian.block<3, 3>(0, 3 * a).transpose() * Z[sb][b];
      if (sb == 0 && b < 3) block.diagonal().array() += gram_curvature(a, b);
    }
    if (a < 3 && b < 3) block += h_mem.block<3, 3>(9 * sa + 3 * a, 9 * sb + 3 * b);
    return block;
  });
}

// Shell s's share of the bending Hessian through the curvature of II: one
// weighted Hessian per face for both steps it belongs to (+α as the deformed
// shell of step s, −α as the undeformed shell of step s+1).
void PathEnergy::Impl::curvature_hessian(int s, int f, double* hess) const {
  const int m = num_faces();
  const Vec3 weight = alpha[(s - 1) * m + f] - alpha[s * m + f];
  const Mat<18, 18> H = kernels::second_fundamental_form_hessian_upper(
      detail::gather_stencil(shells[s], stencils[f]), stencils[f].mask, weight);
  scatter_blocks<1>(f, s, steps * material.eta, hess, [&](int, int a, int, int b) -> Mat3 {
    return a <= b ? Mat3(H.block<3, 3>(3 * a, 3 * b)) : Mat3(H.block<3, 3>(3 * b, 3 * a).transpose());
  });
}

// Calls element(k, f) for every step k and face f and then curvature(s, f)
// for every free shell s and face f (after the elements of steps s and s+1,
// whose α it needs), so that no two concurrent calls write the same entry of
// the gradient or the Hessian.
template <class Element, class Curvature>
void PathEnergy::Impl::for_each_element(const Element& element, const Curvature& curvature) const {
  const int m = num_faces();
  const auto all_faces = [m](const auto& body, int index) {
    for (int f = 0; f < m; ++f) body(index, f);
  };
  if (threads == 1) {
    for (int k = 1; k <= steps; ++k) all_faces(element, k);
    for (int s = 1; s < steps; ++s) all_faces(curvature, s);
  } else if (steps >= 2 * threads) {
    // Each thread takes a run of at least two consecutive steps. Runs share
    // only the shell between them, which the later run's first step writes:
    // those steps wait for one barrier. Two barriers in all, so the scheme
    // stays fast when the cores are shared.
#pragma omp parallel num_threads(threads)
    {
      const int t = omp_get_thread_num(), count = omp_get_num_threads();
      const int first = 1 + t * steps / count, last = (t + 1) * steps / count;
      for (int k = first + 1; k <= last; ++k) all_faces(element, k);
      for (int s = first + 1; s < last; ++s) all_faces(curvature, s);
#pragma omp barrier
      all_faces(element, first);
      for (const int s : {first - 1, first})
        if (is_free_shell(s)) all_faces(curvature, s);
    }
  } else {
    // Few steps: steps of one parity and faces of one colour share no unknown.
    for (int parity = 1; parity >= 0; --parity)
      for (const auto& faces : layout.colors) {
        const int count = static_cast<int>(faces.size());
        const int parity_steps = (steps - parity) / 2 + parity;  // steps k with k % 2 == parity, 1 <= k <= K
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
        for (int e = 0; e < parity_steps * count; ++e) element(2 * (e / count) + 2 - parity, faces[e % count]);
      }
    for (const auto& faces : layout.colors) {
      const int count = static_cast<int>(faces.size());
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
      for (int e = 0; e < (steps - 1) * count; ++e) curvature(e / count + 1, faces[e % count]);
    }
  }
}

// Adds factor · block(side_a, slot_a, side_b, slot_b) for every pair of stencil
// vertices of face f over shells first_shell .. first_shell + Sides − 1 that
// lands in the upper triangle; block() is evaluated only for those pairs.
template <int Sides, class Block>
void PathEnergy::Impl::scatter_blocks(int f, int first_shell, double factor, double* hess, const Block& block) const {
  const auto& st = stencils[f];
  const int slots = layout.stencil_slots;
  for (int sj = 0; sj < Sides; ++sj) {
    const int column_shell = first_shell + sj;
    if (!is_free_shell(column_shell)) continue;
    for (int j = 0; j < slots; ++j) {
      const int b = st.vertex[j] < 0 ? -1 : layout.free_index[st.vertex[j]];
      if (b < 0) continue;
      for (int si = 0; si <= sj; ++si) {
        const int row_shell = first_shell + si;
        if (!is_free_shell(row_shell)) continue;
        for (int i = 0; i < slots; ++i) {
          const int a = st.vertex[i] < 0 ? -1 : layout.free_index[st.vertex[i]];
          if (a < 0 || (si == sj && a > b)) continue;
          const bool diagonal = si == sj && a == b;
          const Mat3 values = factor * block(si, i, sj, j);
          for (int c = 0; c < 3; ++c) {
            double* column = hess + layout.position(f, row_shell, i, column_shell, j, b, c);
            const int rows = diagonal ? c + 1 : 3;
            for (int r = 0; r < rows; ++r) column[r] += values(r, c);
          }
        }
      }
    }
  }
}

void PathEnergy::Impl::scatter_gradient(const Vec<36>& local, int f, int first_shell, Eigen::VectorXd& grad) const {
  const auto& st = stencils[f];
  for (int side = 0; side < 2; ++side) {
    const int shell = first_shell + side;
    if (!is_free_shell(shell)) continue;
    for (int i = 0; i < layout.stencil_slots; ++i) {
      const int a = st.vertex[i] < 0 ? -1 : layout.free_index[st.vertex[i]];
      if (a >= 0) grad.segment<3>(layout.index(shell, a, 0)) += local.segment<3>(18 * side + 3 * i);
    }
  }
}

double PathEnergy::Impl::evaluate(const Eigen::VectorXd& x, Order order, Eigen::VectorXd* grad,
                                  Eigen::SparseMatrix<double>* hess, std::vector<EnergyTerms>* step_terms) const {
  const Eigen::Index n = layout.pattern.rows();
  if (x.size() != n)
    throw InputError("path energy: " + std::to_string(x.size()) + " unknowns given, " + std::to_string(n) + " expected");
  if (!x.allFinite()) return kInfinity;
  build_shells(x);
  const int m = num_faces();
  w_mem.assign(static_cast<std::size_t>(steps) * m, 0.0);
  w_bend.assign(w_mem.size(), 0.0);
  alpha.assign(w_mem.size(), Vec3::Zero());
  bending_values = bending || step_terms != nullptr;
  if (bending_values) second_fundamental_forms(bending && order != Order::kValue);
  double* hess_values = nullptr;
  if (grad) grad->setZero(n);
  if (hess) {
    if (!has_pattern(*hess)) *hess = layout.pattern;
    hess_values = hess->valuePtr();
    std::fill(hess_values, hess_values + hess->nonZeros(), 0.0);
  }

  if (order == Order::kValue) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int e = 0; e < steps * m; ++e) element(e / m + 1, e % m, order, nullptr, nullptr);
  } else {
    const bool curvature = order == Order::kHessian && bending;
    for_each_element([&](int k, int f) { element(k, f, order, grad, hess_values); },
                     [&](int shell, int f) {
                       if (curvature) curvature_hessian(shell, f, hess_values);
                     });
  }

  // Sum in a fixed order, so the value does not depend on the thread count.
  double total = 0.0;
  if (step_terms) step_terms->assign(steps, EnergyTerms{});
  for (int k = 0; k < steps; ++k) {
    EnergyTerms terms;
    for (int f = 0; f < m; ++f) {
      terms.membrane += w_mem[k * m + f];
      terms.bending += w_bend[k * m + f];
    }
    if (step_terms) (*step_terms)[k] = terms;
    total += terms.total(material.eta);
  }
  total *= steps;
  return std::isfinite(total) ? total : kInfinity;
}

PathEnergy::PathEnergy(Topology topology, Vertices start, Vertices end, int steps, Material material,
                       std::vector<int> fixed_vertices)
    : impl_(std::make_unique<Impl>()) {
  material.validate();
  if (steps < 1) throw InputError("invalid parameter steps = " + std::to_string(steps) + ": must be >= 1");
  const int n = topology.num_vertices;
  if (start.rows() != n || end.rows() != n)
    throw InputError("path energy: the end shells have " + std::to_string(start.rows()) + " and " +
                     std::to_string(end.rows()) + " vertices, the topology " + std::to_string(n));
  std::sort(fixed_vertices.begin(), fixed_vertices.end());
  fixed_vertices.erase(std::unique(fixed_vertices.begin(), fixed_vertices.end()), fixed_vertices.end());
  for (int v : fixed_vertices)
    if (v < 0 || v >= n)
      throw InputError("fixed vertex " + std::to_string(v) + " is out of range (the mesh has " + std::to_string(n) +
                       " vertices)");
  Impl& p = *impl_;
  p.topology = std::move(topology);
  p.start = std::move(start);
  p.end = std::move(end);
  p.steps = steps;
  p.material = material;
  p.fixed = std::move(fixed_vertices);
  p.bending = material.eta > 0.0;
  p.stencils = detail::face_stencils(p.topology);
  p.layout = detail::build_hessian_layout(p.topology, p.stencils, p.bending, steps, p.fixed);
}

PathEnergy::~PathEnergy() = default;
PathEnergy::PathEnergy(PathEnergy&&) noexcept = default;
PathEnergy& PathEnergy::operator=(PathEnergy&&) noexcept = default;

int PathEnergy::steps() const { return impl_->steps; }
int PathEnergy::num_vertices() const { return impl_->topology.num_vertices; }
int PathEnergy::num_free_vertices() const { return impl_->layout.num_free; }
Eigen::Index PathEnergy::num_unknowns() const { return impl_->layout.pattern.rows(); }
const Topology& PathEnergy::topology() const { return impl_->topology; }
const Material& PathEnergy::material() const { return impl_->material; }
const std::vector<int>& PathEnergy::fixed_vertices() const { return impl_->fixed; }
void PathEnergy::set_threads(int threads) {
  if (threads < 1) throw InputError("invalid parameter threads = " + std::to_string(threads) + ": must be >= 1");
  impl_->threads = threads;
}
int PathEnergy::threads() const { return impl_->threads; }

Eigen::VectorXd PathEnergy::linear_interpolation() const {
  std::vector<Vertices> path(steps() + 1);
  for (int k = 0; k <= steps(); ++k) {
    const double t = static_cast<double>(k) / steps();
    path[k] = (1.0 - t) * impl_->start + t * impl_->end;
  }
  return unknowns(path);
}

std::vector<Vertices> PathEnergy::shells(const Eigen::VectorXd& x) const {
  if (x.size() != num_unknowns())
    throw InputError("path energy: " + std::to_string(x.size()) + " unknowns given, " +
                     std::to_string(num_unknowns()) + " expected");
  impl_->build_shells(x);
  return impl_->shells;
}

Eigen::VectorXd PathEnergy::unknowns(const std::vector<Vertices>& path) const {
  if (static_cast<int>(path.size()) != steps() + 1)
    throw InputError("path energy: " + std::to_string(path.size()) + " shells given, " + std::to_string(steps() + 1) +
                     " expected");
  Eigen::VectorXd x(num_unknowns());
  const auto& layout = impl_->layout;
  for (int k = 1; k < steps(); ++k) {
    if (path[k].rows() != num_vertices()) throw InputError("path energy: shell " + std::to_string(k) + " has the wrong size");
    for (int v = 0; v < num_vertices(); ++v)
      if (layout.free_index[v] >= 0) x.segment<3>(layout.index(k, layout.free_index[v], 0)) = path[k].row(v);
  }
  return x;
}

double PathEnergy::energy(const Eigen::VectorXd& x, std::vector<EnergyTerms>* step_terms) const {
  return impl_->evaluate(x, Order::kValue, nullptr, nullptr, step_terms);
}

double PathEnergy::gradient(const Eigen::VectorXd& x, Eigen::VectorXd& grad) const {
  return impl_->evaluate(x, Order::kGradient, &grad, nullptr, nullptr);
}

double PathEnergy::hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper, Eigen::VectorXd* grad) const {
  Eigen::VectorXd scratch;
  return impl_->evaluate(x, Order::kHessian, grad ? grad : &scratch, &upper, nullptr);
}

const Eigen::SparseMatrix<double>& PathEnergy::hessian_pattern() const { return impl_->layout.pattern; }

}  // namespace shellnewton
