#!/usr/bin/env bash
# flgrip quick start: installs the Debian packages it needs (only those missing), builds into
# build/ and then
#   run   runs the main job (the flagship study: identify, tune, robustness) and prints where its report is
#         and its flags; exits 0 when the job ran, flagged or not (flgrip exit 0 or 3);
#   test  is what CI runs (docs/reliability.md): builds build/ with warnings as errors and runs the
#         whole test suite (ctest); then builds build-asan/ with clang (AddressSanitizer,
#         UndefinedBehaviorSanitizer and libFuzzer's coverage), runs the suite there (the tests
#         labelled `heavy` at smoke size) and runs the libFuzzer targets for a fixed total of
#         FLGRIP_FUZZ_TOTAL_SECONDS (default 240) split evenly between them. Each stage has a time
#         limit; the script ends with a table of each stage's wall and CPU time;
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
# The sanitizer and fuzz tree (clang): its runtimes (ASan, UBSan, libFuzzer), llvm-symbolizer, and
# LLVM's OpenMP (SUNDIALS' CMake config requires OpenMP for C and C++; gcc has its own, clang not).
[ "$mode" = test ] && packages+=(clang-14 libclang-rt-14-dev llvm-14 libomp-14-dev)

# Stages (test mode): each runs under a time limit and its wall and CPU time go into the table
# printed at the end (also when a stage fails). CPU time is that of the stage's processes, summed
# over cores (user + system), so it shows how much work a stage is when the machine is shared.
stage_rows=()
times_file="$(mktemp)"
trap 'rm -f "$times_file"' EXIT
cpu_now() {  # sets cpu: user + system seconds of all finished child processes so far
  local shell_times user system
  times >"$times_file"  # (a builtin in this shell: in a subshell it would count nothing)
  { read -r shell_times; read -r user system; } <"$times_file"
  cpu="$(awk -v u="$user" -v s="$system" 'BEGIN { split(u, a, /[ms]/); split(s, b, /[ms]/)
                                                 printf "%.0f", a[1] * 60 + a[2] + b[1] * 60 + b[2] }')"
}
minutes() { awk -v s="$1" 'BEGIN { printf "%.1f", s / 60 }'; }
print_stages() {
  [ "$mode" = test ] && [ ${#stage_rows[@]} -gt 0 ] || return 0
  printf '%s\n' "flgrip test: stages (minutes; CPU = user + system time of the stage's processes, all cores)" \
    "| stage | limit | wall | CPU | result |" "|---|---|---|---|---|" "${stage_rows[@]}" >&2
}
begin_stage() {  # NAME LIMIT_MINUTES
  stage_name="$1"; stage_limit="$2"; stage_t0=$SECONDS; cpu_now; stage_c0="$cpu"
  [ "$mode" = test ] || return 0
  echo "flgrip test: $stage_name (limit $stage_limit min; $(date +%T), ${SECONDS}s since start)" >&2
}
end_stage() {  # RESULT
  cpu_now
  stage_rows+=("| $stage_name | $stage_limit | $(minutes $((SECONDS - stage_t0))) | $(minutes $((cpu - stage_c0))) | $1 |")
}
# limited COMMAND...: runs COMMAND under the current stage's time limit (test mode only); on a
# failure or when the limit is hit, prints which stage and the table so far, and exits.
limited() {
  local rc=0
  if [ "$mode" = test ]; then
    timeout -k 30 "${stage_limit}m" "$@" || rc=$?
  else
    "$@" || rc=$?
  fi
  [ "$rc" -eq 0 ] && return 0
  if [ "$mode" = test ]; then
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
      echo "flgrip test: stage '$stage_name' stopped: over its time limit of $stage_limit min" >&2
      end_stage "time limit"
    else
      echo "flgrip test: stage '$stage_name' failed (exit $rc)" >&2
      end_stage "failed"
    fi
    print_stages
  fi
  exit "$rc"
}
begin_stage "packages" 20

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
  limited apt-get update -qq
  DEBIAN_FRONTEND=noninteractive limited apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
end_stage "ok (${#missing[@]} installed)"

jobs="$(nproc)"
begin_stage "build/ (gcc, Release, -Werror)" 30
if [ ! -f build/CMakeCache.txt ]; then
  limited cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
if [ "$mode" = test ]; then limited cmake -S . -B build -DFLGRIP_WERROR=ON >/dev/null; fi
limited cmake --build build --parallel "$jobs"
end_stage ok

case "$mode" in
  run)
    # The main job. flgrip exits 0 (every check passed) or 3 (it ran but is flagged: the flags say
    # what failed and what to change, docs/architecture.md): both are a result, so both exit 0
    # here; anything else means it could not run.
    log="$(mktemp "${TMPDIR:-/tmp}/flgrip-run.XXXXXX")"
    trap 'rm -f "$log"' EXIT
    set +e
    ./build/flgrip study studies/gripper.ini | tee "$log"
    rc=${PIPESTATUS[0]}
    set -e
    report="$(sed -n 's/^report: //p' "$log" | tail -n 1)"
    if [ "$rc" -ne 0 ] && [ "$rc" -ne 3 ]; then
      echo "flgrip quick start: the main job could not run (flgrip exit $rc)" >&2
      exit "$rc"
    fi
    echo
    echo "flgrip quick start: the main job ran (flgrip exit $rc). Report: $report"
    if [ "$rc" -eq 3 ] && [ -f "$report" ]; then
      echo "It is flagged; from the report's first screen:"
      awk '/^## Flagged/ { on = 1 } on && /^(## Flagged|- )/ { print } on && /^[^-#]/ { exit }' "$report"
    else
      echo "No flags: every check passed."
    fi
    exit 0
    ;;
  build) exit 0 ;;
