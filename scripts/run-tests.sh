#!/usr/bin/env bash
# Installs what is missing, builds with warnings as errors, and runs every test
# except those labelled "slow".
set -euo pipefail
# shellcheck source=scripts/setup.sh
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
install_packages
configure_and_build -DSHELLNEWTON_WERROR=ON
ctest --test-dir "$SHELLNEWTON_BUILD_DIR" --output-on-failure -j2 -LE slow
