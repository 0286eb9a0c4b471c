#!/usr/bin/env bash
# flgrip quick start: installs the Debian packages it needs (only those missing), builds into
# build/ and then
#   run   runs the main job (the flagship study: identify, tune, robustness) and prints where its report is;
#   test  is what CI runs (docs/reliability.md): builds build/ with warnings as errors and runs the
#         whole test suite (ctest); then, with clang, runs it again under AddressSanitizer and
#         UndefinedBehaviorSanitizer (build-asan/) and runs every libFuzzer target for
#         FLGRIP_FUZZ_SECONDS (default 60) seconds each (build-fuzz/);
#   build only builds.
# Idempotent: a second run installs nothing and rebuilds only what changed. `test` turns on
# FLGRIP_WERROR in build/ (and `run` leaves it as it is), so a newer compiler's new warnings
# break CI, not the quick start.
set -euo pipefail
cd "$(dirname "$0")/.."

mode="${1:-run}"
case "$mode" in run|test|build) ;; *) echo "usage: $0 [run|test|build]" >&2; exit 2 ;; esac

packages=(build-essential cmake ninja-build libeigen3-dev libsundials-dev libceres-dev libnlopt-cxx-dev
          libboost-program-options-dev libopenmpi-dev openmpi-bin nlohmann-json3-dev libgtest-dev
          libbenchmark-dev libcmark-gfm-dev libcmark-gfm-extensions-dev)
# gnuplot-nox conflicts with gnuplot-qt: any installed gnuplot will do.
command -v gnuplot >/dev/null 2>&1 || packages+=(gnuplot-nox)
# The sanitizer and fuzz builds (clang): its runtimes (ASan, UBSan, libFuzzer), llvm-symbolizer, and
# LLVM's OpenMP (SUNDIALS' CMake config requires OpenMP for C and C++; gcc has its own, clang not).
[ "$mode" = test ] && packages+=(clang-14 libclang-rt-14-dev llvm-14 libomp-14-dev)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "flgrip setup: missing packages: ${missing[*]}; run as root or install them with apt-get" >&2
    exit 1
  fi
  echo "flgrip setup: installing ${missing[*]}" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs="$(nproc)"
if [ ! -f build/CMakeCache.txt ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
[ "$mode" = test ] && cmake -S . -B build -DFLGRIP_WERROR=ON >/dev/null
cmake --build build --parallel "$jobs"

case "$mode" in
  run)
    ./build/flgrip study studies/gripper.ini
    exit 0
    ;;
  build) exit 0 ;;
esac

stage() { echo "flgrip test: $1 ($(date +%T), ${SECONDS}s since start)" >&2; }
stage "ctest (Release, gcc, warnings as errors)"
ctest --test-dir build --output-on-failure --parallel "$jobs"

# Sanitizers: the whole suite with ASan + UBSan (clang, -O1, warnings as errors). Any finding
# aborts its test. Leaks are checked everywhere except in the ranks that mpirun starts (below).
clang_tree() {  # DIR, then extra CMake options
  local dir="$1"; shift
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    CC=clang-14 CXX=clang++-14 cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Sanitize \
      -DCMAKE_C_FLAGS_SANITIZE="-O1 -gline-tables-only" -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -gline-tables-only" \
      -DFLGRIP_WERROR=ON -DFLGRIP_BUILD_BENCH=OFF "$@" >/dev/null
  fi
}
export ASAN_SYMBOLIZER_PATH=/usr/lib/llvm-14/bin/llvm-symbolizer
export ASAN_OPTIONS="abort_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
stage "build-asan (clang, address,undefined)"
clang_tree build-asan -DFLGRIP_SANITIZE=address,undefined
cmake --build build-asan --parallel "$jobs"
stage "ctest under ASan + UBSan"
# Ranks started by mpirun leak OpenMPI's process-lifetime state (about 3300 allocations, 115 kB)
# with every frame reported as <unknown module>, so a suppressions file cannot name them: leak
# checking (only) is off for the tests that run mpirun; every other check stays on for them.
# (A single rank without mpirun, as in the other robustness tests, leaks nothing.)
mpi_tests="MpiRanks"
ctest --test-dir build-asan --output-on-failure --parallel "$jobs" -E "$mpi_tests"
ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" ctest --test-dir build-asan --output-on-failure -R "$mpi_tests"

# Fuzzing: each libFuzzer target for a fixed time and seed, from a copy of its committed corpus.
stage "build-fuzz (clang, libFuzzer)"
clang_tree build-fuzz -DFLGRIP_FUZZ=ON -DFLGRIP_BUILD_TESTS=OFF
cmake --build build-fuzz --parallel "$jobs"
seconds="${FLGRIP_FUZZ_SECONDS:-60}"
work="$(mktemp -d "${TMPDIR:-/tmp}/flgrip-fuzz-run.XXXXXX")"
trap 'rm -rf "$work"' EXIT
for target in build-fuzz/fuzz/*_fuzz; do
  name="$(basename "$target")"
  exe="$PWD/$target"
  stage "fuzz $name for ${seconds}s"
  mkdir -p "$work/$name/corpus" "$work/$name/artifacts"
  cp fuzz/corpus/"$name"/* "$work/$name/corpus/"
  # Crashing inputs land in the work dir; on failure, copy the one printed to fuzz/regressions/.
  if ! (cd "$work/$name" && TMPDIR="$work/$name" "$exe" -max_total_time="$seconds" -seed=1 \
          -rss_limit_mb=2048 -timeout=30 -print_final_stats=1 -artifact_prefix="$work/$name/artifacts/" \
          corpus >"$work/$name/log" 2>&1); then
    tail -n 60 "$work/$name/log" >&2
    echo "flgrip test: fuzz target $name failed; the crashing input is in $work/$name/artifacts (kept)" >&2
    trap - EXIT
    exit 1
  fi
  grep -E "^stat::number_of_executed_units|^Done [0-9]+ runs" "$work/$name/log" | sed "s/^/  $name: /" >&2
done
stage "all checks passed"
