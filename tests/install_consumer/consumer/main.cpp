// Computes W[A, B] and W[A, A] with the installed library, the long way and
// with the one-call entry (shellnewton.h), and solves a 2-step path.
// Usage: consumer A.ply B.ply; exit status 0 when W[A, B] is finite and > 0,
// W[A, A] == 0, both ways agree and the path solve converges.
#include <cmath>
#include <cstdio>
#include <exception>
#include <shellnewton/config.h>
#include <shellnewton/energy.h>
#include <shellnewton/errors.h>
#include <shellnewton/mesh.h>
#include <shellnewton/shellnewton.h>

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: consumer A.ply B.ply\n");
    return 2;
  }
  try {
    const shellnewton::Mesh a = shellnewton::read_mesh(argv[1]);
    const shellnewton::Mesh b = shellnewton::read_mesh(argv[2]);
    shellnewton::validate_shell(a, argv[1]);
    shellnewton::validate_shell(b, argv[2]);
    shellnewton::check_same_connectivity(a, argv[1], b, argv[2]);
    const shellnewton::Topology topology =
        shellnewton::build_topology(a.faces, static_cast<int>(a.vertices.rows()), argv[1]);
    shellnewton::Material material;
    material.validate();

    const double w_ab = shellnewton::deformation_energy(topology, material, a.vertices, b.vertices).total(material.eta);
    const double w_aa = shellnewton::deformation_energy(topology, material, a.vertices, a.vertices).total(material.eta);
    std::printf("shellnewton %s: W[A, B] = %.17g, W[A, A] = %.17g\n", SHELLNEWTON_VERSION, w_ab, w_aa);
    if (!std::isfinite(w_ab) || !(w_ab > 0)) {
      std::fprintf(stderr, "consumer: W[A, B] should be finite and > 0\n");
      return 1;
    }
    if (w_aa != 0.0) {
      std::fprintf(stderr, "consumer: W[A, A] should be exactly 0\n");
      return 1;
    }

    const shellnewton::ShellPair pair = shellnewton::load_shell_pair(argv[1], argv[2]);
    if (pair.energy(material) != w_ab) {
      std::fprintf(stderr, "consumer: ShellPair::energy differs from deformation_energy\n");
      return 1;
    }
    const shellnewton::PathSolution path = shellnewton::solve_path(pair, 2, material);
    std::printf("solve_path: %s, E = %.17g\n", shellnewton::to_string(path.summary.status).c_str(),
                path.summary.path_energy);
    if (!path.summary.converged()) {
      std::fprintf(stderr, "consumer: the 2-step path did not converge: %s\n", path.summary.message.c_str());
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
}
