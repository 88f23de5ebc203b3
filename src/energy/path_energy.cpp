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
#include "psd_projection.h"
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

// Where the derivatives of one evaluation are added. One shell's Hessian
// columns and gradient entries may be redirected to private arrays, so that
// two threads can add to that shell at the same time (see for_each_element).
struct DerivativeTarget {
  double* gradient = nullptr;
  double* hessian = nullptr;  // the value array of the Hessian's pattern
  int private_shell = -1;
  double* private_gradient = nullptr;  // from the shell's first gradient entry
  double* private_hessian = nullptr;   // from the first entry of the shell's first column
  // The Jacobians of II of the shells being worked on: shell s's at
  // jacobians + (s mod period) · m, period 2 for one thread's run of steps
  // (a window of two shells), or all shells when period is 0.
  Mat<3, 18>* jacobians = nullptr;
  int period = 0;
  Mat<3, 18>* jacobians_of(int s, int m) const {
    return jacobians + static_cast<std::size_t>(period > 0 ? s % period : s) * m;
  }
};

struct PathEnergy::Impl {
  Topology topology;
  Vertices start, end;
  int steps;
  Material material;
  std::vector<int> fixed;
  int threads = omp_get_max_threads();
  double fold_barrier = 0.0;  // E = +∞ where a free shell has |n + n'| below it (0: the paper's energy)
  std::vector<detail::FaceStencil> stencils;
  std::vector<char> face_has_free;  // some vertex of the face's stencil is free
  detail::HessianLayout layout;
  bool bending;  // η > 0: the bending term and its two-ring stencil are needed
  // The bending values of this evaluation are needed: η > 0, or the caller
  // asked for the terms of each step (reported even when η = 0).
  mutable bool bending_values = false;
  // This evaluation assembles projected_hessian(): semidefinite element terms.
  mutable bool projected = false;

  // Workspace of one evaluation, per (shell or step, face).
  mutable std::vector<Vertices> shells;
  mutable std::vector<Vec3> ii;              // II of shell s, face f at s m + f
  // ∂II/∂q per face, for the shells the threads work on (DerivativeTarget):
  // 432 bytes a face, so a window of two shells per thread, not every shell.
  mutable std::vector<Mat<3, 18>> ii_jacobian;
  mutable bool jacobians_needed = false;  // this evaluation's elements use them
  mutable std::vector<Vec3> alpha;           // ∂W_bend/∂Δ of step k at (k−1) m + f
  mutable std::vector<double> w_mem, w_bend;  // per step and face
  // Per thread: its private copies of the gradient and the Hessian columns
  // of the shell it shares with the previous thread's run of steps.
  mutable std::vector<std::vector<double>> shared_gradient, shared_hessian;

  int num_faces() const { return topology.num_faces(); }
  bool is_free_shell(int s) const { return s >= 1 && s < steps; }

  // Whether `m` already has the Hessian's pattern (then only its values are
  // overwritten). A full comparison: about 1 % of an assembly, and no matrix
  // of another structure is ever filled by mistake.
  bool has_pattern(const Eigen::SparseMatrix<double>& m) const { return layout.same_pattern(m); }
  // hessian_pattern(), built when first asked for (the solvers take the
  // pattern from the Hessian they are given, so it is not kept otherwise).
  mutable std::unique_ptr<Eigen::SparseMatrix<double>> pattern;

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
                  std::vector<EnergyTerms>* step_terms, bool projected_hessian = false) const;
  void second_fundamental_forms() const;
  void fill_jacobians(int s, const DerivativeTarget& target) const;
  double min_edge_normal_sum() const;
  void element(int k, int f, Order order, const DerivativeTarget& target) const;
  void curvature_hessian(int s, int f, const DerivativeTarget& target) const;
  template <class Element, class Curvature>
  void for_each_element(const DerivativeTarget& target, const Element& element, const Curvature& curvature) const;
  template <int Sides, class Column>
  void scatter_blocks(int f, int first_shell, const DerivativeTarget& target, const Column& column_blocks) const;
  void scatter_gradient(const Vec<36>& local, int f, int first_shell, const DerivativeTarget& target) const;
  // The first Hessian entry of shell s's columns, and one past its last.
  Eigen::Index shell_begin(int s) const { return layout.outer[layout.index(s, 0, 0)]; }
  Eigen::Index shell_end(int s) const { return layout.outer[layout.index(s + 1, 0, 0)]; }
};

