#!/usr/bin/env bash
# run_relit.sh MSVS WORKDIR: the desk robot run (firmware/config/sim.toml) with the reference
# captured under 6500 K daylight and the run under 4000 K, servo.photometric = "normalised"; it must
# end CONVERGED with the simulated base's true pose inside 1 cm and 1 degree of the goal.
set -euo pipefail
msvs=$1 work=$2 src=$3
mkdir -p "$work"
sed -e 's/^\[world\]$/[world]\nillum_ref = "6500K"\nillum = "4000K"/' \
    -e 's/^\[servo\]$/[servo]\nphotometric = "normalised"/' "$src/firmware/config/sim.toml" >"$work/relit.toml"
grep -q '^illum = "4000K"' "$work/relit.toml" && grep -q '^photometric = "normalised"' "$work/relit.toml" ||
  { echo "run_relit: sim.toml has no [world] or [servo] table" >&2; exit 1; }
rc=0
"$msvs" run --config "$work/relit.toml" --json "$work/relit.json" >"$work/relit.log" 2>&1 || rc=$?
tail -n 3 "$work/relit.log"
[ "$rc" -eq 0 ] || { echo "run_relit: msvs run exited $rc" >&2; exit 1; }
python3 - "$work/relit.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
t, r = d["truth_translation_error_m"], d["truth_rotation_error_deg"]
print(f"run_relit: {d['state']} after {d['cycles']} cycles, truth {1000 * t:.2f} mm, {r:.3f} deg")
sys.exit(0 if d["state"] == "CONVERGED" and t < 0.01 and r < 1.0 else 1)
PY
