#!/usr/bin/env bash
# The checks CI runs after the tests (scripts/run-tests.sh):
#  1. the fast tests built with AddressSanitizer and UndefinedBehaviorSanitizer
#     (-DSHELLNEWTON_SANITIZE=ON, into build-sanitize/), all but those
#     labelled "slow" and the install_consumer test (it builds a consumer
#     without the sanitizers against the installed, sanitized library);
#  2. a short libFuzzer run of each fuzz target (clang, into build-fuzz/),
#     seeded with the bundled meshes and scenes (docs/fuzzing.md).
# SHELLNEWTON_FUZZ_SECONDS sets the length of each fuzz run (default 45).
#
#   bash scripts/run-checks.sh [sanitize] [fuzz]     (no argument: both)
set -euo pipefail
checks=("${@:-sanitize fuzz}")
wants() { [[ " ${checks[*]} " == *" $1 "* ]]; }
# shellcheck source=scripts/setup.sh
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
install_packages
install_packages "${SHELLNEWTON_CHECK_PACKAGES[@]}"
root="$SHELLNEWTON_ROOT"

# 1. Sanitizers. OpenBLAS, MUMPS and Ipopt are not instrumented; the
# suppressions file lists what LeakSanitizer reports inside them.
if wants sanitize; then
SHELLNEWTON_BUILD_DIR="$root/build-sanitize"
# -O1 with assertions on (Eigen's bounds checks too). At -O3 the instrumented
# Eigen kernels compile far longer (path_energy.cpp did not finish in 30
# minutes); at -O1 it takes twice its plain -O3 time.
configure_and_build -DSHELLNEWTON_SANITIZE=ON -DSHELLNEWTON_BUILD_BENCH=OFF \
  -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-O1
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export LSAN_OPTIONS="suppressions=$root/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
start=$SECONDS
ctest --test-dir "$SHELLNEWTON_BUILD_DIR" --output-on-failure -j2 -LE slow -E '^install_consumer$'
echo "checks: sanitizer tests took $((SECONDS - start)) s"
unset ASAN_OPTIONS LSAN_OPTIONS UBSAN_OPTIONS
fi
wants fuzz || exit 0

# 2. Fuzzing: each target on a scratch copy of its seeds; a finding (a crash,
# a sanitizer report, an exception other than InputError) fails the run and
# leaves the input in build-fuzz/findings/.
fuzz_dir="$root/build-fuzz"
cmake -S "$root" -B "$fuzz_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSHELLNEWTON_FUZZ=ON \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++
cmake --build "$fuzz_dir" --parallel "${SHELLNEWTON_JOBS:-$(build_jobs)}"
seconds="${SHELLNEWTON_FUZZ_SECONDS:-45}"
mkdir -p "$fuzz_dir/findings"
run_fuzzer() {
  local target="$1"; shift
  local corpus="$fuzz_dir/corpus-$target"
  rm -rf "$corpus" && mkdir -p "$corpus"
  "$fuzz_dir/fuzz/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$fuzz_dir/findings/$target-" "$corpus" "$@" 2>"$fuzz_dir/$target.log" ||
    { tail -n 40 "$fuzz_dir/$target.log"; echo "checks: $target found a problem" >&2; return 1; }
  grep -E '^(Done|stat::number_of_executed_units)' "$fuzz_dir/$target.log" | sed "s/^/checks: $target: /"
}
seed_plate="$fuzz_dir/seed-plate" && mkdir -p "$seed_plate" && cp "$root/data/plate/plate121.ply" "$seed_plate/"
run_fuzzer fuzz_mesh_readers -max_len=4096 "$root/fuzz/corpus/mesh" "$root/data/simple" "$seed_plate"
run_fuzzer fuzz_scene "$root/scenes"