esac

# Stage limits are 2-3x the times measured on 2 shared cores (docs/reliability.md), so that
# a hang ends the run long before CI's own limit, while a loaded machine still passes.
begin_stage "ctest in build/ (all tests, heavy at full size)" 20
limited ctest --test-dir build --output-on-failure --parallel "$jobs"
end_stage "ok ($(ctest --test-dir build -N | sed -n 's/^Total Tests: //p') tests)"

# One clang tree for the sanitizers and the fuzzers: -O1, ASan + UBSan, warnings as errors; with
# FLGRIP_FUZZ the libraries in src/ and fuzz/ also carry libFuzzer's coverage instrumentation, the
# tests do not. Any sanitizer finding aborts its test. Leaks are checked everywhere except in the
# ranks that mpirun starts (below).
export ASAN_SYMBOLIZER_PATH=/usr/lib/llvm-14/bin/llvm-symbolizer
export ASAN_OPTIONS="abort_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
begin_stage "build-asan/ (clang, ASan + UBSan + fuzz targets)" 45
if [ ! -f build-asan/CMakeCache.txt ]; then
  CC=clang-14 CXX=clang++-14 limited cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Sanitize \
    -DCMAKE_C_FLAGS_SANITIZE="-O1 -gline-tables-only" -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -gline-tables-only" \
    -DFLGRIP_BUILD_BENCH=OFF >/dev/null
fi
# Also turns an older build-asan/ (sanitizers only, fuzzers in build-fuzz/) into the one tree.
limited cmake -S . -B build-asan -DFLGRIP_SANITIZE=address,undefined -DFLGRIP_FUZZ=ON -DFLGRIP_WERROR=ON >/dev/null
limited cmake --build build-asan --parallel "$jobs"
end_stage ok