void PathEnergy::Impl::second_fundamental_forms() const {
  const int m = num_faces();
  ii.resize(static_cast<std::size_t>(steps + 1) * m);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int e = 0; e < (steps + 1) * m; ++e) {
    const int s = e / m, f = e % m;
    ii[e] = kernels::second_fundamental_form(detail::gather_stencil(shells[s], stencils[f]), stencils[f].mask, nullptr);
  }
}

// The Jacobians of II of free shell s, where `target` keeps them (one thread).
void PathEnergy::Impl::fill_jacobians(int s, const DerivativeTarget& target) const {
  if (!jacobians_needed || !is_free_shell(s)) return;
  const int m = num_faces();
  Mat<3, 18>* jacobian = target.jacobians_of(s, m);
  for (int f = 0; f < m; ++f)
    kernels::second_fundamental_form(detail::gather_stencil(shells[s], stencils[f]), stencils[f].mask, &jacobian[f]);
}

// min |n + n'| over the interior edges of the free shells in `shells`.
double PathEnergy::Impl::min_edge_normal_sum() const {
  const int m = num_faces();
  double smallest = 2.0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(min : smallest)
  for (int e = m; e < steps * m; ++e)  // shells 1 .. K−1
    smallest = std::min(smallest, kernels::min_edge_normal_sum(detail::gather_stencil(shells[e / m], stencils[e % m]),
                                                               stencils[e % m].mask));
  return smallest;
}

