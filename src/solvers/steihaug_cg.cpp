#include "solvers/steihaug_cg.h"

#include <algorithm>
#include <cmath>
#include <shellnewton/errors.h>

namespace shellnewton::detail {
namespace {

// The two roots τ₋ < 0 < τ₊ of ‖s + τd‖²_M = Δ² for ‖s‖_M < Δ, from
// ‖s‖²_M, sᵀMd and ‖d‖²_M, each in the form that avoids cancellation.
struct BoundaryRoots {
  double negative, positive;
};

BoundaryRoots boundary_roots(double ss, double sd, double dd, double radius) {
  const double gap = radius * radius - ss;  // > 0
  const double root = std::sqrt(sd * sd + dd * gap);
  if (sd >= 0) return {-(sd + root) / dd, gap / (sd + root)};
  return {gap / (sd - root), (root - sd) / dd};
}

}  // namespace

TrustRegionStep steihaug_cg(const LinearMap& hessian, const LinearMap& precondition, const Eigen::VectorXd& gradient,
                            double radius, double relative_tolerance, int max_iterations,
                            double absolute_tolerance) {
  SHELLNEWTON_CHECK(radius > 0 && max_iterations >= 1);
  const Eigen::Index n = gradient.size();
  TrustRegionStep out;
  out.step = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd r = gradient, z(n), hd(n);
  precondition(r, z);
  double rz = r.dot(z);
  if (!(rz > 0)) return out;  // no gradient left in the preconditioned norm
  const double tolerance = relative_tolerance * std::sqrt(rz);
  Eigen::VectorXd d = -z;
  double ss = 0.0, sd = 0.0, dd = rz;  // ‖s‖²_M, sᵀMd, ‖d‖²_M

  // Moves s along d onto the boundary, to the root with the lower model value.
  const auto to_boundary = [&](double curvature, CgStop stop) {
    out.stop = stop;
    if (!std::isfinite(radius)) return;  // plain CG: stop where it is
    const BoundaryRoots roots = boundary_roots(ss, sd, dd, radius);
    const double slope = r.dot(d);
    const auto model_change = [&](double t) { return t * slope + 0.5 * t * t * curvature; };
    const double t = model_change(roots.negative) < model_change(roots.positive) ? roots.negative : roots.positive;
    out.step += t * d;
    out.model += model_change(t);
    out.norm = radius;
  };

  while (out.iterations < max_iterations) {
    hessian(d, hd);
    ++out.iterations;
    const double curvature = d.dot(hd);
    if (!(curvature > 0)) {
      to_boundary(curvature, CgStop::kNegativeCurvature);
      return out;
    }
    const double alpha = rz / curvature;
    const double next_ss = ss + 2 * alpha * sd + alpha * alpha * dd;
    if (next_ss >= radius * radius) {
      to_boundary(curvature, CgStop::kBoundary);
      return out;
    }
    out.step += alpha * d;
    out.model -= 0.5 * alpha * rz;
    ss = next_ss;
    out.norm = std::sqrt(ss);
    r += alpha * hd;
    precondition(r, z);
    const double next_rz = r.dot(z);
    const bool small_enough = absolute_tolerance > 0 && r.norm() <= absolute_tolerance;  // a norm only when asked
    if (!(std::sqrt(std::max(next_rz, 0.0)) > tolerance) || small_enough) {
      out.stop = CgStop::kResidual;
      return out;
    }
    const double beta = next_rz / rz;
    rz = next_rz;
    sd = beta * (sd + alpha * dd);
    dd = rz + beta * beta * dd;
    d = beta * d - z;
  }
  out.stop = CgStop::kIterationLimit;
  return out;
}

double eisenstat_walker_forcing(double forcing, double reduction, double max_forcing) {
  double next = 0.9 * reduction * reduction;
  if (0.9 * forcing * forcing > 0.1) next = std::max(next, 0.9 * forcing * forcing);
  return std::min(max_forcing, next);
}

double cg_iterations_per_digit(int iterations, double relative_tolerance) {
  return iterations / std::max(1.0, -std::log10(relative_tolerance));
}

}  // namespace shellnewton::detail
