#!/usr/bin/env bash
# scripts/illum-table.sh [MSVS]: the illumination table of docs/illumination.md. msvs sim's default
# scenario with the reference captured under 6500 K and the run under another light, for each fusion
# method and photometric compensation, clean and with the paper's noise (N(0.05, 0.02) per band).
# MSVS_ILLUM_FUSIONS lists the fusion methods (default "lb ps"). Success as the evaluation judges it: within 1 cm and 1 degree of the goal (ground truth).
set -euo pipefail
msvs=${1:-build/release/firmware/msvs}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
conds=("exposure x0.5|6500K,exposure=0.5" "exposure x2|6500K,exposure=2" "6500 K -> 4000 K|4000K"
       "6500 K -> 10000 K|10000K" "shadow over 30 %|6500K,shadow=0.3")
echo "| run light | noise | fusion | none | normalised | local |"
echo "|---|---|---|---|---|---|"
for c in "${conds[@]}"; do
  name=${c%%|*} spec=${c#*|}
  for noise in clean paper; do
    nargs=()
    [ "$noise" = paper ] && nargs=(--noise-mean 0.05 --noise-var 0.02)
    for f in ${MSVS_ILLUM_FUSIONS:-lb ps}; do
      row="| $name | $noise | $f |"
      for p in none normalised local; do
        j=$tmp/r.json
        rm -f "$j"
        "$msvs" sim --quiet --fusion "$f" --illum-ref 6500K --illum "$spec" --photometric "$p" "${nargs[@]}" \
          --json "$j" >/dev/null 2>&1 || true
        row+=$(python3 -c "
import json
j = json.load(open('$j'))
t, r = 1000 * j['final_translation_error_m'], j['final_rotation_error_deg']
print(' %s %.1f mm %.2f° |' % ('yes' if t < 10 and r < 1 else '**no**', t, r))")
      done
      echo "$row"
    done
  done
done