// One step k (shells k−1 → k), one face f: value, and with `order` its gradient
// and Hessian (all but the curvature of II, see curvature_hessian), scattered.
void PathEnergy::Impl::element(int k, int f, Order order, const DerivativeTarget& target) const {
  const int m = num_faces();
  const int e = (k - 1) * m + f;
  const detail::FaceStencil& s = stencils[f];
  // A face whose stencil is fixed, or a step between fixed shells, has no
  // derivatives to contribute: only its value is computed.
  const bool derivatives = order != Order::kValue && face_has_free[f] && (is_free_shell(k - 1) || is_free_shell(k));
  const bool second = derivatives && order == Order::kHessian;
  const kernels::Gram gu(detail::gather_face(shells[k - 1], s)), gd(detail::gather_face(shells[k], s));
  w_bend[e] = 0.0;
  if (!(gu.det > 0.0) || !(gd.det > 0.0)) {  // det A <= 0: a collapsed (or degenerate) triangle
    w_mem[e] = kInfinity;
    return;
  }
  const Vec3 difference = bending_values ? Vec3(ii[k * m + f] - ii[(k - 1) * m + f]) : Vec3::Zero();
  const auto finite_or_infinity = [](double v) { return std::isfinite(v) ? v : kInfinity; };
  if (!derivatives) {
    w_mem[e] = finite_or_infinity(kernels::membrane_density_value(gu, gd, material.lambda, material.mu));
    if (bending_values) w_bend[e] = finite_or_infinity(kernels::bending_density_value(gu, difference));
    return;
  }
  kernels::Density Wm = kernels::membrane_density(gu, gd, material.lambda, material.mu, second);
  w_mem[e] = finite_or_infinity(Wm.value);
  kernels::Density Wb;
  if (bending) {
    Wb = kernels::bending_density(gu, difference, second);
    w_bend[e] = finite_or_infinity(Wb.value);
    alpha[e] = Wb.gradient.tail<3>();
  }
  if (!std::isfinite(w_mem[e] + w_bend[e])) return;

  // E = K Σ (W_mem + η W_bend) in the invariants z = (ḡ, g, Δ): the Gram
  // entries of the undeformed and the deformed face, and Δ = II(deformed) −
  // II(undeformed). Their Jacobians per stencil vertex: G_a = ∂ḡ/∂q_a and
  // Gd_a = ∂g/∂q_a (face vertices of one shell), D_a = ∂Δ/∂q_a (whole stencil).
  const double K = steps, K_eta = steps * material.eta;
  const Vec3 w_u = K * Wm.gradient.head<3>() + K_eta * Wb.gradient.head<3>();
  const Vec3 w_g = K * Wm.gradient.tail<3>(), w_d = K_eta * Wb.gradient.tail<3>();
  static const Mat<3, 18> kZero = Mat<3, 18>::Zero();  // a fixed shell's II has no derivative
  const Mat<3, 18>& jac_u = bending && is_free_shell(k - 1) ? target.jacobians_of(k - 1, m)[f] : kZero;
  const Mat<3, 18>& jac_d = bending && is_free_shell(k) ? target.jacobians_of(k, m)[f] : kZero;
  Vec<36> g = Vec<36>::Zero();  // undeformed stencil (0..17), deformed stencil (18..35)
  g.head<9>().noalias() = gu.jacobian.transpose() * w_u;
  g.segment<9>(18).noalias() = gd.jacobian.transpose() * w_g;
  if (bending) {
    g.head<18>().noalias() -= jac_u.transpose() * w_d;
    g.tail<18>().noalias() += jac_d.transpose() * w_d;
  }
  scatter_gradient(g, f, k - 1, target);
  if (!second) return;
  if (projected) {
    Wm.hessian = kernels::psd_projection(Wm.hessian);
    if (bending) Wb.hessian = kernels::psd_projection(Wb.hessian);
  }

  // Block (a, b) of Jᵀ (∂²E/∂z²) J, built per column vertex b (no 36×36 matrix):
  // Y_b = (∂²E/∂z²) J_b split by invariant, then the blocks of all row vertices
  // a of one side at once, J_sideᵀ Y_b. Every product has 12 or 20 rows (vectorised).
  const Mat3 Huu = K * Wm.hessian.topLeftCorner<3, 3>() + K_eta * Wb.hessian.topLeftCorner<3, 3>();
  const Mat3 Hug = K * Wm.hessian.topRightCorner<3, 3>(), Hgg = K * Wm.hessian.bottomRightCorner<3, 3>();
  const Mat3 Hud = K_eta * Wb.hessian.topRightCorner<3, 3>(), Hdd = K_eta * Wb.hessian.bottomRightCorner<3, 3>();
  // The Gram entries are quadratic: their curvature weighted by ∂E/∂ḡ, ∂E/∂g.
  const auto vertex_weights = projected ? kernels::Gram::projected_vertex_weights : kernels::Gram::vertex_weights;
  const std::array<Mat3, 2> curvature = {vertex_weights(w_u), vertex_weights(w_g)};
  // Transposed Jacobians, one side's row vertices each: ∂Δ/∂q (all slots), ∂ḡ/∂q and ∂g/∂q (face slots).
  // Their rows are padded with zeros to a multiple of 4, so that the products use full AVX packets.
  std::array<Mat<20, 3>, 2> JD;
  std::array<Mat<12, 3>, 2> JG;
  JD[0] << -jac_u.transpose(), Mat<2, 3>::Zero();
  JD[1] << jac_d.transpose(), Mat<2, 3>::Zero();
  JG[0] << gu.jacobian.transpose(), Mat3::Zero();
  JG[1] << gd.jacobian.transpose(), Mat3::Zero();
  // Y_bᵀ = J_bᵀ (∂²E/∂z²) per invariant, for all stencil vertices b of a side (3 rows each);
  // membrane and bending share no (g, Δ) term.
  struct SideFactors {
    Mat<20, 3> u, g, d;
  };
  std::array<SideFactors, 2> y;
  for (int side = 0; side < 2; ++side) {
    SideFactors& x = y[side];
    x.u.noalias() = JD[side] * Hud.transpose();
    x.g.setZero();
    x.d.noalias() = JD[side] * Hdd.transpose();
    if (side == 0) {
      x.u.topRows<12>().noalias() += JG[0] * Huu.transpose();
      x.g.topRows<12>().noalias() = JG[0] * Hug;
      x.d.topRows<12>().noalias() += JG[0] * Hud;
    } else {
      x.u.topRows<12>().noalias() += JG[1] * Hug.transpose();
      x.g.topRows<12>().noalias() = JG[1] * Hgg.transpose();
    }
  }
  std::array<Mat<20, 3>, 2> strip;  // the blocks of the current column vertex, per row side
  scatter_blocks<2>(f, k - 1, target, [&](int sb, int b) {
    const SideFactors& x = y[sb];
    for (int sa = 0; sa <= sb; ++sa) {
      if (!is_free_shell(k - 1 + sa)) continue;
      if (bending)
        strip[sa].noalias() = JD[sa] * x.d.middleRows<3>(3 * b).transpose();
      else
        strip[sa].setZero();
      strip[sa].topRows<12>().noalias() += JG[sa] * (sa == 0 ? x.u : x.g).middleRows<3>(3 * b).transpose();
    }
    if (b < 3)
      for (int a = 0; a < 3; ++a) strip[sb].block<3, 3>(3 * a, 0).diagonal().array() += curvature[sb](a, b);
    return [&strip](int sa, int a) { return strip[sa].middleRows<3>(3 * a); };
  });
}

