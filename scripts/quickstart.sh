#!/usr/bin/env bash
# flgrip quick start: installs the Debian packages it needs (only those missing), builds into
# build/ and then
#   run   runs the main job (the flagship study: identify, tune, robustness) and prints where its report is;
#   test  runs the whole test suite (ctest);
#   build only builds.
# Idempotent: a second run installs nothing and rebuilds only what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

mode="${1:-run}"
case "$mode" in run|test|build) ;; *) echo "usage: $0 [run|test|build]" >&2; exit 2 ;; esac

packages=(build-essential cmake ninja-build libeigen3-dev libsundials-dev libceres-dev libnlopt-cxx-dev
          libboost-program-options-dev libopenmpi-dev openmpi-bin nlohmann-json3-dev libgtest-dev
          libbenchmark-dev libcmark-gfm-dev libcmark-gfm-extensions-dev)
# gnuplot-nox conflicts with gnuplot-qt: any installed gnuplot will do.
command -v gnuplot >/dev/null 2>&1 || packages+=(gnuplot-nox)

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

if [ ! -f build/CMakeCache.txt ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build build --parallel "$(nproc)"

case "$mode" in
  run)
    ./build/flgrip study studies/gripper.ini
    ;;
  test)
    ctest --test-dir build --output-on-failure --parallel "$(nproc)"
    ;;
esac
