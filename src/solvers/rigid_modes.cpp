#include "solvers/rigid_modes.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

namespace shellnewton::detail {
namespace {

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

}  // namespace

Eigen::MatrixXd unpinned_rigid_motions(const std::vector<Eigen::Vector3d>& fixed, double length) {
  if (fixed.empty()) return Eigen::MatrixXd::Identity(6, 6);
  // Row block j: t + (ω / length) × p_j · length = t − [p_j / length]× (ω length).
  Eigen::MatrixXd pin(3 * fixed.size(), 6);
  for (std::size_t j = 0; j < fixed.size(); ++j)
    pin.middleRows<3>(3 * static_cast<Eigen::Index>(j)) << Eigen::Matrix3d::Identity(), -cross_matrix(fixed[j] / length);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(pin, Eigen::ComputeFullV);
  svd.setThreshold(kCollinearTolerance);
  return svd.matrixV().rightCols(6 - svd.rank());
}

namespace {

// The basis of rigid_mode_basis, with the shell's vertices (fixed ones among them) given.
Eigen::MatrixXd shell_basis(const PathEnergy& path, const Eigen::VectorXd& x, int shell, const Vertices& positions) {
  const int free = path.num_free_vertices();
  if (free == 0) return Eigen::MatrixXd(0, 0);
  const auto vertex = [&](int j) { return Eigen::Vector3d(x.segment<3>(3 * (free * shell + j))); };
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int j = 0; j < free; ++j) centroid += vertex(j) / free;
  double length = 0.0;  // RMS distance to the centroid
  for (int j = 0; j < free; ++j) length += (vertex(j) - centroid).squaredNorm() / free;
  length = length > 0 ? std::sqrt(length) : 1.0;
  std::vector<Eigen::Vector3d> fixed;
  for (int v : path.fixed_vertices()) fixed.push_back(positions.row(v).transpose() - centroid);
  const Eigen::MatrixXd motions = unpinned_rigid_motions(fixed, length);
  Eigen::MatrixXd basis(3 * free, motions.cols());
  for (Eigen::Index m = 0; m < motions.cols(); ++m)
    for (int j = 0; j < free; ++j)
      basis.col(m).segment<3>(3 * j) =
          motions.col(m).head<3>() + motions.col(m).tail<3>().cross((vertex(j) - centroid) / length);
  return basis;
}

}  // namespace

Eigen::MatrixXd rigid_mode_basis(const PathEnergy& path, const Eigen::VectorXd& x, int shell) {
  return shell_basis(path, x, shell, path.shells(x)[static_cast<std::size_t>(shell) + 1]);
}

std::vector<Eigen::MatrixXd> rigid_mode_bases(const PathEnergy& path, const Eigen::VectorXd& x) {
  const std::vector<Vertices> shells = path.shells(x);
  std::vector<Eigen::MatrixXd> bases;
  for (int shell = 0; shell + 1 < path.steps(); ++shell)
    bases.push_back(shell_basis(path, x, shell, shells[static_cast<std::size_t>(shell) + 1]));
  return bases;
}

std::vector<int> rigid_mode_counts(const PathEnergy& path, const Eigen::VectorXd& x) {
  std::vector<int> counts;
  for (const Eigen::MatrixXd& basis : rigid_mode_bases(path, x)) counts.push_back(static_cast<int>(basis.cols()));
  return counts;
}

bool has_rigid_modes(const PathEnergy& path, const Eigen::VectorXd& x) {
  for (int count : rigid_mode_counts(path, x))
    if (count > 0) return true;
  return false;
}

}  // namespace shellnewton::detail