// Shell s's share of the bending Hessian through the curvature of II: one
// weighted Hessian per face for both steps it belongs to (+α as the deformed
// shell of step s, −α as the undeformed shell of step s+1).
void PathEnergy::Impl::curvature_hessian(int s, int f, const DerivativeTarget& target) const {
  if (!face_has_free[f]) return;
  const int m = num_faces();
  // The Hessian is linear in the weight: K η folded in.
  const Vec3 weight = (steps * material.eta) * (alpha[(s - 1) * m + f] - alpha[s * m + f]);
  const Mat<18, 18> H = kernels::second_fundamental_form_hessian_upper(
      detail::gather_stencil(shells[s], stencils[f]), stencils[f].mask, weight);
  scatter_blocks<1>(f, s, target, [&H](int, int b) {
    return [&H, b](int, int a) -> Mat3 {
      return a <= b ? Mat3(H.block<3, 3>(3 * a, 3 * b)) : Mat3(H.block<3, 3>(3 * b, 3 * a).transpose());
    };
  });
}

// Calls element(k, f, target) for every step k and face f and then
// curvature(s, f, target) for every free shell s and face f (after the
// elements of steps s and s+1, whose α it needs), so that no two concurrent
// calls write the same entry of the gradient or the Hessian.
template <class Element, class Curvature>
void PathEnergy::Impl::for_each_element(const DerivativeTarget& target, const Element& element,
                                        const Curvature& curvature) const {
  const int m = num_faces();
  const auto faces = [](const auto& body, int index, int from, int until, const DerivativeTarget& to) {
    for (int f = from; f < until; ++f) body(index, f, to);
  };
  DerivativeTarget windowed = target;
  windowed.period = 2;
  if (threads == 1) {
    ii_jacobian.resize(jacobians_needed ? 2 * static_cast<std::size_t>(m) : 0);
    windowed.jacobians = ii_jacobian.data();
    for (int k = 1; k <= steps; ++k) {
      fill_jacobians(k, windowed);
      faces(element, k, 0, m, windowed);
    }
    for (int s = 1; s < steps; ++s) faces(curvature, s, 0, m, target);
  } else if (steps >= threads) {
    // Each thread takes a run of consecutive steps first..last. Two runs share
    // only the shell first − 1 between them: the later thread adds to it in
    // private arrays, summed in at the end, and the shell's curvature term
    // (which needs the α of both runs, hence a barrier) is split by faces
    // between the two threads. With 2 threads and even K both threads have the
    // same work before each of the two barriers (finger, K = 8: equal
    // instruction counts to 0.1 %); runs of unequal length differ by one step.
    shared_gradient.resize(threads);
    shared_hessian.resize(threads);
    ii_jacobian.resize(jacobians_needed ? 2 * static_cast<std::size_t>(threads) * m : 0);
    std::vector<int> shared_shell(threads, -1);
#pragma omp parallel num_threads(threads)
    {
      const int t = omp_get_thread_num(), count = omp_get_num_threads();
      const int first = 1 + t * steps / count, last = (t + 1) * steps / count;
      DerivativeTarget mine = windowed;
      mine.jacobians = ii_jacobian.data() + 2 * static_cast<std::size_t>(t) * m;
      if (t > 0) {
        const int s = shared_shell[t] = first - 1;
        mine.private_shell = s;
        shared_gradient[t].assign(target.gradient ? 3 * layout.num_free : 0, 0.0);
        shared_hessian[t].assign(target.hessian ? shell_end(s) - shell_begin(s) : 0, 0.0);
        mine.private_gradient = shared_gradient[t].data();
        mine.private_hessian = shared_hessian[t].data();
      }
      fill_jacobians(first - 1, mine);
      for (int k = first; k <= last; ++k) {
        fill_jacobians(k, mine);
        faces(element, k, 0, m, mine);
      }
      for (int s = first; s < last; ++s) faces(curvature, s, 0, m, target);
#pragma omp barrier
      if (t > 0) faces(curvature, first - 1, m / 2, m, mine);
      if (last < steps) faces(curvature, last, 0, m / 2, target);
#pragma omp barrier
      for (int u = 1; u < count; ++u) {
        const int s = shared_shell[u];
        const std::vector<double>&g = shared_gradient[u], &h = shared_hessian[u];
        const auto add = [](const std::vector<double>& from, double* to) {
#pragma omp for schedule(static)
          for (std::size_t i = 0; i < from.size(); ++i) to[i] += from[i];
        };
        if (!g.empty()) add(g, target.gradient + layout.index(s, 0, 0));
        if (!h.empty()) add(h, target.hessian + shell_begin(s));
      }
    }
  } else {
    // Few steps: steps of one parity and faces of one colour share no unknown.
    // Every shell's Jacobians are kept (K + 1 < threads: no more than the windows).
    ii_jacobian.resize(jacobians_needed ? static_cast<std::size_t>(steps + 1) * m : 0);
    DerivativeTarget all = target;
    all.jacobians = ii_jacobian.data();
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int s = 0; s <= steps; ++s) fill_jacobians(s, all);
    for (int parity = 1; parity >= 0; --parity)
      for (const auto& colour : layout.colors) {
        const int count = static_cast<int>(colour.size());
        const int parity_steps = (steps - parity) / 2 + parity;  // steps k with k % 2 == parity, 1 <= k <= K
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
        for (int e = 0; e < parity_steps * count; ++e) element(2 * (e / count) + 2 - parity, colour[e % count], all);
      }
    for (const auto& colour : layout.colors) {
      const int count = static_cast<int>(colour.size());
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
      for (int e = 0; e < (steps - 1) * count; ++e) curvature(e / count + 1, colour[e % count], target);
    }
  }
}