# The tests labelled heavy (tests/CMakeLists.txt) run at smoke size here: FLGRIP_TEST_SMOKE=1
# shrinks their repetitions, samples and kill loops (same code paths, smaller sizes).
# Ranks started by mpirun leak OpenMPI's process-lifetime state (about 3300 allocations, 115 kB)
# with every frame reported as <unknown module>, so a suppressions file cannot name them: leak
# checking (only) is off for the tests that run mpirun; every other check stays on for them.
# (A single rank without mpirun, as in the other robustness tests, leaks nothing.)
mpi_tests="MpiRanks"
begin_stage "ctest in build-asan/ (tests not labelled heavy)" 30
limited ctest --test-dir build-asan --output-on-failure --parallel "$jobs" -LE 'heavy|release_only' -E "$mpi_tests"
end_stage "ok ($(ctest --test-dir build-asan -N -LE 'heavy|release_only' -E "$mpi_tests" | sed -n 's/^Total Tests: //p') tests)"
begin_stage "ctest in build-asan/ (heavy tests at smoke size)" 20
# Tests labelled release_only too (no smoke size, minutes under the sanitizers) ran in build/ only.
FLGRIP_TEST_SMOKE=1 limited ctest --test-dir build-asan --output-on-failure --parallel "$jobs" -L heavy -LE release_only \
  -E "$mpi_tests"
FLGRIP_TEST_SMOKE=1 ASAN_OPTIONS="$ASAN_OPTIONS:detect_leaks=0" \
  limited ctest --test-dir build-asan --output-on-failure -R "$mpi_tests"
end_stage "ok ($(ctest --test-dir build-asan -N -L heavy -LE release_only | sed -n 's/^Total Tests: //p') heavy, mpirun tests without leak check)"

# Fuzzing: a fixed total time, split evenly over the libFuzzer targets, each with a fixed seed,
# from a copy of its committed corpus (so more targets do not make CI longer).
targets=(build-asan/fuzz/*_fuzz)
[ -x "${targets[0]}" ] || { echo "flgrip test: no fuzz targets in build-asan/fuzz/" >&2; exit 1; }
total="${FLGRIP_FUZZ_TOTAL_SECONDS:-240}"
seconds=$((total / ${#targets[@]}))
[ "$seconds" -ge 1 ] || seconds=1
begin_stage "fuzz (${#targets[@]} targets, ${seconds} s each)" $(((total + 59) / 60 + 5))
work="$(mktemp -d "${TMPDIR:-/tmp}/flgrip-fuzz-run.XXXXXX")"
trap 'rm -rf "$work" "$times_file"' EXIT
fuzz_runs=0
for target in "${targets[@]}"; do
  name="$(basename "$target")"
  exe="$PWD/$target"
  echo "flgrip test: fuzz $name for ${seconds}s" >&2
  mkdir -p "$work/$name/corpus" "$work/$name/artifacts"
  cp fuzz/corpus/"$name"/* "$work/$name/corpus/"
  # libFuzzer stops by itself after -max_total_time (and -timeout catches a slow input); the
  # outer limit only catches a hang of libFuzzer itself.
  # Crashing inputs land in the work dir; on failure, copy the one printed to fuzz/regressions/.
  rc=0
  (cd "$work/$name" && TMPDIR="$work/$name" timeout -k 30 $((seconds + 120)) "$exe" -max_total_time="$seconds" \
     -seed=1 -rss_limit_mb=2048 -timeout=30 -print_final_stats=1 -artifact_prefix="$work/$name/artifacts/" \
     corpus >"$work/$name/log" 2>&1) || rc=$?
  if [ "$rc" -ne 0 ]; then
    tail -n 60 "$work/$name/log" >&2
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
      echo "flgrip test: stage '$stage_name' stopped: $name ran over its ${seconds} s by more than 120 s" >&2
    else
      echo "flgrip test: fuzz target $name failed; the crashing input is in $work/$name/artifacts (kept)" >&2
    fi
    trap 'rm -f "$times_file"' EXIT
    end_stage "failed ($name)"
    print_stages
    exit 1
  fi
  runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/$name/log")"
  fuzz_runs=$((fuzz_runs + ${runs:-0}))
  echo "  $name: ${runs:-?} executions, 0 crashes" >&2
done
end_stage "ok ($fuzz_runs executions, 0 crashes)"
print_stages
cpu_now
echo "flgrip test: all checks passed in $(minutes "$SECONDS") min wall, $(minutes "$cpu") min CPU" >&2
if [ "$SECONDS" -gt $((45 * 60)) ]; then
  echo "flgrip test: warning: over CI's 45-minute budget; label more tests heavy (docs/reliability.md#heavy-tests)" >&2
fi
