# shellcheck shell=bash
# Shared by run-example.sh and run-tests.sh (source it, do not run it):
# installs the Debian 12 packages the build needs when some are missing, and
# configures and builds the project (Release) into build/.
#
#   source scripts/setup.sh
#   install_packages
#   configure_and_build [cmake options...] [-- build options...]

SHELLNEWTON_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SHELLNEWTON_BUILD_DIR="${SHELLNEWTON_BUILD_DIR:-$SHELLNEWTON_ROOT/build}"

# Exactly what building and testing needs (keep README.md "Set-up" in sync).
SHELLNEWTON_PACKAGES=(
  build-essential cmake pkg-config
  libeigen3-dev libsuitesparse-dev coinor-libipopt-dev libsundials-dev libmumps-dev libmumps-seq-dev
  libopenmesh-dev libopenblas-dev
  libgtest-dev
  libcli11-dev libtomlplusplus-dev nlohmann-json3-dev
  python3-numpy python3-matplotlib
)

# What scripts/run-checks.sh adds: clang and its libFuzzer runtime (a
# "recommends" of clang, so not installed with it here).
SHELLNEWTON_CHECK_PACKAGES=(clang libclang-rt-14-dev)

# Asks dpkg first, so that nothing touches the network when all is there.
# Installs SHELLNEWTON_PACKAGES, or the packages given.
install_packages() {
  local missing=() package wanted=("$@")
  ((${#wanted[@]})) || wanted=("${SHELLNEWTON_PACKAGES[@]}")
  for package in "${wanted[@]}"; do
    if [[ "$(dpkg-query -W -f='${db:Status-Status}' "$package" 2>/dev/null)" != installed ]]; then
      missing+=("$package")
    fi
  done
  if ((${#missing[@]} == 0)); then
    echo "setup: all ${#wanted[@]} packages are installed"
    return 0
  fi
  echo "setup: installing ${missing[*]}"
  local sudo=()
  if ((EUID != 0)); then
    command -v sudo >/dev/null || { echo "setup: run as root to install ${missing[*]}" >&2; return 1; }
    sudo=(sudo)
  fi
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
}

# Configures (Release) with the given cmake options and builds; options after
# "--" go to cmake --build (e.g. -- --target shellnewton_cli). The build is
# portable unless SHELLNEWTON_NATIVE=ON is set in the environment (both
# scripts pass the same value, so they share one build of build/; see
# docs/native_vs_portable.md for what -march=native gains).
configure_and_build() {
  local configure=() build=()
  while (($#)) && [[ "$1" != -- ]]; do configure+=("$1"); shift; done
  (($#)) && shift
  build=("$@")
  cmake -S "$SHELLNEWTON_ROOT" -B "$SHELLNEWTON_BUILD_DIR" -DCMAKE_BUILD_TYPE=Release \
    "-DSHELLNEWTON_NATIVE=${SHELLNEWTON_NATIVE:-OFF}" "${configure[@]}"
  cmake --build "$SHELLNEWTON_BUILD_DIR" --parallel "${SHELLNEWTON_JOBS:-$(build_jobs)}" "${build[@]}"
}

# One job per core, but at most one per 1.5 GB of available memory: the
# Eigen-heavy kernels need about that much to compile.
build_jobs() {
  local cores memory_kb
  cores="$(nproc)"
  memory_kb="$(awk '/^MemAvailable:/ {print $2}' /proc/meminfo 2>/dev/null || true)"
  local by_memory=$(( ${memory_kb:-0} / 1500000 ))
  if ((by_memory >= 1 && by_memory < cores)); then cores=$by_memory; fi
  echo "$cores"
}
