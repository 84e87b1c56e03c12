#!/usr/bin/env bash
# Every test: host release, host debug with ASan+UBSan, and the static aarch64 build under qemu.
# Long sweeps carry the ctest label "long" and are excluded here (see README).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
status=0
for preset in release asan aarch64; do
  echo "=== $preset: build"
  bash scripts/build.sh "$preset"
  echo "=== $preset: test"
  ctest --preset "$preset" || status=1
done
echo "=== fuzz: every parser of outside input, 15 s each"
bash scripts/fuzz.sh 15 || status=1
for arch in release aarch64; do
  file build/$arch/firmware/msvs | grep -q "statically linked" || { echo "build/$arch/firmware/msvs is not static"; status=1; }
done
file build/aarch64/firmware/msvs
exit $status
