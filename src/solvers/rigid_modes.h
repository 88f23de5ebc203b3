#pragma once
// The rigid modes of the interior shells: the infinitesimal rigid motions of
// a shell that keep its fixed vertices in place, along which E is flat (W is
// invariant under a rigid motion of either argument). One
// rule for every backend and for the second-order check: the motions (t, ω)
// with t + ω × p = 0 at every fixed vertex p, by the rank of that system:
// 6 without fixed vertices, 3 (rotations about it) with one, 1 (the rotation
// about their line) with two or more collinear ones, 0 with three or more
// non-collinear ones. Collinearity is decided relative to the shell's size.

#include <Eigen/Core>
#include <shellnewton/path_energy.h>
#include <vector>

namespace shellnewton::detail {

/// Singular values of the pinning system below this fraction of the largest
/// count as zero: fixed vertices this close to a line (relative to the
/// shell's RMS radius) leave the rotation about it.
constexpr double kCollinearTolerance = 1e-8;

/// Basis (columns, 6 × m) of the rigid motions (t, ω · length) that keep the
/// points `fixed` in place; the points are relative to the centre the
/// rotations are about, `length` makes ω dimensionless. m is 6, 3, 1 or 0.
Eigen::MatrixXd unpinned_rigid_motions(const std::vector<Eigen::Vector3d>& fixed, double length);

/// The rigid modes of interior shell `shell` (0-based: shell k = shell + 1 of
/// the path) at the unknowns x, as columns over that shell's 3f free
/// unknowns: v_j = t + ω × (x_j − c) / r for the free vertices j, c their
/// centroid and r their RMS radius. Not orthonormal; 0 columns when pinned.
Eigen::MatrixXd rigid_mode_basis(const PathEnergy& path, const Eigen::VectorXd& x, int shell);

/// rigid_mode_basis of every interior shell.
std::vector<Eigen::MatrixXd> rigid_mode_bases(const PathEnergy& path, const Eigen::VectorXd& x);

/// The number of rigid modes of each interior shell (at x).
std::vector<int> rigid_mode_counts(const PathEnergy& path, const Eigen::VectorXd& x);

/// Whether some interior shell has a rigid mode.
bool has_rigid_modes(const PathEnergy& path, const Eigen::VectorXd& x);

}  // namespace shellnewton::detail
