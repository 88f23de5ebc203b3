#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on a bundled example:
# the energy of deforming the finger (data/finger) and the path energy of the
# two-shell path between its poses.
set -euo pipefail
# shellcheck source=scripts/setup.sh
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
install_packages
configure_and_build -- --target shellnewton_cli

cd "$SHELLNEWTON_ROOT"
shellnewton="$SHELLNEWTON_BUILD_DIR/shellnewton"
"$shellnewton" energy --undeformed data/finger/finger0.ply --deformed data/finger/finger1.ply --eta 1e-4
"$shellnewton" path-energy data/finger/finger0.ply data/finger/finger1.ply --eta 1e-4 --json
