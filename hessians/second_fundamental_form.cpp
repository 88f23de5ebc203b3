#include "second_fundamental_form.h"

#include <algorithm>
#include <array>

namespace shellnewton::kernels {
namespace {

// Derivatives with respect to a stencil are kept as one 3×3 block per vertex
// slot; every normal below depends on at most four of the six slots.
using SlotBlocks = std::array<Mat3, 6>;

// For a unit vector N = m/|m| and a fixed w, the Hessian of w·N is
//   H_w(N) = H_{w̃}(m) − J_mᵀ S J_m / |m|²,
//   w̃ = (w − (w·N) N) / |m|,  S = s I + w Nᵀ + N wᵀ − 3 s N Nᵀ,  s = w·N,
// so a normalised vector only needs its source's Hessian contracted once.
Mat3 normalisation_curvature(const Vec3& w, const Vec3& unit, double length) {
  const double s = w.dot(unit);
  const Mat3 S = s * Mat3::Identity() + w * unit.transpose() + unit * w.transpose() -
                 3.0 * s * unit * unit.transpose();
  return S / (length * length);
}

Vec3 projected_weight(const Vec3& w, const Vec3& unit, double length) {
  return (w - w.dot(unit) * unit) / length;
}

// The Hessians below are symmetric: only the vertex blocks (a, b) with a <= b
// are accumulated, which halves the work. add_block adds M to block (a, b),
// transposed into block (b, a) when a > b.
void add_block(Mat<18, 18>& H, int a, int b, const Mat3& M) {
  if (a <= b)
    H.block<3, 3>(3 * a, 3 * b) += M;
  else
    H.block<3, 3>(3 * b, 3 * a) += M.transpose();
}

// H −= Jᵀ S J on the slots `slots` (upper blocks only).
template <std::size_t K>
void subtract_congruence(const SlotBlocks& J, const Mat3& S, const std::array<int, K>& slots, Mat<18, 18>& H) {
  for (std::size_t x = 0; x < K; ++x) {
    const Mat3 JaS = J[slots[x]].transpose() * S;
    for (std::size_t y = 0; y < K; ++y)
      if (slots[x] <= slots[y]) H.block<3, 3>(3 * slots[x], 3 * slots[y]).noalias() -= JaS * J[slots[y]];
  }
}

// [e]× M (each column crossed with e) and M [e]× (each row crossed with e, from
// xᵀ[e]× = (x × e)ᵀ): products with a cross-product matrix in 18 multiplications.
Mat3 cross_times(const Vec3& e, const Mat3& M) {
  Mat3 out;
  for (int j = 0; j < 3; ++j) out.col(j) = e.cross(M.col(j));
  return out;
}
Mat3 times_cross(const Mat3& M, const Vec3& e) {
  Mat3 out;
  for (int r = 0; r < 3; ++r) out.row(r) = M.row(r).cross(e.transpose());
  return out;
}

// The unit normal of the triangle on slots (a, b, c) of a stencil, z = (q_b − q_a) × (q_c − q_a).
struct TriangleNormal {
  std::array<int, 3> slots{0, 1, 2};
  Vec3 n = Vec3::Zero();
  double length = 0.0;    // |z| = twice the area
  std::array<Vec3, 3> e;  // ∂z/∂q = [e]× on the three slots

  TriangleNormal() = default;
  TriangleNormal(const Vec<18>& q, int a, int b, int c) : slots{a, b, c} {
    const Vec3 pa = q.segment<3>(3 * a), pb = q.segment<3>(3 * b), pc = q.segment<3>(3 * c);
    const Vec3 z = (pb - pa).cross(pc - pa);
    length = z.norm();
    n = z / length;
    e = {pc - pb, pa - pc, pb - pa};
  }

  // Row `row` of J += wᵀ ∂n/∂q. With ∂n/∂q = (I − n nᵀ) [e]× / |z| on each slot,
  // wᵀ ∂n/∂q_k = (w⊥ × e_k)ᵀ / |z|, w⊥ = w − (w·n) n: no 3 by 3 matrix is needed.
  void add_contraction(const Vec3& w, int row, Mat<3, 18>& J) const {
    const Vec3 w_perp = projected_weight(w, n, length);
    for (int k = 0; k < 3; ++k) J.block<1, 3>(row, 3 * slots[k]) += w_perp.cross(e[k]).transpose();
  }
};

// A triangle normal with its derivative, for Hessians.
struct DifferentiatedNormal : TriangleNormal {
  std::array<Mat3, 3> dn;  // ∂n/∂q = (I − n nᵀ) [e]× / |z| = ([e]× − n (n × e)ᵀ) / |z|

