#pragma once
// The best concentric path between two scaled copies of one closed mesh S
// (docs/accuracy.md): among paths whose shells are r_k S, k = 0..K, with r_0
// and r_K given, the path energy E(r) = K Σ_k W[r_{k−1} S, r_k S] depends on
// the K − 1 interior radii only. It is minimised here by Newton's method in
// those few variables, with the exact derivatives of the library's path
// energy restricted to the concentric family: dE/dr_k = ∇_k E · S and
// d²E/dr_j dr_k = Sᵀ H_jk S (x is linear in r). This uses the library's
// energy but none of its solvers, so it is an independent reference for
// them (the Table 2 benchmark and tests/concentric_test.cpp).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <shellnewton/energy.h>
#include <shellnewton/mesh.h>
#include <shellnewton/path_energy.h>
#include <vector>

namespace shellnewton::bench {

/// The concentric minimiser and how the minimisation ended.
struct ConcentricPath {
  std::vector<double> radii;     ///< r_0 … r_K (the ends as given)
  double path_energy = 0.0;      ///< E at the radii
  double gradient_norm = 0.0;    ///< ‖dE/dr‖ over the interior radii at the end
  double initial_gradient_norm = 0.0;
  int iterations = 0;            ///< Newton steps taken
};

/// The unknowns of the path r_1 S, …, r_{K−1} S of `path` (no fixed vertices).
inline Eigen::VectorXd concentric_unknowns(const PathEnergy& path, const Vertices& unit,
                                           const std::vector<double>& radii) {
  std::vector<Vertices> shells;
  for (double r : radii) shells.push_back(r * unit);
  return path.unknowns(shells);
}

/// Minimises E over the interior radii of concentric paths from r0·unit to
/// rK·unit in `steps` steps, to round-off: Newton steps (with halving while E
/// rises beyond its round-off) until two steps in a row fail to halve the
/// smallest ‖dE/dr‖ so far, or the step is below the round-off of the radii;
/// the iterate with the smallest ‖dE/dr‖ is returned. Starts from the
/// geometric mean radii.
inline ConcentricPath concentric_optimum(const Topology& topology, const Vertices& unit, double r0, double rK,
                                         int steps, const Material& material) {
  const PathEnergy path(topology, r0 * unit, rK * unit, steps, material);
  const int m = steps - 1;  // interior radii
  const Eigen::Index block = 3 * static_cast<Eigen::Index>(unit.rows());
  const Eigen::VectorXd direction = Eigen::Map<const Eigen::VectorXd>(unit.data(), block);  // d x_k / d r_k

  ConcentricPath best;
  best.radii.resize(static_cast<std::size_t>(steps + 1));
  for (int k = 0; k <= steps; ++k) best.radii[static_cast<std::size_t>(k)] = r0 * std::pow(rK / r0, double(k) / steps);
  if (m == 0) {
    best.path_energy = path.energy(Eigen::VectorXd());
    return best;
  }

  // E, dE/dr and d²E/dr² at `radii`.
  Eigen::SparseMatrix<double> upper;
  Eigen::VectorXd grad;
  const auto derivatives = [&](const std::vector<double>& radii, Eigen::VectorXd& g, Eigen::MatrixXd& h) {
    const double e = path.hessian(concentric_unknowns(path, unit, radii), upper, &grad);
    g.resize(m);
    h.resize(m, m);
    for (int k = 0; k < m; ++k) {
      g(k) = grad.segment(k * block, block).dot(direction);
      Eigen::VectorXd column = Eigen::VectorXd::Zero(m * block);
      column.segment(k * block, block) = direction;
      const Eigen::VectorXd product = upper.selfadjointView<Eigen::Upper>() * column;
      for (int j = 0; j < m; ++j) h(j, k) = product.segment(j * block, block).dot(direction);
    }
    return e;
  };
  const auto energy = [&](const std::vector<double>& radii) {
    return path.energy(concentric_unknowns(path, unit, radii));
  };

  std::vector<double> radii = best.radii;
  Eigen::VectorXd g;
  Eigen::MatrixXd h;
  double e = derivatives(radii, g, h);
  best.path_energy = e;
  best.gradient_norm = best.initial_gradient_norm = g.norm();
  const double scale = std::max(r0, rK), eps = std::numeric_limits<double>::epsilon();
  int without_progress = 0;
  for (int iteration = 1; iteration <= 100 && without_progress < 2; ++iteration) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(h);
    Eigen::VectorXd step = ldlt.info() == Eigen::Success && ldlt.isPositive() ? Eigen::VectorXd(ldlt.solve(-g))
                                                                               : Eigen::VectorXd(-g);
    if (step.lpNorm<Eigen::Infinity>() <= 4 * eps * scale) break;  // nothing left to resolve
    std::vector<double> trial = radii;
    double e_trial = std::numeric_limits<double>::infinity();
    for (int halving = 0; halving < 60; ++halving, step *= 0.5) {
      for (int k = 0; k < m; ++k) trial[static_cast<std::size_t>(k + 1)] = radii[static_cast<std::size_t>(k + 1)] + step(k);
      e_trial = energy(trial);
      if (e_trial <= e + 1e-13 * std::abs(e)) break;  // E may only rise within its round-off
    }
    if (!(e_trial <= e + 1e-13 * std::abs(e))) break;
    radii = trial;
    e = derivatives(radii, g, h);
    if (g.norm() < best.gradient_norm) {
      without_progress = g.norm() < 0.5 * best.gradient_norm ? 0 : without_progress + 1;
      best.radii = radii;
      best.path_energy = e;
      best.gradient_norm = g.norm();
      best.iterations = iteration;
    } else {
      ++without_progress;
    }
  }
  return best;
}

}  // namespace shellnewton::bench
