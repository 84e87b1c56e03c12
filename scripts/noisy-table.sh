#!/usr/bin/env bash
# scripts/noisy-table.sh [MSVS]: the noisy-simulation table of the README (issue "learned fusion"):
# every scene family, Pixel Selection vs learned fusion, with the paper's noise (mean 0.05,
# variance 0.02, independent per band and frame), from the default scenario's initial pose; success
# by the one definition (the run's own stop rule and the truth within the scenario's 5 mm / 0.5 deg).
set -euo pipefail
cd "$(dirname "$0")/.."
msvs=${1:-build/release/firmware/msvs}
out=${OUT:-build/noisy-table}
mkdir -p "$out"
printf "| scene | fusion | converged | stop | iterations | final t (mm) | final r (deg) | jitter t (mm) |\n|---|---|---|---|---|---|---|---|\n"
for scene in vehicle forest rocks field; do
  for f in ps lb; do
    "$msvs" sim --scene "$scene" --fusion "$f" --noise-mean 0.05 --noise-var 0.02 --seed 3 --max-iters 300 \
      --quiet --json "$out/$scene-$f.json" >/dev/null 2>&1 || true
    python3 - "$out/$scene-$f.json" "$scene" "$f" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print(f"| {sys.argv[2]} | {sys.argv[3]} | {'yes' if j['converged'] else 'no'} | {j['stop_rule']} | {j['iterations']} | "
      f"{1000*j['final_translation_error_m']:.2f} | {j['final_rotation_error_deg']:.3f} | "
      f"{1000*j['jitter_translation_m']:.3f} |")
PY
  done
done
