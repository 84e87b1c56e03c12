#!/usr/bin/env bash
# lookat_quick.sh LAB WORK: the look-at benchmark's quick slice (every 21st start of the +-120 set,
# 24 runs, lb, clean) checked by value: every record carries the contract's fields as finite numbers,
# each record's success agrees with the one definition (its own stop rule and the truth within 1 mm
# and 0.1 degree), lb succeeds on at least 23 of the 24 starts (the goal is all of them), and the
# report regenerated from results.json is the one the run wrote.
set -euo pipefail
lab=$1 work=$2
rm -rf "$work"
mkdir -p "$work"
"$lab" bench lookat --quick --methods lb --conditions clean --rolls 120 --no-peers --jobs 2 --quiet --out "$work/q"
cp "$work/q/report.md" "$work/report.first.md"
"$lab" bench report "$work/q" >/dev/null
diff -u "$work/report.first.md" "$work/q/report.md" || { echo "FAIL: the report is not regenerated from results.json"; exit 1; }
python3 - "$work/q/results.json" <<'PY'
import json, math, sys
runs = json.load(open(sys.argv[1]))["runs"]
bad = []
if len(runs) != 24:
    bad.append(f"{len(runs)} records, expected 24")
own = {"photometric floor", "no drift", "noise floor"}
for r in runs:
    before = len(bad)
    for k in ("start_index", "iterations", "final_translation_error_mm", "final_rotation_error_deg", "wall_s"):
        v = r.get(k)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            bad.append(f"run {r.get('id')}: {k} = {v!r}")
    for k in ("family", "method", "condition", "stop_rule", "stop_reason", "command"):
        if not isinstance(r.get(k), str) or not r[k]:
            bad.append(f"run {r.get('id')}: {k} missing")
    if r.get("roll_max_deg") != 120 or r.get("condition") != "clean" or r.get("method") != "lb":
        bad.append(f"run {r.get('id')}: not the requested slice")
    if len(bad) > before:
        continue
    judged = (r["stop_rule"] in own and r["final_translation_error_mm"] <= 1.0
              and r["final_rotation_error_deg"] <= 0.1)
    if r.get("success") is not judged:
        bad.append(f"run {r['id']}: success {r.get('success')!r} but the definition says {judged}")
    if r["iterations"] > 1500:
        bad.append(f"run {r['id']}: {r['iterations']} iterations, above the cap")
ok = sum(1 for r in runs if r.get("success") is True)
print(f"lb clean +-120 quick slice: {ok} of {len(runs)} within 1 mm / 0.1 degree")
if ok < 23:
    bad.append(f"only {ok} of {len(runs)} succeeded (at least 23 expected)")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
PY
echo "PASS: look-at quick slice"