  DifferentiatedNormal() = default;
  DifferentiatedNormal(const Vec<18>& q, int a, int b, int c) : TriangleNormal(q, a, b, c) {
    for (int k = 0; k < 3; ++k) dn[k] = (cross_matrix(e[k]) - n * n.cross(e[k]).transpose()) / length;
  }

  void add_jacobian(SlotBlocks& J) const {
    for (int k = 0; k < 3; ++k) J[slots[k]] += dn[k];
  }

  // H += ∂²(w·n)/∂q² (upper blocks). z is bilinear: ∂²(w·z)/∂q_a∂q_b = −[w]×,
  // cyclically in (a, b, c).
  void add_hessian(const Vec3& w, Mat<18, 18>& H) const {
    const Mat3 W = cross_matrix(projected_weight(w, n, length));
    const Mat3 S = normalisation_curvature(w, n, length);
    for (int k = 0; k < 3; ++k) {
      add_block(H, slots[k], slots[(k + 1) % 3], -W);
      const Mat3 JkS = cross_times(e[k], S);  // −[e_k]×ᵀ S, S symmetric
      for (int l = 0; l < 3; ++l)
        if (slots[k] <= slots[l]) H.block<3, 3>(3 * slots[k], 3 * slots[l]) += times_cross(JkS, e[l]);
    }
  }
};

// Edge normals N_i, the normalised sums of the face's and the neighbour's unit
// normals (N_i = n where edge i has no neighbour), with the triangle normals
// they sum: TriangleNormal for the value and the Jacobian, DifferentiatedNormal
// for the Hessian.
template <class Normal>
struct EdgeNormalSums {
  Normal face;
  std::array<Normal, 3> neighbor;  // the neighbour across edge i traverses it from slot i+2 to i+1
  NeighborMask mask;
  std::array<Vec3, 3> N;
  std::array<double, 3> length;  // |n + n'_i|, 1 without a neighbour

  EdgeNormalSums(const Vec<18>& q, const NeighborMask& m) : face(q, 0, 1, 2), mask(m) {
    for (int i = 0; i < 3; ++i) {
      N[i] = face.n;
      length[i] = 1.0;
      if (!mask.present[i]) continue;
      neighbor[i] = Normal(q, (i + 2) % 3, (i + 1) % 3, 3 + i);
      const Vec3 sum = face.n + neighbor[i].n;
      length[i] = sum.norm();
      N[i] = sum / length[i];
    }
  }
};

// The edge normals with their derivatives ∂N_i/∂q, for the Hessian.
struct EdgeNormals : EdgeNormalSums<DifferentiatedNormal> {
  std::array<SlotBlocks, 3> dN;  // nonzero on slots 0, 1, 2 and 3 + i
  std::array<SlotBlocks, 3> dm;  // ∂(n + n'_i)/∂q

  EdgeNormals(const Vec<18>& q, const NeighborMask& m) : EdgeNormalSums(q, m) {
    for (int i = 0; i < 3; ++i) {
      dm[i].fill(Mat3::Zero());
      face.add_jacobian(dm[i]);
      if (!mask.present[i]) {
        dN[i] = dm[i];
        continue;
      }
      neighbor[i].add_jacobian(dm[i]);
      const Mat3 projection = (Mat3::Identity() - N[i] * N[i].transpose()) / length[i];
      for (int t : {0, 1, 2, 3 + i}) dN[i][t].noalias() = projection * dm[i][t];
      for (int j = 0; j < 3; ++j)
        if (j != i) dN[i][3 + j].setZero();  // the other neighbours' slots
    }
  }