// Adds the block (side_a, slot_a) × (side_b, slot_b) for every pair of
// stencil vertices of face f over shells first_shell .. first_shell + Sides − 1
// that lands in the upper triangle: column(side_b, slot_b) is called once per
// free column vertex and returns block(side_a, slot_a), evaluated only for those pairs.
template <int Sides, class Column>
void PathEnergy::Impl::scatter_blocks(int f, int first_shell, const DerivativeTarget& target,
                                      const Column& column_blocks) const {
  const auto& st = stencils[f];
  const int slots = layout.stencil_slots;
  const int* outer = layout.outer.data();
  std::array<int, 6> free;
  for (int i = 0; i < slots; ++i) free[i] = st.vertex[i] < 0 ? -1 : layout.free_index[st.vertex[i]];
  for (int sj = 0; sj < Sides; ++sj) {
    const int column_shell = first_shell + sj;
    if (!is_free_shell(column_shell)) continue;
    const bool redirected = column_shell == target.private_shell;
    double* const base = redirected ? target.private_hessian : target.hessian;
    const Eigen::Index begin = redirected ? shell_begin(column_shell) : 0;
    for (int j = 0; j < slots; ++j) {
      const int b = free[j];
      if (b < 0) continue;
      const auto block = column_blocks(sj, j);
      // The three columns of vertex b; rows of the same shell follow those of the previous one.
      double* const column[3] = {base + (outer[layout.index(column_shell, b, 0)] - begin),
                                 base + (outer[layout.index(column_shell, b, 1)] - begin),
                                 base + (outer[layout.index(column_shell, b, 2)] - begin)};
      const int previous = column_shell >= 2 ? 3 * layout.degree[b] : 0;
      for (int si = 0; si <= sj; ++si) {
        const int row_shell = first_shell + si;
        if (!is_free_shell(row_shell)) continue;
        for (int i = 0; i < slots; ++i) {
          const int a = free[i];
          if (a < 0 || (si == sj && a > b)) continue;
          const int offset = (si == sj ? previous : 0) + 3 * layout.rank[f][6 * i + j];
          const auto values = block(si, i);  // a 3 by 3 matrix or a view of one
          if (si == sj && a == b) {  // the vertex's own block: its upper triangle only
            for (int c = 0; c < 3; ++c)
              for (int r = 0; r <= c; ++r) column[c][offset + r] += values(r, c);
          } else {
            for (int c = 0; c < 3; ++c) Eigen::Map<Vec3>(column[c] + offset) += values.col(c);
          }
        }
      }
    }
  }
}

