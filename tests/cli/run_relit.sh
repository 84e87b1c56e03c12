#!/usr/bin/env bash
# run_relit.sh MSVS WORKDIR SRC [LIGHT [EXPOSURE_MS]]: the desk robot run (firmware/config/sim.toml)
# with the reference captured under 6500 K daylight and the run under LIGHT (default 4000K),
# servo.photometric = "normalised"; it must end CONVERGED with the simulated base's true pose inside
# 1 cm and 1 degree of the goal. With EXPOSURE_MS the camera's auto-exposure must have changed the
# exposure, and end within 15 % of it.
set -euo pipefail
msvs=$1 work=$2 src=$3 light=${4:-4000K} exposure=${5:-}
mkdir -p "$work"
sed -e "s/^\[world\]$/[world]\nillum_ref = \"6500K\"\nillum = \"$light\"/" \
    -e 's/^\[servo\]$/[servo]\nphotometric = "normalised"/' "$src/firmware/config/sim.toml" >"$work/relit.toml"
grep -q "^illum = \"$light\"" "$work/relit.toml" && grep -q '^photometric = "normalised"' "$work/relit.toml" ||
  { echo "run_relit: sim.toml has no [world] or [servo] table" >&2; exit 1; }
rc=0
"$msvs" run --config "$work/relit.toml" --json "$work/relit.json" >"$work/relit.log" 2>&1 || rc=$?
tail -n 3 "$work/relit.log"
[ "$rc" -eq 0 ] || { echo "run_relit: msvs run exited $rc" >&2; exit 1; }
python3 - "$work/relit.json" "$exposure" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
t, r, cam = d["truth_translation_error_m"], d["truth_rotation_error_deg"], d["camera"]
print(f"run_relit: {d['state']} after {d['cycles']} cycles, truth {1000 * t:.2f} mm, {r:.3f} deg; "
      f"exposure {cam['exposure_ms']:.2f} ms after {cam['exposure_changes']} changes")
ok = d["state"] == "CONVERGED" and t < 0.01 and r < 1.0
if sys.argv[2]:
    want = float(sys.argv[2])
    ok = ok and cam["exposure_changes"] >= 1 and abs(cam["exposure_ms"] - want) <= 0.15 * want
sys.exit(0 if ok else 1)
PY
