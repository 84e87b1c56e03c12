#!/usr/bin/env bash
# scripts/build.sh PRESET: configure and build one CMake preset (release, asan, aarch64).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${1:-release}
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