void PathEnergy::Impl::scatter_gradient(const Vec<36>& local, int f, int first_shell,
                                        const DerivativeTarget& target) const {
  const auto& st = stencils[f];
  for (int side = 0; side < 2; ++side) {
    const int shell = first_shell + side;
    if (!is_free_shell(shell)) continue;
    const bool redirected = shell == target.private_shell;
    double* const shell_gradient = redirected ? target.private_gradient : target.gradient + layout.index(shell, 0, 0);
    for (int i = 0; i < layout.stencil_slots; ++i) {
      const int a = st.vertex[i] < 0 ? -1 : layout.free_index[st.vertex[i]];
      if (a >= 0) Eigen::Map<Vec3>(shell_gradient + 3 * a) += local.segment<3>(18 * side + 3 * i);
    }
  }
}

double PathEnergy::Impl::evaluate(const Eigen::VectorXd& x, Order order, Eigen::VectorXd* grad,
                                  Eigen::SparseMatrix<double>* hess, std::vector<EnergyTerms>* step_terms,
                                  bool projected_hessian) const {
  const Eigen::Index n = layout.size;
  if (x.size() != n)
    throw InputError("path energy: " + std::to_string(x.size()) + " unknowns given, " + std::to_string(n) + " expected");
  if (!x.allFinite()) return kInfinity;
  build_shells(x);
  if (bending && fold_barrier > 0.0 && min_edge_normal_sum() < fold_barrier) return kInfinity;
  const int m = num_faces();
  w_mem.assign(static_cast<std::size_t>(steps) * m, 0.0);
  w_bend.assign(w_mem.size(), 0.0);
  alpha.assign(w_mem.size(), Vec3::Zero());
  bending_values = bending || step_terms != nullptr;
  projected = projected_hessian;
  jacobians_needed = bending && order != Order::kValue;
  if (bending_values) second_fundamental_forms();
  double* hess_values = nullptr;
  if (grad) grad->setZero(n);
  if (hess) {
    if (!has_pattern(*hess)) layout.write_pattern(*hess);  // values zeroed below
    hess_values = hess->valuePtr();
    const Eigen::Index nnz = hess->nonZeros();
#pragma omp parallel for schedule(static) num_threads(threads)
    for (Eigen::Index i = 0; i < nnz; ++i) hess_values[i] = 0.0;
  }

  DerivativeTarget target;
  target.gradient = grad ? grad->data() : nullptr;
  target.hessian = hess_values;
  if (order == Order::kValue) {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int e = 0; e < steps * m; ++e) element(e / m + 1, e % m, order, target);
  } else {
    const bool curvature = order == Order::kHessian && bending && !projected;  // the curvature of II is indefinite
    for_each_element(
        target, [&](int k, int f, const DerivativeTarget& to) { element(k, f, order, to); },
        [&](int shell, int f, const DerivativeTarget& to) {
          if (curvature) curvature_hessian(shell, f, to);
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
  p.face_has_free.assign(p.stencils.size(), 0);
  for (std::size_t f = 0; f < p.stencils.size(); ++f)
    for (int slot = 0; slot < p.layout.stencil_slots; ++slot) {
      const int v = p.stencils[f].vertex[slot];
      if (v >= 0 && p.layout.free_index[v] >= 0) p.face_has_free[f] = 1;
    }
}

PathEnergy::~PathEnergy() = default;
PathEnergy::PathEnergy(PathEnergy&&) noexcept = default;
PathEnergy& PathEnergy::operator=(PathEnergy&&) noexcept = default;

int PathEnergy::steps() const { return impl_->steps; }
int PathEnergy::num_vertices() const { return impl_->topology.num_vertices; }
int PathEnergy::num_free_vertices() const { return impl_->layout.num_free; }
Eigen::Index PathEnergy::num_unknowns() const { return impl_->layout.size; }
Eigen::Index PathEnergy::hessian_nonzeros() const { return impl_->layout.nonzeros(); }
const Topology& PathEnergy::topology() const { return impl_->topology; }
const Material& PathEnergy::material() const { return impl_->material; }
const std::vector<int>& PathEnergy::fixed_vertices() const { return impl_->fixed; }
void PathEnergy::set_threads(int threads) {
  if (threads < 1) throw InputError("invalid parameter threads = " + std::to_string(threads) + ": must be >= 1");
  impl_->threads = threads;
}
int PathEnergy::threads() const { return impl_->threads; }

void PathEnergy::set_fold_barrier(double threshold) {
  if (!(threshold >= 0.0 && threshold < 2.0))
    throw InputError("invalid parameter fold barrier = " + std::to_string(threshold) + ": must be in [0, 2)");
  impl_->fold_barrier = threshold;
}
double PathEnergy::fold_barrier() const { return impl_->fold_barrier; }

double PathEnergy::min_edge_normal_sum(const Eigen::VectorXd& x) const {
  if (x.size() != num_unknowns())
    throw InputError("path energy: " + std::to_string(x.size()) + " unknowns given, " +
                     std::to_string(num_unknowns()) + " expected");
  impl_->build_shells(x);
  return impl_->min_edge_normal_sum();
}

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

double PathEnergy::projected_hessian(const Eigen::VectorXd& x, Eigen::SparseMatrix<double>& upper,
                                     Eigen::VectorXd* grad) const {
  Eigen::VectorXd scratch;
  return impl_->evaluate(x, Order::kHessian, grad ? grad : &scratch, &upper, nullptr, true);
}

const Eigen::SparseMatrix<double>& PathEnergy::hessian_pattern() const {
  if (!impl_->pattern) impl_->pattern = std::make_unique<Eigen::SparseMatrix<double>>(impl_->layout.pattern());
  return *impl_->pattern;
}

}  // namespace shellnewton
