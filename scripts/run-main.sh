#!/usr/bin/env bash
# The main job: set up, build, and run msvs on its embedded default.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh release
MSVS=build/release/firmware/msvs
file "$MSVS"
"$MSVS" --version
mkdir -p out
"$MSVS" scene --name vehicle --seed 1 --out out/default-scene.tif --preview out/default-scene.png
"$MSVS" info out/default-scene.tif
# The main job: one simulated servoing run on the embedded default scene.
"$MSVS" sim