  // H += ∂²(Σ_i w_i · N_i)/∂q² for fixed weights w_i (upper blocks).
  void add_hessian(const std::array<Vec3, 3>& w, Mat<18, 18>& H) const {
    Vec3 face_weight = Vec3::Zero();  // H_w(n) is linear in w: contract the face normal once
    for (int i = 0; i < 3; ++i) {
      if (!mask.present[i]) {
        face_weight += w[i];
        continue;
      }
      const Vec3 wt = projected_weight(w[i], N[i], length[i]);
      face_weight += wt;
      neighbor[i].add_hessian(wt, H);
      const std::array<int, 4> slots{i, (i + 1) % 3, (i + 2) % 3, 3 + i};
      subtract_congruence(dm[i], normalisation_curvature(w[i], N[i], length[i]), slots, H);
    }
    face.add_hessian(face_weight, H);
  }
};

Vec3 edge_vector(const Vec<18>& q, int k) {
  return q.segment<3>(3 * ((k + 2) % 3)) - q.segment<3>(3 * ((k + 1) % 3));
}

}  // namespace

Vec3 second_fundamental_form(const Vec<18>& q, const NeighborMask& mask, Mat<3, 18>* jacobian) {
  // The Jacobian contracts each normal's derivative with a weight vector
  // (TriangleNormal::add_contraction) instead of forming ∂N_i/∂q as
  // EdgeNormals does for the Hessian (the gradient 0.69 times as long on the
  // finger, docs/model.md, "Evaluating the derivatives").
  const EdgeNormalSums<TriangleNormal> normals(q, mask);
  const auto& N = normals.N;
  Vec3 ii;
  if (jacobian) jacobian->setZero();
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    const Vec3 e = edge_vector(q, k);
    const Vec3 dN = N[i] - N[j];
    ii[k] = 2.0 * dN.dot(e);
    if (!jacobian) continue;
    // 2 eᵀ ∂N_l/∂q = wᵀ ∂(n + n'_l)/∂q with w = 2 (I − N_l N_lᵀ) e / |n + n'_l| (N_l = n: w = 2e).
    Vec3 face_weight = Vec3::Zero();
    for (const auto& [l, sign] : {std::pair{i, 2.0}, std::pair{j, -2.0}}) {
      if (!mask.present[l]) {
        face_weight += sign * e;
        continue;
      }
      const Vec3 w = sign * projected_weight(e, N[l], normals.length[l]);
      normals.neighbor[l].add_contraction(w, k, *jacobian);
      face_weight += w;
    }
    normals.face.add_contraction(face_weight, k, *jacobian);
    jacobian->block<1, 3>(k, 3 * j) += 2.0 * dN.transpose();  // ∂e_k/∂q_{k+2} = I
    jacobian->block<1, 3>(k, 3 * i) -= 2.0 * dN.transpose();  // ∂e_k/∂q_{k+1} = −I
  }
  return ii;
}

double min_edge_normal_sum(const Vec<18>& q, const NeighborMask& mask) {
  const EdgeNormalSums<TriangleNormal> normals(q, mask);
  double smallest = 2.0;
  for (int i = 0; i < 3; ++i)
    if (mask.present[i]) smallest = std::min(smallest, normals.length[i]);
  return smallest;
}

Mat<18, 18> second_fundamental_form_hessian_upper(const Vec<18>& q, const NeighborMask& mask, const Vec3& alpha) {
  const EdgeNormals normals(q, mask);
  // Σ_k α_k II_k = Σ_i N_i · w_i with w_i = 2 (α_{i−1} e_{i−1} − α_{i+1} e_{i+1}).
  std::array<Vec3, 3> w;
  Mat<18, 18> H = Mat<18, 18>::Zero();
  for (int i = 0; i < 3; ++i) {
    const int prev = (i + 2) % 3, next = (i + 1) % 3;
    w[i] = 2.0 * (alpha[prev] * edge_vector(q, prev) - alpha[next] * edge_vector(q, next));
    // w_i is linear in q: e_{i−1} = q_{i+1} − q_i, e_{i+1} = q_i − q_{i+2}.
    // The mixed terms ∂N_iᵀ ∂w_i + ∂w_iᵀ ∂N_i, with ∂w_i = Σ_t coef_t I at slot t.
    const std::array<std::pair<int, double>, 3> coef{{{next, 2.0 * alpha[prev]},
                                                      {i, -2.0 * (alpha[prev] + alpha[next])},
                                                      {prev, 2.0 * alpha[next]}}};
    // Block (t, slot) gets c (∂N_i/∂q_t)ᵀ, kept as the upper one of it and its mirror.
    for (int t : {0, 1, 2, 3 + i}) {
      const Mat3& dN = normals.dN[i][t];
      for (const auto& [slot, c] : coef) {
        if (t < slot)
          H.block<3, 3>(3 * t, 3 * slot) += c * dN.transpose();
        else if (t > slot)
          H.block<3, 3>(3 * slot, 3 * t) += c * dN;
        else
          H.block<3, 3>(3 * t, 3 * t) += c * (dN + dN.transpose());
      }
    }
  }
  normals.add_hessian(w, H);
  return H;
}

Mat<18, 18> second_fundamental_form_hessian(const Vec<18>& q, const NeighborMask& mask, const Vec3& alpha) {
  Mat<18, 18> H = second_fundamental_form_hessian_upper(q, mask, alpha);
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < a; ++b) H.block<3, 3>(3 * a, 3 * b) = H.block<3, 3>(3 * b, 3 * a).transpose();
  return H;
}

}  // namespace shellnewton::kernels
