#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on a bundled example:
# the discrete geodesic between the two poses of the finger (scenes/finger.toml),
# written to shellnewton-out/ (shells and report.json). The build is portable;
# SHELLNEWTON_NATIVE=ON bash scripts/run-example.sh builds for this machine
# only (-march=native; docs/native_vs_portable.md).
set -euo pipefail
# shellcheck source=scripts/setup.sh
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
install_packages
configure_and_build -- --target shellnewton_cli

cd "$SHELLNEWTON_ROOT"
shellnewton="$SHELLNEWTON_BUILD_DIR/shellnewton"
"$shellnewton" solve scenes/finger.toml --out shellnewton-out
