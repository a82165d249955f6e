#!/usr/bin/env bash
# Sets up ct-dic on Debian 12: installs the Debian packages it needs (only those missing), configures
# a Release build in build/ and builds it; then runs the demo or the tests if asked.
#
#   tools/setup.sh              install what is missing, configure, build
#   tools/setup.sh demo         ... then run the main job on the bundled synthetic data (build/demo/)
#   tools/setup.sh test         ... then run the whole test suite (CTest, both cores)
#   tools/setup.sh --deps-only [PACKAGE ...]   only install (the project's packages, or those named)
#
# Environment: BUILD_DIR (default build), JOBS (default: all cores), CMAKE_ARGS (extra cmake flags).
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
build_dir="${BUILD_DIR:-$root/build}"
jobs="${JOBS:-$(nproc)}"

packages=(
  g++ cmake ninja-build pkg-config
  libinsighttoolkit5-dev uuid-dev libfftw3-dev libeigen3-dev libopencv-dev libtiff-dev zlib1g-dev
  libcli11-dev nlohmann-json3-dev libtomlplusplus-dev
  libgtest-dev libbenchmark-dev
  libopenmpi-dev openmpi-bin
)

install_missing() {
  local missing=()
  local p
  for p in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  if [ "${#missing[@]}" -eq 0 ]; then
    echo "setup: all ${#@} Debian packages already installed"
    return
  fi
  echo "setup: installing ${missing[*]}"
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then sudo=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null
}

if [ "${1:-}" = "--deps-only" ]; then
  shift
  if [ "$#" -gt 0 ]; then install_missing "$@"; else install_missing "${packages[@]}"; fi
  exit 0
fi

action="${1:-build}"
case "$action" in
  build|demo|test) ;;
  *) echo "usage: tools/setup.sh [build|demo|test] | --deps-only [PACKAGE ...]" >&2; exit 2 ;;
esac

install_missing "${packages[@]}"
# shellcheck disable=SC2086
cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-} >"$build_dir.configure.log" 2>&1 \
  || { cat "$build_dir.configure.log"; exit 1; }
cmake --build "$build_dir" -j "$jobs"

case "$action" in
  demo) "$root/data_synthetic/run-demo.sh" "$build_dir/bin/ct-dic" "$build_dir/demo" ;;
  test) ctest --test-dir "$build_dir" -j "$jobs" --output-on-failure ;;
esac
